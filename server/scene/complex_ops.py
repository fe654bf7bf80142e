"""Operations on 2-complexes (DESIGN.md §7, issue 14): pure functions ``Complex → Complex``.

Each returns a new, validated complex and leaves its input unchanged; every face stays a quad
(a triangle is a quad with one zero-length edge). The creation operations live in
``complex_shapes`` and are re-exported here; the group operations in ``complex_group``.
``docs/conventions.md`` ("2-complex operations (issue 14)") defines each in one line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from server.scene._complex_build import Builder, de_casteljau, is_degenerate, lerp_corner
from server.scene.complex import Complex
from server.scene.complex_group import extrude, wrinkle
from server.scene.complex_shapes import grid, polygon, thicken, toroid

__all__ = [
    "edge_faces",
    "euler_characteristic",
    "extrude",
    "grid",
    "insert_handle",
    "insert_quad",
    "move_points",
    "polygon",
    "remove_quad",
    "split_edge",
    "split_face",
    "thicken",
    "toroid",
    "wrinkle",
]


def edge_faces(complex_: Complex) -> dict[int, list[int]]:
    """Every edge's faces (in face order; an edge on no face maps to ``[]``)."""
    return Builder.of(complex_).edge_faces()


def euler_characteristic(complex_: Complex) -> int:
    """χ = V − E + F: distinct vertices (edge end points), edges and faces. A zero-length
    edge (four points that are one vertex) is a point, not an edge: it is not counted, so a
    triangle counts as a triangle."""
    vertices = {p for edge in complex_.edges for p in (edge.points[0], edge.points[3])}
    edges = sum(1 for edge in complex_.edges if not is_degenerate(edge.points))
    return len(vertices) - edges + len(complex_.faces)


def _check_edge(complex_: Complex, edge: int) -> None:
    if not 0 <= edge < len(complex_.edges):
        raise ValueError(f"edge {edge} does not exist ({len(complex_.edges)} edges)")


def _check_face(complex_: Complex, face: int) -> None:
    if not 0 <= face < len(complex_.faces):
        raise ValueError(f"face {face} does not exist ({len(complex_.faces)} faces)")


def move_points(complex_: Complex, moves: Mapping[int, Sequence[float | None]]) -> Complex:
    """Points set to new ``(x, y, z)``; ``None`` keeps that coordinate, so ``{i: (None, None,
    z)}`` is a z-only edit (x, y, hence what is visible, unchanged).

    Raises
    ------
    ValueError
        A point that does not exist, or a move that is not three finite numbers or None.
    """
    points = list(complex_.points)
    for i, move in moves.items():
        if not 0 <= i < len(points):
            raise ValueError(f"point {i} does not exist ({len(points)} points)")
        if len(move) != 3 or not all(v is None or math.isfinite(v) for v in move):
            raise ValueError(f"point {i}: a move is (x, y, z), each a finite number or None")
        x, y, z = (
            old if new is None else float(new) for old, new in zip(points[i], move, strict=True)
        )
        points[i] = (x, y, z)
    return complex_.model_copy(update={"points": points})


def split_edge(complex_: Complex, edge: int, t: float = 0.5) -> Complex:
    """Edge ``edge`` split at parameter ``t`` (de Casteljau), boundary to boundary: each face
    on it is split in two by a straight edge from the split point to the facing point of the
    opposite edge (the same fraction along the face), which is split in turn, and so on
    through the faces there until the loop reaches the boundary or closes. Split faces keep
    their corners, the new ones interpolated, and drop explicit interior points.

    Raises
    ------
    ValueError
        An edge that does not exist, ``t`` outside (0, 1), or a loop that crosses itself.
    """
    _check_edge(complex_, edge)
    if not 0 < t < 1:
        raise ValueError(f"t must lie in (0, 1), not {t!r}")
    b = Builder.of(complex_)
    users = b.edge_faces()
    todo = [(edge, t)]
    split: dict[int, float] = {}
    faces: dict[int, tuple[int, float]] = {}
    while todo:  # the loop of faces crossed: edge → its faces → their opposite edges
        e, te = todo.pop()
        if e in split:
            continue
        split[e] = te
        for f in users[e]:
            corners, backwards = b.corners_of(f)
            k = b.faces[f].edges.index(e)
            if f in faces and faces[f][0] % 2 != k % 2:
                raise ValueError(f"the split of edge {edge} crosses itself in face {f}")
            s = 1 - te if backwards[k] else te  # along the face's way round
            faces.setdefault(f, (k, s))
            o = b.faces[f].edges[(k + 2) % 4]
            todo.append((o, s if backwards[(k + 2) % 4] else 1 - s))
    halves = {e: _split_one(b, e, te) for e, te in split.items()}
    for f, (k, s) in sorted(faces.items(), reverse=True):  # inserting after f keeps < f
        _split_face_at(b, f, k, s, halves)
    b.drop(split, [p for e in split for p in complex_.edges[e].points[1:3]])
    return b.freeze()


