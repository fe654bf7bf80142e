"""A mutable working copy of a 2-complex for the operations of ``complex_ops`` (private).

Operations copy the complex into a :class:`Builder`, edit lists, and freeze the result into a
new, validated :class:`~server.scene.complex.Complex`; the input is never touched.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from server.scene.complex import Complex, Corner, Edge, Face

Point = tuple[float, float, float]
EdgePoints = tuple[int, int, int, int]
T = TypeVar("T")


@dataclass
class FaceData:
    """A face being edited: four edge indices, and what the frozen :class:`Face` carries."""

    edges: list[int]
    visible: bool = True
    corners: list[Corner] | None = None
    interior: list[int] | None = None


@dataclass
class Builder:
    """Points, edges and faces as plain lists."""

    points: list[Point] = field(default_factory=list)
    edges: list[EdgePoints] = field(default_factory=list)
    faces: list[FaceData] = field(default_factory=list)

    @classmethod
    def of(cls, complex_: Complex) -> Builder:
        return cls(
            points=list(complex_.points),
            edges=[edge.points for edge in complex_.edges],
            faces=[
                FaceData(
                    edges=list(face.edges),
                    visible=face.visible,
                    corners=None if face.corners is None else list(face.corners),
                    interior=None if face.interior is None else list(face.interior),
                )
                for face in complex_.faces
            ],
        )

    def point(self, p: Sequence[float]) -> int:
        self.points.append((float(p[0]), float(p[1]), float(p[2])))
        return len(self.points) - 1

    def edge(self, points: EdgePoints) -> int:
        self.edges.append(points)
        return len(self.edges) - 1

    def line(self, a: int, b: int) -> int:
        """A straight edge from vertex ``a`` to ``b`` (inner control points at 1/3 and 2/3)."""
        pa, pb = self.points[a], self.points[b]
        inner = [self.point(lerp(pa, pb, t)) for t in (1 / 3, 2 / 3)]
        return self.edge((a, inner[0], inner[1], b))

    def arc(self, a: int, b: int, centre: Sequence[float], sweep: float) -> int:
        """A circular arc from vertex ``a`` to ``b`` about ``centre`` (x, y), ``sweep`` radians
        (the usual cubic approximation: handles ``4/3·tan(sweep/4)·radius`` long)."""
        k = 4.0 / 3.0 * math.tan(sweep / 4.0)
        pa, pb = self.points[a], self.points[b]
        ha = (pa[0] - k * (pa[1] - centre[1]), pa[1] + k * (pa[0] - centre[0]), pa[2])
        hb = (pb[0] + k * (pb[1] - centre[1]), pb[1] - k * (pb[0] - centre[0]), pb[2])
        return self.edge((a, self.point(ha), self.point(hb), b))

    def ends(self, e: int) -> tuple[int, int]:
        return self.edges[e][0], self.edges[e][3]

    def corners_of(self, f: int) -> tuple[list[int], list[bool]]:
        """Face ``f``'s corner vertices and which edges it runs backwards (as ``face_corners``)."""
        ends = [self.ends(e) for e in self.faces[f].edges]
        a0, b0 = ends[0]
        start, at, backwards = (a0, b0, [False]) if b0 in ends[1] else (b0, a0, [True])
        corners = [start]
        for a, b in ends[1:]:
            backwards.append(b == at and a != at)
            corners.append(at)
            at = a if backwards[-1] else b
        return corners, backwards

    def add_face(self, edges: Iterable[int], corners: list[Corner] | None = None) -> int:
        self.faces.append(FaceData(edges=list(edges), corners=corners))
        return len(self.faces) - 1

    def edge_faces(self) -> dict[int, list[int]]:
        users: dict[int, list[int]] = {e: [] for e in range(len(self.edges))}
        for f, face in enumerate(self.faces):
            for e in face.edges:
                if f not in users[e]:
                    users[e].append(f)
        return users

    def drop(self, edges: Iterable[int], points: Iterable[int]) -> None:
        """Drop the given edges that no face uses, then the given points that no edge or face
        interior uses, renumbering what is left (in order)."""
        used_edges = {e for face in self.faces for e in face.edges}
        gone_edges = set(edges) - used_edges
        edge_map = _renumber(len(self.edges), gone_edges)
        self.edges = [p for e, p in enumerate(self.edges) if e not in gone_edges]
        for face in self.faces:
            face.edges = [edge_map[e] for e in face.edges]
        used_points = {p for edge in self.edges for p in edge}
        used_points.update(p for face in self.faces for p in face.interior or ())
        gone_points = set(points) - used_points
        point_map = _renumber(len(self.points), gone_points)
        self.points = [p for i, p in enumerate(self.points) if i not in gone_points]
        self.edges = [
            (point_map[a], point_map[b], point_map[c], point_map[d]) for a, b, c, d in self.edges
        ]
        for face in self.faces:
            if face.interior is not None:
                face.interior = [point_map[p] for p in face.interior]

    def freeze(self) -> Complex:
        return Complex(
            points=list(self.points),
            edges=[Edge(points=points) for points in self.edges],
            faces=[
                Face(
                    edges=(face.edges[0], face.edges[1], face.edges[2], face.edges[3]),
                    visible=face.visible,
                    corners=None if face.corners is None else _four(face.corners),
                    interior=None if face.interior is None else _four(face.interior),
                )
                for face in self.faces
            ],
        )


def _four(items: list[T]) -> tuple[T, T, T, T]:
    return items[0], items[1], items[2], items[3]


def _renumber(count: int, gone: set[int]) -> dict[int, int]:
    kept = [i for i in range(count) if i not in gone]
    return {old: new for new, old in enumerate(kept)}


def lerp(a: Sequence[float], b: Sequence[float], t: float) -> Point:
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]))


def de_casteljau(
    control: Sequence[Point], t: float
) -> tuple[tuple[Point, Point], Point, tuple[Point, Point]]:
    """A cubic's split at ``t``: the first half's inner points, the split point, the second
    half's inner points."""
    p0, p1, p2, p3 = control
    a, b, c = lerp(p0, p1, t), lerp(p1, p2, t), lerp(p2, p3, t)
    d, e = lerp(a, b, t), lerp(b, c, t)
    return (a, d), lerp(d, e, t), (e, c)


def lerp_corner(a: Corner, b: Corner, t: float) -> Corner:
    """The corner between ``a`` and ``b`` (linear; inside the unit disk as both ends are)."""
    vector = (
        a.vector[0] + t * (b.vector[0] - a.vector[0]),
        a.vector[1] + t * (b.vector[1] - a.vector[1]),
    )
    return Corner(vector=vector, thickness=a.thickness + t * (b.thickness - a.thickness))


def is_degenerate(points: EdgePoints) -> bool:
    """A zero-length edge: its four points are one vertex."""
    return len(set(points)) == 1
