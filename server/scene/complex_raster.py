"""Rasterising a 2-complex into a layer's shape and depth channels (DESIGN.md §7, issue 14).

Each visible face is a tensor-product cubic Bézier patch over ``(u, v) ∈ [0, 1]²``:

* corner 0 at ``(0, 0)``, corner 1 at ``(1, 0)``, corner 2 at ``(1, 1)``, corner 3 at
  ``(0, 1)``; edge 0 is ``v = 0`` (``u`` = its parameter), edge 1 is ``u = 1``, edge 2 is
  ``v = 1`` and edge 3 is ``u = 0`` (edges 2 and 3 run against ``u`` and ``v``, as the
  face runs them);
* along edge ``k`` the vector function is the two corner vectors written in the edge's
  frame (unit tangent ``T``, normal ``T⊥``) at its two ends, interpolated linearly in that
  frame and turned with the frame along the curve (a straight edge interpolates the corner
  vectors linearly); the thickness is linear along the edge;
* inside, the bilinearly blended Coons patch of the four edge functions gives the field
  and the thickness; positions ``(x, y, z)`` come from the 4×4 Bézier net, whose inner
  control points follow the Coons rule (so that the net *is* the Coons patch of its four
  edges) unless the face lists ``interior``.

A pixel's ``(u, v)`` is found by Newton's method on the patch's ``(x, y)``, started from
the nearest point of a fine ``(u, v)`` sampling: exact (to about 1e-9 px) wherever the
patch is one sheet, and exactly the boundary functions on the boundary. The domain is
anti-aliased by supersampling (``supersample²`` samples per pixel, the middle one at the
pixel centre). Later faces cover earlier ones where they overlap. Corners left out come
from the silhouette (:func:`default_corners`; docs/conventions.md "2-complexes").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree  # type: ignore[import-untyped]

from server.scene.complex import Complex, Corner, face_corners
from server.scene.shapemap import gl_to_scene

__all__ = [
    "FacePatch",
    "coons",
    "default_corners",
    "depth_png",
    "face_patch",
    "rasterize",
]

Curve = Callable[[np.ndarray], np.ndarray]

#: Newton iterations and the residual (px) under which a sample is on the patch.
_NEWTON_STEPS = 24
_ON_PATCH_PX = 1e-5
#: Rows of pixels rasterised together (bounds the memory of the supersampled grids).
_BAND_ROWS = 32


def _bernstein(t: np.ndarray) -> np.ndarray:
    """Cubic Bernstein basis at ``t``, shape ``t.shape + (4,)``."""
    s = 1.0 - t
    return np.stack([s * s * s, 3.0 * s * s * t, 3.0 * s * t * t, t * t * t], axis=-1)


def _bernstein_d(t: np.ndarray) -> np.ndarray:
    """Derivative of :func:`_bernstein` in ``t``."""
    s = 1.0 - t
    return np.stack(
        [-3.0 * s * s, 3.0 * s * (s - 2.0 * t), 3.0 * t * (2.0 * s - t), 3.0 * t * t], -1
    )


def _bezier(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of the cubic with control points ``ctrl`` (4, d) at ``t``: ``t.shape + (d,)``."""
    return _bernstein(t) @ ctrl


def _tensor(bu: np.ndarray, bv: np.ndarray, net: np.ndarray) -> np.ndarray:
    """``Σ_ij bu_i·bv_j·net[i, j]`` for bases of shape (..., 4) and a net (4, 4, d)."""
    weights = (bu[..., :, None] * bv[..., None, :]).reshape(*bu.shape[:-1], 16)
    return np.asarray(weights @ net.reshape(16, -1))