def _split_one(b: Builder, e: int, t: float) -> tuple[int, int, int]:
    """Edge ``e`` cut at ``t``: (the half from ``points[0]``, the half to ``points[3]``,
    the split vertex)."""
    p = b.edges[e]
    if is_degenerate(p):
        return b.edge(p), b.edge(p), p[0]
    first, middle, second = de_casteljau([b.points[i] for i in p], t)
    m = b.point(middle)
    one = b.edge((p[0], b.point(first[0]), b.point(first[1]), m))
    two = b.edge((m, b.point(second[0]), b.point(second[1]), p[3]))
    return one, two, m


def _split_face_at(
    b: Builder, f: int, k: int, s: float, halves: dict[int, tuple[int, int, int]]
) -> None:
    """Face ``f`` cut from edge ``k`` (at ``s`` along the face) to edge ``k + 2``."""
    face = b.faces[f]
    _, backwards = b.corners_of(f)
    edges = list(face.edges)
    k2 = (k + 2) % 4
    one, two, m = halves[edges[k]]
    one2, two2, n = halves[edges[k2]]
    ka, kb = (two, one) if backwards[k] else (one, two)  # as the face runs: first, second
    oa, ob = (two2, one2) if backwards[k2] else (one2, two2)
    cut = b.line(m, n)
    a_edges, b_edges = list(edges), list(edges)
    a_edges[k], a_edges[(k + 1) % 4], a_edges[k2] = ka, cut, ob
    b_edges[k], b_edges[k2], b_edges[(k + 3) % 4] = kb, oa, cut
    corners_a = corners_b = None
    if face.corners is not None:
        c = face.corners
        at_m = lerp_corner(c[k], c[(k + 1) % 4], s)
        at_n = lerp_corner(c[k2], c[(k + 3) % 4], 1 - s)
        corners_a, corners_b = list(c), list(c)
        corners_a[(k + 1) % 4], corners_a[k2] = at_m, at_n
        corners_b[k], corners_b[(k + 3) % 4] = at_m, at_n
    face.edges, face.corners, face.interior = a_edges, corners_a, None
    b.faces.insert(f + 1, type(face)(edges=b_edges, visible=face.visible, corners=corners_b))


def split_face(complex_: Complex, face: int, direction: int = 0) -> Complex:
    """Face ``face`` split along a diagonal, from its corner ``direction`` (0 or 1) to the
    opposite corner, into two triangles, each a quad whose last edge is a zero-length edge at
    the diagonal's start. Nothing else changes: F + 1, E + 1 (zero-length edges are points),
    χ unchanged. The triangles keep the face's corners (the repeated corner once more) and
    drop explicit interior points.

    Raises
    ------
    ValueError
        A face that does not exist or a direction other than 0 or 1.
    """
    _check_face(complex_, face)
    if direction not in (0, 1):
        raise ValueError(f"direction must be 0 or 1 (which diagonal), not {direction!r}")
    b = Builder.of(complex_)
    old = b.faces[face]
    corners, _ = b.corners_of(face)
    k = direction
    start, end = corners[k], corners[k + 2]
    diagonal = b.line(start, end)
    edges = old.edges
    one = [edges[k], edges[k + 1], diagonal, b.edge((start,) * 4)]
    two = [edges[(k + 2) % 4], edges[(k + 3) % 4], diagonal, b.edge((end,) * 4)]
    c = old.corners
    old.edges, old.interior = one, None
    old.corners = None if c is None else [c[k], c[k + 1], c[k + 2], c[k]]
    b.faces.insert(face + 1, type(old)(edges=two, visible=old.visible))
    if c is not None:
        b.faces[face + 1].corners = [c[k + 2], c[(k + 3) % 4], c[k], c[k + 2]]
    return b.freeze()


