"""2-complexes (DESIGN.md §7): the paper's sketch-modeling structure, pure data.

Quadrilateral faces, each bounded by four cubic Bézier edges; an edge may belong to any
number of faces (three faces on one edge is what a manifold mesh cannot store). Points are
in canvas pixels, scene frame (x right, y down; ``z`` in pixels toward the viewer: a z-only
edit deforms the layer in depth and leaves what is visible unchanged). A face lists its four
edges in order around it; each edge may be run either way, and the shared end points tell
which. Corner ``k`` of a face sits at the start of its edge ``k`` (as the face runs it) and
carries the field value ``N`` there (``|N| ≤ 1``) and a thickness in ``[0, 1]``; corners left
out take defaults from the silhouette when the face is rasterised.

The interchange form (issue 14; ``docs/complex.md`` has a one-patch example)::

    {"format": "mock3d-complex", "version": 1,
     "points": [[x, y, z], ...],
     "edges":  [{"points": [i0, i1, i2, i3]}, ...],
     "faces":  [{"edges": [e0, e1, e2, e3], "visible": true,
                 "corners": [{"vector": [n0, n1], "thickness": t}, ...4]}]}

Validation errors name the point, edge or face (``faces[2].edges[1]: …``).
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

__all__ = [
    "FORMAT",
    "MAX_EDGES",
    "MAX_FACES",
    "MAX_POINTS",
    "Complex",
    "ComplexError",
    "Corner",
    "Edge",
    "Face",
    "face_corners",
    "from_json",
    "to_json",
]

FORMAT = "mock3d-complex"
MAX_POINTS = 20_000
MAX_EDGES = 10_000
MAX_FACES = 5_000

Finite = Annotated[float, Field(allow_inf_nan=False)]
Index = Annotated[int, Field(ge=0)]


class ComplexError(ValueError):
    """A 2-complex that is not valid; the message names the point, edge or face."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Edge(_Model):
    """A cubic Bézier curve through four points: ``points[0]`` and ``points[3]`` are its end
    vertices, ``points[1]`` and ``points[2]`` its inner control points."""

    points: tuple[Index, Index, Index, Index]


class Corner(_Model):
    """A face corner's field value ``N`` (scene frame, ``|N| ≤ 1``) and thickness."""

    vector: tuple[Finite, Finite]
    thickness: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0

    @model_validator(mode="after")
    def _unit_disk(self) -> Corner:
        if math.hypot(*self.vector) > 1.0 + 1e-9:
            raise ValueError(f"|vector| = {math.hypot(*self.vector):.6g} exceeds 1")
        return self


class Face(_Model):
    """A quad: four edges in order around it (each run either way), visible or not, and
    optionally the four corners (corner ``k`` at the start of edge ``k``)."""

    edges: tuple[Index, Index, Index, Index]
    visible: bool = True
    corners: tuple[Corner, Corner, Corner, Corner] | None = None
    #: the patch's four inner control points (indices into ``points``), row-major over the
    #: 4×4 Bézier net's inner 2×2; None: from the Coons rule
    interior: tuple[Index, Index, Index, Index] | None = None


_ONE_PATCH: dict[str, Any] = {
    "format": "mock3d-complex",
    "version": 1,
    "points": [[8, 8, 0], [24, 8, 0], [40, 8, 0], [56, 8, 0], [56, 24, 0], [56, 40, 0],
               [56, 56, 0], [40, 56, 0], [24, 56, 0], [8, 56, 0], [8, 40, 0], [8, 24, 0]],
    "edges": [{"points": [0, 1, 2, 3]}, {"points": [3, 4, 5, 6]},
              {"points": [6, 7, 8, 9]}, {"points": [9, 10, 11, 0]}],
    "faces": [{"edges": [0, 1, 2, 3]}],
}  # fmt: skip