def coons(
    bottom: Curve, top: Curve, left: Curve, right: Curve, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """The bilinearly blended Coons patch of four boundary functions.

    Parameters
    ----------
    bottom, top : callable
        ``f(u)`` on ``v = 0`` and on ``v = 1``, ``u`` from 0 to 1; each returns an array of
        shape ``u.shape + (d,)``.
    left, right : callable
        ``f(v)`` on ``u = 0`` and on ``u = 1``, ``v`` from 0 to 1.
    u, v : ndarray of the same shape

    Returns
    -------
    ndarray of shape ``u.shape + (d,)``
        ``(1−v)·bottom(u) + v·top(u) + (1−u)·left(v) + u·right(v)`` minus the bilinear
        interpolant of the four corners (taken from ``bottom`` and ``top``). On each side it
        is that side's function (where the functions meet at the corners), and for linear
        boundary functions it is the bilinear interpolant.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    zero, one = np.zeros(1), np.ones(1)
    p00, p10 = bottom(zero)[0], bottom(one)[0]
    p01, p11 = top(zero)[0], top(one)[0]
    uu, vv = u[..., None], v[..., None]
    # grouped so that each side's correction vanishes on that side
    return (
        (1.0 - vv) * bottom(u)
        + vv * top(u)
        + (1.0 - uu) * (left(v) - (1.0 - vv) * p00 - vv * p01)
        + uu * (right(v) - (1.0 - vv) * p10 - vv * p11)
    )


def _unit_tangent(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit tangent of the planar cubic ``ctrl`` (4, 2) at ``t``; where the derivative
    vanishes (a control point on its end point), the direction of a short chord."""
    d = _bernstein_d(t) @ ctrl
    length = np.linalg.norm(d, axis=-1)
    scale = 1.0 + float(np.max(np.abs(ctrl)))
    weak = length < 1e-9 * scale
    if np.any(weak):
        h = 1e-3
        tw = t[weak]
        chord = _bezier(ctrl, np.minimum(tw + h, 1.0)) - _bezier(ctrl, np.maximum(tw - h, 0.0))
        d = d.copy()
        d[weak] = chord
        length = np.linalg.norm(d, axis=-1)
    return d / np.where(length > 0.0, length, 1.0)[..., None]


def _degenerate(ctrl: np.ndarray) -> bool:
    """An edge whose four control points coincide in ``(x, y)`` (a collapsed edge)."""
    return bool(np.max(np.ptp(ctrl, axis=0)) < 1e-9 * (1.0 + float(np.max(np.abs(ctrl)))))


def _edge_vectors(ctrl: np.ndarray, start: np.ndarray, end: np.ndarray) -> Curve:
    """The vector function along one edge (``ctrl`` in ``(x, y)``, as the face runs it)."""
    if _degenerate(ctrl):
        return lambda t: (1.0 - t)[..., None] * start + t[..., None] * end

    def frame(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tangent = _unit_tangent(ctrl, t)
        return tangent, np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1)

    (t0,), (n0,) = frame(np.zeros(1))
    (t1,), (n1,) = frame(np.ones(1))
    a0 = np.array([start @ t0, start @ n0])
    a1 = np.array([end @ t1, end @ n1])

    def along(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        tangent, normal = frame(t)
        a = (1.0 - t)[..., None] * a0 + t[..., None] * a1
        return a[..., :1] * tangent + a[..., 1:] * normal

    return along


def _linear(start: np.ndarray, end: np.ndarray) -> Curve:
    return lambda t: (1.0 - t)[..., None] * start + t[..., None] * end


@dataclass(frozen=True)
class FacePatch:
    """One face as a patch over ``(u, v) ∈ [0, 1]²`` (the module docstring has the layout).

    Attributes
    ----------
    edges : ndarray of shape (4, 4, 3)
        Each edge's control points ``(x, y, z)`` as the face runs it.
    net : ndarray of shape (4, 4, 3)
        The Bézier net, ``net[i, j]`` with ``i`` along ``u`` and ``j`` along ``v``.
    corners : tuple of 4 Corner
        The corners it rasterises with (its own, or the defaults).
    """

    edges: np.ndarray
    net: np.ndarray
    corners: tuple[Corner, Corner, Corner, Corner]

    def _sides(self, functions: list[Curve]) -> tuple[Curve, Curve, Curve, Curve]:
        """``bottom, top, left, right`` from per-edge functions of the edges' own parameter."""
        e0, e1, e2, e3 = functions
        return (e0, lambda u: e2(1.0 - u), lambda v: e3(1.0 - v), e1)

    def edge_field(self, k: int) -> Curve:
        """The vector function along edge ``k``, of the edge's parameter as the face runs it."""
        vectors = [np.array(c.vector, dtype=np.float64) for c in self.corners]
        return _edge_vectors(self.edges[k, :, :2], vectors[k], vectors[(k + 1) % 4])

    def field(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The Coons field, shape ``u.shape + (2,)`` (scene frame)."""
        return coons(*self._sides([self.edge_field(k) for k in range(4)]), u, v)

    def thickness(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The Coons thickness (the corners' bilinear interpolant), shape ``u.shape``."""
        t = [np.array([c.thickness]) for c in self.corners]
        linear = [_linear(t[k], t[(k + 1) % 4]) for k in range(4)]
        return np.asarray(coons(*self._sides(linear), u, v)[..., 0])

    def coons_position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The Coons patch of the four edge curves, ``(x, y, z)``."""
        curves = [self._curve(k) for k in range(4)]
        return coons(*self._sides(curves), u, v)

    def _curve(self, k: int) -> Curve:
        ctrl = self.edges[k]
        return lambda t: _bezier(ctrl, np.asarray(t, dtype=np.float64))

    def position(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The tensor-product patch ``(x, y, z)``, shape ``u.shape + (3,)``."""
        bu = _bernstein(np.asarray(u, dtype=np.float64))
        bv = _bernstein(np.asarray(v, dtype=np.float64))
        return _tensor(bu, bv, self.net)

    def _xy_and_partials(
        self, u: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bu, bv = _bernstein(u), _bernstein(v)
        du, dv = _bernstein_d(u), _bernstein_d(v)
        net = self.net[..., :2]
        return _tensor(bu, bv, net), _tensor(du, bv, net), _tensor(bu, dv, net)

    def invert(
        self, points: np.ndarray, u: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(u, v)`` on the patch under ``points`` (m, 2), by Newton from ``(u, v)``.

        Returns ``u, v`` and whether each point is on the patch (residual below 1e-5 px with
        ``(u, v)`` kept in the unit square: a point off the patch ends on its boundary,
        away from the point).
        """
        u, v = u.astype(np.float64), v.astype(np.float64)
        active = np.arange(u.size)  # points still moving
        for _ in range(_NEWTON_STEPS):
            if active.size == 0:
                break
            ua, va = u[active], v[active]
            xy, su, sv = self._xy_and_partials(ua, va)
            r = xy - points[active]
            det = su[:, 0] * sv[:, 1] - su[:, 1] * sv[:, 0]
            size = np.sum(su * su, axis=1) + np.sum(sv * sv, axis=1)
            regular = np.abs(det) > 1e-12 * (size + 1e-300)
            safe = np.where(regular, det, 1.0)
            step_u = (sv[:, 1] * r[:, 0] - sv[:, 0] * r[:, 1]) / safe
            step_v = (su[:, 0] * r[:, 1] - su[:, 1] * r[:, 0]) / safe
            # at a collapsed corner (a triangle's apex) the Jacobian is singular: descend
            scale = np.where(size > 0.0, size, 1.0)
            step_u = np.where(regular, step_u, np.sum(su * r, axis=1) / scale)
            step_v = np.where(regular, step_v, np.sum(sv * r, axis=1) / scale)
            nu = np.clip(ua - step_u, 0.0, 1.0)
            nv = np.clip(va - step_v, 0.0, 1.0)
            moved = np.maximum(np.abs(nu - ua), np.abs(nv - va))
            u[active], v[active] = nu, nv
            active = active[(moved > 1e-13) & (np.max(np.abs(r), axis=1) > 1e-11)]
        xy = self._xy_and_partials(u, v)[0]
        on = np.max(np.abs(xy - points), axis=1) < _ON_PATCH_PX
        return u, v, on


def _face_edges(complex_: Complex, f: int) -> np.ndarray:
    """Face ``f``'s edges' control points (4, 4, 3), each as the face runs it."""
    points = np.asarray(complex_.points, dtype=np.float64)
    _, reversed_ = face_corners(complex_, f)
    rows = []
    for k, e in enumerate(complex_.faces[f].edges):
        ids = list(complex_.edges[e].points)
        rows.append(points[ids[::-1] if reversed_[k] else ids])
    return np.stack(rows)


def _net(complex_: Complex, f: int, edges: np.ndarray) -> np.ndarray:
    """The 4×4 net: boundary rows from the edges, inner points given or by the Coons rule."""
    net = np.zeros((4, 4, 3))
    net[:, 0] = edges[0]  # v = 0, u along edge 0
    net[3, :] = edges[1]  # u = 1, v along edge 1
    net[:, 3] = edges[2][::-1]  # v = 1: edge 2 runs from u = 1 to u = 0
    net[0, :] = edges[3][::-1]  # u = 0: edge 3 runs from v = 1 to v = 0
    interior = complex_.faces[f].interior
    if interior is not None:
        points = np.asarray(complex_.points, dtype=np.float64)
        # row-major over the inner 2×2: rows along v (j), columns along u (i)
        for k, (i, j) in enumerate(((1, 1), (2, 1), (1, 2), (2, 2))):
            net[i, j] = points[interior[k]]
        return net
    for i in (1, 2):
        for j in (1, 2):
            a, b = i / 3.0, j / 3.0
            net[i, j] = (
                (1 - b) * net[i, 0]
                + b * net[i, 3]
                + (1 - a) * net[0, j]
                + a * net[3, j]
                - (1 - a) * (1 - b) * net[0, 0]
                - a * (1 - b) * net[3, 0]
                - (1 - a) * b * net[0, 3]
                - a * b * net[3, 3]
            )
    return net


def _signed_area(edges: np.ndarray) -> float:
    """Shoelace area of the face's boundary (each edge sampled 16 times)."""
    t = np.linspace(0.0, 1.0, 17)[:-1]
    loop = np.concatenate([_bezier(edges[k, :, :2], t) for k in range(4)])
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def default_corners(complex_: Complex) -> list[tuple[Corner, Corner, Corner, Corner]]:
    """The corners each face rasterises with: its own, or (``corners`` left out) the
    defaults from the silhouette.

    The silhouette is the set of edges that exactly one visible face uses. A vertex on it
    gets the unit vector along the sum of the outward unit normals, at that vertex, of its
    silhouette edges (each from its visible face): perpendicular to the silhouette where
    the silhouette is smooth there, the bisector at a sharp corner. Every other vertex gets
    the zero vector (no tilt inside), and every default thickness is 1 (``Corner``'s).
    """
    n_faces = len(complex_.faces)
    uses = np.zeros(len(complex_.edges), dtype=np.int64)
    for face in complex_.faces:
        if face.visible:
            for e in face.edges:
                uses[e] += 1
    normals = np.zeros((len(complex_.points), 2))
    for f in range(n_faces):
        face = complex_.faces[f]
        if not face.visible or not any(uses[e] == 1 for e in face.edges):
            continue
        corners, _ = face_corners(complex_, f)
        edges = _face_edges(complex_, f)
        area = _signed_area(edges)
        if area == 0.0:
            continue
        sign = 1.0 if area > 0.0 else -1.0
        for k, e in enumerate(face.edges):
            ctrl = edges[k, :, :2]
            if uses[e] != 1 or _degenerate(ctrl):
                continue
            tangents = _unit_tangent(ctrl, np.array([0.0, 1.0]))
            outward = sign * np.stack([tangents[:, 1], -tangents[:, 0]], axis=-1)
            normals[corners[k]] += outward[0]
            normals[corners[(k + 1) % 4]] += outward[1]
    result: list[tuple[Corner, Corner, Corner, Corner]] = []
    for f, face in enumerate(complex_.faces):
        if face.corners is not None:
            result.append(face.corners)
            continue
        corners, _ = face_corners(complex_, f)
        made = []
        for p in corners:
            n = normals[p]
            length = math.hypot(float(n[0]), float(n[1]))
            vector = (float(n[0] / length), float(n[1] / length)) if length > 1e-9 else (0.0, 0.0)
            made.append(Corner(vector=vector, thickness=1.0))
        result.append((made[0], made[1], made[2], made[3]))
    return result


def face_patch(
    complex_: Complex, f: int, corners: tuple[Corner, Corner, Corner, Corner] | None = None
) -> FacePatch:
    """Face ``f`` as a patch, with ``corners`` (default: :func:`default_corners`'s)."""
    if corners is None:
        corners = default_corners(complex_)[f]
    edges = _face_edges(complex_, f)
    return FacePatch(edges=edges, net=_net(complex_, f, edges), corners=corners)


@dataclass(frozen=True)
class _Prepared:
    patch: FacePatch
    tree: cKDTree
    uv: np.ndarray
    reach: float
    box: tuple[float, float, float, float]


def _prepare(patch: FacePatch) -> _Prepared:
    xy = patch.net[..., :2].reshape(-1, 2)
    extent = float(np.max(np.ptp(xy, axis=0)))
    n = int(np.clip(math.ceil(extent / 1.5) + 1, 5, 161))
    t = np.linspace(0.0, 1.0, n)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    samples = patch.position(uu, vv)[..., :2]
    # a point on the patch is within a cell's diagonal of one of the cell's corners
    diagonal = max(
        float(np.max(np.linalg.norm(samples[1:, 1:] - samples[:-1, :-1], axis=-1))),
        float(np.max(np.linalg.norm(samples[1:, :-1] - samples[:-1, 1:], axis=-1))),
    )
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return _Prepared(
        patch=patch,
        tree=cKDTree(samples.reshape(-1, 2)),
        uv=np.stack([uu.ravel(), vv.ravel()], axis=-1),
        reach=diagonal + 1e-6,
        box=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
    )


def rasterize(
    complex_: Complex, width: int, height: int, *, supersample: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """A 2-complex as a layer's shape map and depth, on a canvas of ``width × height`` px.

    Parameters
    ----------
    complex_ : Complex
        Points in canvas pixels (pixel ``(row, col)`` has its centre at ``(col + ½, row + ½)``).
    width, height : int
        Canvas size in pixels, each in [1, 16384].
    supersample : int
        Odd, ≥ 1: ``supersample²`` samples per pixel give the coverage (alpha).

    Returns
    -------
    shape : ndarray of shape (height, width, 4), float32 in [0, 1]
        RGBA in the default ``normal_gl`` encoding (``decode_shape_map(shape)`` gives back the
        field, components clipped to [−1, 1]; the thickness; alpha = coverage). Where a
        pixel's centre is on a face, its values are that face's there (the last face listed
        that covers it); at fringe pixels, the mean over the covered samples; elsewhere
        ``(0.5, 0.5, 0, 0)``.
    depth : ndarray of shape (height, width), float32
        The patch's ``z`` in pixels where alpha > 0, 0 elsewhere.

    Raises
    ------
    ValueError
        A bad size or ``supersample``.
    """
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or not 1 <= value <= 16384:
            raise ValueError(f"{name}: expected an integer in [1, 16384], got {value!r}")
    if not isinstance(supersample, int) or supersample < 1 or supersample % 2 == 0:
        raise ValueError(f"supersample: expected an odd integer ≥ 1, got {supersample!r}")
    s = supersample
    corners = default_corners(complex_)
    prepared = [
        _prepare(face_patch(complex_, f, corners[f]))
        for f, face in enumerate(complex_.faces)
        if face.visible
    ]
    field = np.zeros((height, width, 2))
    thickness = np.zeros((height, width))
    depth = np.zeros((height, width))
    alpha = np.zeros((height, width))
    offsets = (np.arange(s) + 0.5) / s
    xs = (np.arange(width)[:, None] + offsets[None, :]).ravel()
    for row0 in range(0, height, _BAND_ROWS):
        rows = min(_BAND_ROWS, height - row0)
        ys = (np.arange(row0, row0 + rows)[:, None] + offsets[None, :]).ravel()
        covered = np.zeros((ys.size, xs.size), dtype=bool)
        values = np.zeros((ys.size, xs.size, 4))  # N0, N1, T, z
        for item in prepared:
            x0, y0, x1, y1 = item.box
            cols = np.nonzero((xs >= x0) & (xs <= x1))[0]
            band = np.nonzero((ys >= y0) & (ys <= y1))[0]
            if cols.size == 0 or band.size == 0:
                continue
            ii, jj = np.meshgrid(band, cols, indexing="ij")
            points = np.stack([xs[jj].ravel(), ys[ii].ravel()], axis=-1)
            distance, nearest = item.tree.query(points, distance_upper_bound=item.reach)
            near = np.isfinite(distance)
            if not np.any(near):
                continue
            start = item.uv[nearest[near]]
            u, v, on = item.patch.invert(points[near], start[:, 0], start[:, 1])
            u, v = u[on], v[on]
            where = np.nonzero(near)[0][on]
            ri, ci = ii.ravel()[where], jj.ravel()[where]
            covered[ri, ci] = True
            values[ri, ci, :2] = item.patch.field(u, v)
            values[ri, ci, 2] = item.patch.thickness(u, v)
            values[ri, ci, 3] = item.patch.position(u, v)[:, 2]
        blocks = covered.reshape(rows, s, width, s)
        count = blocks.sum(axis=(1, 3))
        sums = (values.reshape(rows, s, width, s, 4) * blocks[..., None]).sum(axis=(1, 3))
        mean = sums / np.maximum(count, 1)[..., None]
        centre = blocks[:, s // 2, :, s // 2]
        chosen = np.where(
            centre[..., None], values.reshape(rows, s, width, s, 4)[:, s // 2, :, s // 2], mean
        )
        band_rows = slice(row0, row0 + rows)
        alpha[band_rows] = count / (s * s)
        field[band_rows] = chosen[..., :2]
        thickness[band_rows] = chosen[..., 2]
        depth[band_rows] = chosen[..., 3]
    inside = alpha > 0.0
    field[~inside] = 0.0
    gl = gl_to_scene(field[..., 0], field[..., 1])  # the one y flip (DESIGN §1)
    shape = np.stack(
        [
            (np.clip(gl[..., 0], -1.0, 1.0) + 1.0) / 2.0,
            (np.clip(gl[..., 1], -1.0, 1.0) + 1.0) / 2.0,
            np.where(inside, np.clip(thickness, 0.0, 1.0), 0.0),
            np.clip(alpha, 0.0, 1.0),
        ],
        axis=-1,
    )
    return shape.astype(np.float32), np.where(inside, depth, 0.0).astype(np.float32)


def depth_png(depth: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, float]:
    """The depth as 16-bit codes of ``(z − offset)/D`` and the offset (0 when z fits).

    Raises
    ------
    ValueError
        If the depth range exceeds ``D = max(W, H)`` (no channel value can hold it).
    """
    scale = float(max(depth.shape))
    covered = depth[alpha > 0.0].astype(np.float64)
    low = float(covered.min()) if covered.size else 0.0
    high = float(covered.max()) if covered.size else 0.0
    offset = 0.0 if low >= 0.0 and high <= scale else low
    if high - low > scale:
        raise ValueError(
            f"depth: z spans {high - low:g} px, more than the depth channel holds "
            f"(D = max(W, H) = {scale:g} px)"
        )
    value = np.where(alpha > 0.0, (depth - offset) / scale, 0.0)
    return np.rint(np.clip(value, 0.0, 1.0) * 65535.0).astype(np.uint16), offset
