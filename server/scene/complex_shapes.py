"""Creating 2-complexes (DESIGN.md §7, issue 14): grid, polygon, toroid, thickened graph.

Every face is a quad; a triangle is a quad with one zero-length edge (four points that are
one vertex). Straight edges carry their inner control points at 1/3 and 2/3; points have
``z = 0``; corners are left out (defaults from the silhouette). ``docs/conventions.md``
("2-complex operations") says what each one makes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from server.scene._complex_build import Builder
from server.scene.complex import Complex

__all__ = ["grid", "polygon", "thicken", "toroid"]

#: a joint's offset point lies at most this many half-widths from the joint (sharp angles)
MITER_LIMIT = 4.0


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, not {value!r}")


def _count(name: str, value: int, least: int) -> None:
    if not isinstance(value, int) or value < least:
        raise ValueError(f"{name} must be an integer ≥ {least}, not {value!r}")


def grid(x: float, y: float, width: float, height: float, cols: int, rows: int) -> Complex:
    """A ``cols × rows`` grid of straight quads covering the rectangle at ``(x, y)`` (its top
    left corner) of ``width × height`` pixels; face ``row·cols + col``, its edges top, right,
    bottom, left. A disk: χ = 1.

    Raises
    ------
    ValueError
        A size that is not positive or a count below 1.
    """
    _positive("width", width)
    _positive("height", height)
    _count("cols", cols, 1)
    _count("rows", rows, 1)
    b = Builder()
    vertex = [
        [b.point((x + width * col / cols, y + height * row / rows, 0.0)) for col in range(cols + 1)]
        for row in range(rows + 1)
    ]
    across = [
        [b.line(vertex[r][c], vertex[r][c + 1]) for c in range(cols)] for r in range(rows + 1)
    ]
    down = [[b.line(vertex[r][c], vertex[r + 1][c]) for c in range(cols + 1)] for r in range(rows)]
    for r in range(rows):
        for c in range(cols):
            b.add_face([across[r][c], down[r][c + 1], across[r + 1][c], down[r][c]])
    return b.freeze()


def polygon(cx: float, cy: float, radius: float, sides: int) -> Complex:
    """A regular polygon of ``sides`` straight sides round ``(cx, cy)``, its first vertex at
    angle 0 (+x): ``sides`` triangles from the centre, each a quad whose last edge is its own
    zero-length edge at the centre. A disk: χ = 1.

    Raises
    ------
    ValueError
        A radius that is not positive or fewer than 3 sides.
    """
    _positive("radius", radius)
    _count("sides", sides, 3)
    b = Builder()
    centre = b.point((cx, cy, 0.0))
    rim = [
        b.point(
            (
                cx + radius * math.cos(2 * math.pi * k / sides),
                cy + radius * math.sin(2 * math.pi * k / sides),
                0.0,
            )
        )
        for k in range(sides)
    ]
    spokes = [b.line(centre, v) for v in rim]
    sides_ = [b.line(rim[k], rim[(k + 1) % sides]) for k in range(sides)]
    for k in range(sides):
        point = b.edge((centre, centre, centre, centre))
        b.add_face([spokes[k], sides_[k], spokes[(k + 1) % sides], point])
    return b.freeze()


def toroid(cx: float, cy: float, r_outer: float, r_inner: float, segments: int) -> Complex:
    """A ring of ``segments`` quads between circles of radius ``r_inner`` and ``r_outer``
    round ``(cx, cy)``: circular arcs outside and inside, straight radial edges. An annulus:
    χ = 0.

    Raises
    ------
    ValueError
        Radii not ``0 < r_inner < r_outer`` or fewer than 3 segments.
    """
    _positive("r_inner", r_inner)
    _positive("r_outer", r_outer)
    if r_inner >= r_outer:
        raise ValueError(f"r_inner ({r_inner}) must be less than r_outer ({r_outer})")
    _count("segments", segments, 3)
    b = Builder()
    step = 2 * math.pi / segments

    def ring(r: float) -> list[int]:
        return [
            b.point((cx + r * math.cos(k * step), cy + r * math.sin(k * step), 0.0))
            for k in range(segments)
        ]

    outer, inner = ring(r_outer), ring(r_inner)
    radial = [b.line(inner[k], outer[k]) for k in range(segments)]
    for k in range(segments):
        n = (k + 1) % segments
        out_arc = b.arc(outer[k], outer[n], (cx, cy), step)
        in_arc = b.arc(inner[k], inner[n], (cx, cy), step)
        b.add_face([radial[k], out_arc, radial[n], in_arc])
    return b.freeze()


def _check_graph(
    points: Sequence[Sequence[float]], edges: Sequence[Sequence[int]], width: float
) -> None:
    _positive("width", width)
    if not edges:
        raise ValueError("edges: the graph needs at least one segment")
    for i, p in enumerate(points):
        if len(p) != 2 or not all(math.isfinite(v) for v in p):
            raise ValueError(f"points[{i}]: expected two finite numbers (x, y), got {p!r}")
    seen: set[frozenset[int]] = set()
    for k, segment in enumerate(edges):
        if len(segment) != 2:
            raise ValueError(f"edges[{k}]: expected two point indices, got {segment!r}")
        for end in segment:
            if not 0 <= end < len(points):
                raise ValueError(f"edges[{k}]: point {end} does not exist ({len(points)} points)")
        a, b = segment
        if math.dist(points[a], points[b]) == 0:
            raise ValueError(f"edges[{k}]: its two ends are at the same place")
        if frozenset(segment) in seen:
            raise ValueError(f"edges[{k}]: the segment {a}–{b} is given twice")
        seen.add(frozenset(segment))


def _offset_point(
    at: Sequence[float], angle_a: float, angle_b: float, half: float
) -> tuple[float, float, float]:
    """The point ``half`` away from both offset lines of the directions at ``angle_a`` and
    (turning on) ``angle_b``: on their bisector (a mitre, limited for sharp angles)."""
    sweep = (angle_b - angle_a) % (2 * math.pi) or 2 * math.pi
    bisector = angle_a + sweep / 2
    distance = half / max(math.sin(sweep / 2), 1.0 / MITER_LIMIT)
    return (at[0] + distance * math.cos(bisector), at[1] + distance * math.sin(bisector), 0.0)


def thicken(
    points: Sequence[Sequence[float]], edges: Sequence[Sequence[int]], width: float
) -> Complex:
    """A drawn medial-axis graph (2D ``points`` and straight segments ``edges`` between them)
    thickened into one quad per segment, ``width`` pixels across. Where segments meet, their
    sides meet at mitre points (on the bisectors, at most ``MITER_LIMIT`` half-widths out): two
    segments share their end edge; at three or more, the polygon of mitre points is filled by
    triangles from the joint (quads with a zero-length edge there). An end is cut straight
    across. χ is the graph's (points on segments − segments): a tree gives a disk, χ = 1.

    Raises
    ------
    ValueError
        A point that is not two finite numbers, a segment naming no point, of zero length or
        given twice, no segment, or a width that is not positive.
    """
    _check_graph(points, edges, width)
    half = width / 2
    b = Builder()
    around: dict[int, list[tuple[float, int]]] = {}
    for k, (p, q) in enumerate(edges):
        for at, to in ((p, q), (q, p)):
            angle = math.atan2(points[to][1] - points[at][1], points[to][0] - points[at][0])
            around.setdefault(at, []).append((angle, k))
    # per (joint, segment): the offset points on the segment's left and right, the end edge
    left: dict[tuple[int, int], int] = {}
    right: dict[tuple[int, int], int] = {}
    end_edge: dict[tuple[int, int], int] = {}
    for v, spokes in around.items():
        spokes.sort()
        n = len(spokes)
        if n == 1:  # an end, cut straight across: left then right of the segment
            ahead = spokes[0][0]
            mitre = [
                b.point(_offset_point(points[v], ahead, ahead + math.pi, half)),
                b.point(_offset_point(points[v], ahead - math.pi, ahead, half)),
            ]
            left[v, spokes[0][1]], right[v, spokes[0][1]] = mitre
        else:
            mitre = [
                b.point(_offset_point(points[v], spokes[i][0], spokes[(i + 1) % n][0], half))
                for i in range(n)
            ]
            for i, (_, k) in enumerate(spokes):
                left[v, k], right[v, k] = mitre[i], mitre[i - 1]
        if n == 2:
            shared = b.line(mitre[1], mitre[0])
            for _, k in spokes:
                end_edge[v, k] = shared
        else:
            for _, k in spokes:
                end_edge[v, k] = b.line(right[v, k], left[v, k])
        if n >= 3:
            _fill_joint(b, points[v], mitre, [end_edge[v, k] for _, k in spokes])
    for k, (p, q) in enumerate(edges):
        # seen from p towards q, p's "left" mitre is on the +angle side; at q it is reversed
        side_a = b.line(right[p, k], left[q, k])
        side_b = b.line(right[q, k], left[p, k])
        b.add_face([side_a, end_edge[q, k], side_b, end_edge[p, k]])
    return b.freeze()


def _fill_joint(b: Builder, at: Sequence[float], mitre: list[int], ends: list[int]) -> None:
    """Triangles from the joint ``at`` to each end edge (mitre ``i - 1`` to mitre ``i``)."""
    centre = b.point((at[0], at[1], 0.0))
    spokes = [b.line(centre, m) for m in mitre]
    n = len(mitre)
    for i in range(n):
        point = b.edge((centre, centre, centre, centre))
        b.add_face([spokes[i - 1], ends[i], spokes[i], point])