def _attach(b: Builder, e: int, offset: Sequence[float]) -> None:
    """A new quad on edge ``e``: the edge, a copy of it moved by ``offset`` (dx, dy, dz),
    and straight edges between their ends."""
    p = b.edges[e]
    moved = [b.point(tuple(v + d for v, d in zip(b.points[i], offset, strict=True))) for i in p]
    far = b.edge((moved[0], moved[1], moved[2], moved[3]))
    b.add_face([e, b.line(p[3], moved[3]), far, b.line(moved[0], p[0])])


def _faces_on(complex_: Complex, edge: int, want: int, operation: str, other: str) -> Builder:
    _check_edge(complex_, edge)
    if is_degenerate(complex_.edges[edge].points):
        raise ValueError(f"edge {edge} is a zero-length edge (a point): {operation} needs a curve")
    b = Builder.of(complex_)
    faces = b.edge_faces()[edge]
    if len(faces) != want:
        need = "a boundary edge (one face)" if want == 1 else "an edge with two faces"
        raise ValueError(
            f"edge {edge} has {len(faces)} face{'s' * (len(faces) != 1)}: {operation} needs "
            f"{need} ({other})"
        )
    return b


def insert_quad(complex_: Complex, edge: int, distance: float) -> Complex:
    """A new quad on the boundary edge ``edge``, outside its face: the far side is the edge
    moved ``distance`` pixels along its normal away from the face (the side away from the
    face's corners' mean), joined by straight edges. V + 2, E + 3, F + 1: χ unchanged.

    Raises
    ------
    ValueError
        An edge that does not exist, is zero-length or is not on the boundary (one face), or a
        distance that is not positive.
    """
    b = _faces_on(complex_, edge, 1, "insert_quad", "insert_handle adds a face to two")
    if not (math.isfinite(distance) and distance > 0):
        raise ValueError(f"distance must be a positive number, not {distance!r}")
    (face,) = b.edge_faces()[edge]
    corners, _ = b.corners_of(face)
    p0, p3 = (b.points[i] for i in b.ends(edge))
    length = math.hypot(p3[0] - p0[0], p3[1] - p0[1])
    if length == 0:
        raise ValueError(f"edge {edge} starts and ends at one point: it has no normal")
    normal = ((p0[1] - p3[1]) / length, (p3[0] - p0[0]) / length)
    cx = sum(b.points[c][0] for c in corners) / 4 - (p0[0] + p3[0]) / 2
    cy = sum(b.points[c][1] for c in corners) / 4 - (p0[1] + p3[1]) / 2
    sign = -1.0 if normal[0] * cx + normal[1] * cy > 0 else 1.0
    _attach(b, edge, (sign * distance * normal[0], sign * distance * normal[1], 0.0))
    return b.freeze()


def insert_handle(complex_: Complex, edge: int, offset: Sequence[float]) -> Complex:
    """A new quad on ``edge``, which has two faces, so that it has three (a 2-complex no
    manifold mesh stores): the far side is the edge moved by ``offset`` (dx, dy, dz), joined
    by straight edges. V + 2, E + 3, F + 1: χ unchanged.

    Raises
    ------
    ValueError
        An edge that does not exist, is zero-length or has other than two faces, or an offset
        that is not three finite numbers with some x or y.
    """
    b = _faces_on(complex_, edge, 2, "insert_handle", "insert_quad is for a boundary edge")
    if len(offset) != 3 or not all(math.isfinite(v) for v in offset):
        raise ValueError(f"offset must be three finite numbers (dx, dy, dz), not {offset!r}")
    if offset[0] == offset[1] == 0:
        raise ValueError("offset moves only in z: the handle would have no area to see")
    _attach(b, edge, offset)
    return b.freeze()


def remove_quad(complex_: Complex, face: int) -> Complex:
    """Face ``face`` removed, with its edges no other face uses and the points that no
    remaining edge or face uses (indices after them move down). A corner face of a grid:
    F − 1, E − 2, V − 1, χ unchanged; an inner face: F − 1, a hole, χ − 1.

    Raises
    ------
    ValueError
        A face that does not exist.
    """
    _check_face(complex_, face)
    b = Builder.of(complex_)
    gone = b.faces.pop(face)
    points = [p for e in gone.edges for p in b.edges[e]] + list(gone.interior or ())
    b.drop(gone.edges, points)
    return b.freeze()
