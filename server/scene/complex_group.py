"""Group operations on 2-complexes (DESIGN.md §7, issue 14): extrude and wrinkle.

A group is a list of face indices. Its boundary is its faces' edges that are not zero-length
and lie on one face of the group or on any face outside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from server.scene._complex_build import Builder, Point, is_degenerate
from server.scene.complex import Complex

__all__ = ["extrude", "wrinkle"]


def _group(complex_: Complex, faces: Sequence[int]) -> list[int]:
    if not faces:
        raise ValueError("faces: the group is empty")
    for f in faces:
        if not (isinstance(f, int) and 0 <= f < len(complex_.faces)):
            raise ValueError(f"faces: face {f!r} does not exist ({len(complex_.faces)} faces)")
    if len(set(faces)) != len(faces):
        raise ValueError("faces: a face is named twice")
    return list(faces)


def _boundary(b: Builder, group: set[int]) -> list[int]:
    inside: dict[int, int] = {}
    outside: set[int] = set()
    for f, face in enumerate(b.faces):
        for e in face.edges:
            if f in group:
                inside[e] = inside.get(e, 0) + 1
            else:
                outside.add(e)
    return [
        e for e, n in inside.items() if not is_degenerate(b.edges[e]) and (n == 1 or e in outside)
    ]


def _finite(name: str, values: Sequence[float], count: int) -> None:
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {count} finite numbers, not {values!r}")


def extrude(complex_: Complex, faces: Sequence[int], offset: Sequence[float]) -> Complex:
    """The group moved by ``offset`` (dx, dy, dz) on copies of its points, and one new quad
    on each boundary edge joining it to its moved copy (straight edges from each boundary
    vertex to its copy); faces outside keep the old edges, old points and edges only the group
    used are dropped. F + (boundary edges); χ unchanged.

    Raises
    ------
    ValueError
        An empty group, a face that does not exist or is named twice, or an offset that is not
        three finite numbers.
    """
    group = _group(complex_, faces)
    _finite("offset", offset, 3)
    b = Builder.of(complex_)
    members = set(group)
    boundary = _boundary(b, members)
    used = {p for f in group for e in b.faces[f].edges for p in b.edges[e]}
    used.update(p for f in group for p in b.faces[f].interior or ())
    copy = {
        p: b.point(tuple(v + d for v, d in zip(b.points[p], offset, strict=True)))
        for p in sorted(used)
    }
    moved: dict[int, int] = {}
    for f in group:
        face = b.faces[f]
        for k, e in enumerate(face.edges):
            if e not in moved:
                p = b.edges[e]
                moved[e] = b.edge((copy[p[0]], copy[p[1]], copy[p[2]], copy[p[3]]))
            face.edges[k] = moved[e]
        if face.interior is not None:
            face.interior = [copy[p] for p in face.interior]
    rails: dict[int, int] = {}
    for e in boundary:
        ends = b.ends(e)
        for v in ends:
            if v not in rails:
                rails[v] = b.line(v, copy[v])
        b.add_face([e, rails[ends[1]], moved[e], rails[ends[0]]])
    b.drop(moved, used)
    return b.freeze()


def _coons_interior(net: list[list[Point]]) -> None:
    """The 4×4 net's inner 2×2 from its border by the discrete Coons rule (it reproduces
    bilinear nets)."""
    for i in (1, 2):
        for j in (1, 2):
            u, v = j / 3, i / 3
            net[i][j] = tuple(  # type: ignore[assignment]
                (1 - v) * net[0][j][a]
                + v * net[3][j][a]
                + (1 - u) * net[i][0][a]
                + u * net[i][3][a]
                - (1 - u) * (1 - v) * net[0][0][a]
                - u * (1 - v) * net[0][3][a]
                - (1 - u) * v * net[3][0][a]
                - u * v * net[3][3][a]
                for a in range(3)
            )


def _net(b: Builder, f: int) -> list[list[Point]]:
    """Face ``f``'s 4×4 Bézier net: row 0 along edge 0 as the face runs it, column 3 along
    edge 1, row 3 along edge 2 backwards, column 0 along edge 3 backwards."""
    _, backwards = b.corners_of(f)
    runs = []
    for k, e in enumerate(b.faces[f].edges):
        p = list(b.edges[e])
        runs.append([b.points[i] for i in (p[::-1] if backwards[k] else p)])
    zero = (0.0, 0.0, 0.0)
    net = [[zero] * 4 for _ in range(4)]
    for j in range(4):
        net[0][j], net[3][j] = runs[0][j], runs[2][3 - j]
        net[j][3], net[j][0] = runs[1][j], runs[3][3 - j]
    _coons_interior(net)
    return net


def wrinkle(
    complex_: Complex,
    faces: Sequence[int],
    amplitude: float,
    waves: float,
    angle_deg: float = 0.0,
) -> Complex:
    """A z-only edit: the group's points off its boundary (vertices and inner control points
    of its inner edges, and each face's four interior control points, made explicit from the
    Coons rule where they were not given) move in z by ``amplitude · sin(2π · waves · s)``,
    ``s`` in [0, 1] across the group's extent in the direction ``angle_deg`` (0 = +x, 90 =
    +y). Points any boundary edge or outside face uses stay put: x, y, F and χ unchanged.

    Raises
    ------
    ValueError
        An empty group, a face that does not exist or is named twice, or an amplitude or
        waves that is not finite.
    """
    group = _group(complex_, faces)
    _finite("amplitude", [amplitude], 1)
    _finite("waves", [waves], 1)
    b = Builder.of(complex_)
    members = set(group)
    fixed = {p for e in _boundary(b, members) for p in b.edges[e]}
    fixed.update(
        p
        for f, face in enumerate(b.faces)
        if f not in members
        for e in face.edges
        for p in b.edges[e]
    )
    fixed.update(
        p for f, face in enumerate(b.faces) if f not in members for p in face.interior or ()
    )
    for f in group:
        face = b.faces[f]
        if face.interior is None:
            net = _net(b, f)
            face.interior = [b.point(net[i][j]) for i in (1, 2) for j in (1, 2)]
    moving = {p for f in group for e in b.faces[f].edges for p in b.edges[e]}
    moving.update(p for f in group for p in b.faces[f].interior or ())
    moving -= fixed
    direction = (math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg)))
    along = {
        p: b.points[p][0] * direction[0] + b.points[p][1] * direction[1]
        for f in group
        for e in b.faces[f].edges
        for p in b.edges[e]
    }
    low, high = min(along.values()), max(along.values())
    extent = high - low or 1.0
    for p in sorted(moving):
        x, y, z = b.points[p]
        s = (x * direction[0] + y * direction[1] - low) / extent
        b.points[p] = (x, y, z + amplitude * math.sin(2 * math.pi * waves * s))
    return b.freeze()