class Complex(_Model):
    """A 2-complex: points ``(x, y, z)``, cubic edges, quad faces."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, json_schema_extra={"examples": [_ONE_PATCH]}
    )

    format: Literal["mock3d-complex"] = "mock3d-complex"
    version: Literal[1] = 1
    points: Annotated[list[tuple[Finite, Finite, Finite]], Field(max_length=MAX_POINTS)]
    edges: Annotated[list[Edge], Field(max_length=MAX_EDGES)]
    faces: Annotated[list[Face], Field(max_length=MAX_FACES)]

    @model_validator(mode="after")
    def _references(self) -> Complex:
        n_points, n_edges = len(self.points), len(self.edges)
        for e, edge in enumerate(self.edges):
            for k, p in enumerate(edge.points):
                if p >= n_points:
                    raise ValueError(
                        f"edges[{e}].points[{k}]: point {p} does not exist ({n_points} points)"
                    )
        for f, face in enumerate(self.faces):
            for k, e in enumerate(face.edges):
                if e >= n_edges:
                    raise ValueError(
                        f"faces[{f}].edges[{k}]: edge {e} does not exist ({n_edges} edges)"
                    )
            if face.interior is not None:
                for k, p in enumerate(face.interior):
                    if p >= n_points:
                        raise ValueError(
                            f"faces[{f}].interior[{k}]: point {p} does not exist "
                            f"({n_points} points)"
                        )
            face_corners(self, f)  # the edges close into a loop
        return self


def _ends(complex_: Complex, e: int) -> tuple[int, int]:
    points = complex_.edges[e].points
    return points[0], points[3]


def face_corners(complex_: Complex, f: int) -> tuple[list[int], list[bool]]:
    """Face ``f``'s corner vertices (corner ``k`` at the start of edge ``k`` as the face runs
    it) and, per edge, whether the face runs it backwards (from ``points[3]`` to ``points[0]``).

    Raises
    ------
    ValueError
        The edges do not close into a loop (the message names the face and the edge).
    """
    face = complex_.faces[f]
    ends = [_ends(complex_, e) for e in face.edges]
    # the start of edge 0 is the end it does not share with edge 1 (either end if edge 0 is
    # degenerate or both are shared, as in a face of two coincident edges)
    a0, b0 = ends[0]
    nxt = set(ends[1])
    if b0 in nxt:
        start, reversed_ = a0, [False]
    elif a0 in nxt:
        start, reversed_ = b0, [True]
    else:
        raise ValueError(
            f"faces[{f}].edges[1]: edge {face.edges[1]} shares no end with edge {face.edges[0]}"
        )
    corners = [start]
    at = b0 if not reversed_[0] else a0
    for k in range(1, 4):
        a, b = ends[k]
        if a == at:
            reversed_.append(False)
            corners.append(a)
            at = b
        elif b == at:
            reversed_.append(True)
            corners.append(b)
            at = a
        else:
            raise ValueError(
                f"faces[{f}].edges[{k}]: edge {face.edges[k]} does not start where edge "
                f"{face.edges[k - 1]} ends (point {at})"
            )
    if at != start:
        raise ValueError(
            f"faces[{f}]: its edges do not close (edge {face.edges[3]} ends at point {at}, "
            f"the face starts at point {start})"
        )
    return corners, reversed_


def from_json(data: str | bytes | dict[str, Any]) -> Complex:
    """A validated 2-complex from its interchange form.

    Raises
    ------
    ComplexError
        Malformed JSON or an invalid complex; the message names what is wrong and where.
    """
    try:
        raw = json.loads(data) if isinstance(data, (str, bytes)) else data
    except json.JSONDecodeError as error:
        raise ComplexError(f"not JSON: {error}") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise ComplexError(f'not a 2-complex: expected an object with "format": "{FORMAT}"')
    try:
        return Complex.model_validate(raw)
    except ValidationError as error:
        problems = []
        for item in error.errors():
            where = "".join(
                f"[{part}]" if isinstance(part, int) else f".{part}" for part in item["loc"]
            ).lstrip(".")
            message = str(item["msg"]).removeprefix("Value error, ")
            problems.append(f"{where}: {message}" if where else message)
        raise ComplexError("; ".join(problems)) from None


def to_json(complex_: Complex) -> str:
    """The interchange form (``from_json(to_json(c)) == c``)."""
    return complex_.model_dump_json(exclude_none=True)
