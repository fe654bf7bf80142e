"""Ray families and segmented scans along them: the machinery of ``scene.scan``.

A family is rays ``origin + s·e`` sampled every ``h``; along each, prefix sums restart where
the ray re-enters the layer's domain (at the alpha crossing, found by bisection as the walk
finds its exit), and tables of those sums are read back per pixel by bilinear interpolation
between rays, with the exact walk where neighbouring rays disagree.
"""

from __future__ import annotations

import math

import numpy as np

from server.scene.geometry import LayerGeometry
from server.scene.heights import INSIDE, depth_step, integrate_rays, quantise
from server.scene.lights import ray_directions
from server.scene.model import Light, Material

#: Samples of one chunk of rays (memory bound of the vectorised scan).
_CHUNK_SAMPLES = 2_000_000
_BISECTIONS = 16
#: A sample that is the lowest alpha of three inside samples and below 0.5 + this is
#: searched for a dip between its neighbours (a ray nearly tangent to an edge).
GRAZE_PREFILTER = 0.25
#: A ray whose alpha comes within this of 0.5 between samples grazes the edge: whether the
#: walk leaves the domain there depends on where its own steps fall (and on rounding), so
#: the pixels after it on the segment take the walk.
GRAZE_MARGIN = 1e-3
_GOLDEN_STEPS = 16


def layer_corners(geometry: LayerGeometry) -> np.ndarray:
    """The layer rectangle's corners on the canvas, shape (4, 2), grown by 1 px."""
    rows, cols = geometry.shape.shape
    corners = np.array(
        [[-1.0, -1.0], [cols + 1.0, -1.0], [-1.0, rows + 1.0], [cols + 1.0, rows + 1.0]]
    )
    m = geometry.to_canvas
    return corners @ m[:, :2].T + m[:, 2]


def _segment_sums(
    inc: np.ndarray,
    inside: np.ndarray,
    crossing: np.ndarray,
    partial: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Restarting prefix sums along axis 1: the integral from each segment's start boundary,
    and where (in samples) each inside sample's segment starts (NaN outside).

    ``inc[:, j]`` is the trapezoid of the step (j−1, j); a segment starts at an inside sample
    whose predecessor is outside, at ``crossing`` (the fraction of the step where alpha
    crosses 0.5), with the integral ``partial`` of the piece from there to the sample.
    """
    before = np.zeros_like(inside)
    before[:, 1:] = inside[:, :-1]
    start = inside & ~before
    t = np.where(start, crossing, 0.0)
    contribution = np.where(inside & before, inc, 0.0) + np.where(start, partial, 0.0)
    total = np.cumsum(contribution, axis=1)
    index = np.arange(inside.shape[1])[None, :]
    last_start = np.maximum.accumulate(np.where(start, index, 0), axis=1)
    rows = np.arange(inside.shape[0])[:, None]
    base = total[rows, last_start] - contribution[rows, last_start]
    start_at = (last_start - 1 + t[rows, last_start]).astype(np.float64)
    return np.where(inside, total - base, 0.0), np.where(inside, start_at, np.nan)


def _since_start(flags: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Inside samples whose segment has a flagged sample at or before them (axis 1)."""
    before = np.zeros_like(inside)
    before[:, 1:] = inside[:, :-1]
    index = np.arange(inside.shape[1])[None, :]
    last_start = np.maximum.accumulate(np.where(inside & ~before, index, 0), axis=1)
    count = np.cumsum(flags, axis=1)
    rows = np.arange(inside.shape[0])[:, None]
    return inside & (count > count[rows, last_start])


def _extend(values: np.ndarray, inside: np.ndarray, slope: np.ndarray, h: float) -> np.ndarray:
    """Outside samples next to inside ones get the linear extrapolation of the segment
    (so bilinear interpolation near a boundary stays on the segment's line)."""
    out = values.copy()
    prev_in = np.zeros_like(inside)
    prev_in[:, 1:] = inside[:, :-1]
    next_in = np.zeros_like(inside)
    next_in[:, :-1] = inside[:, 1:]
    prev_val = np.zeros_like(values)
    prev_val[:, 1:] = values[:, :-1] + h * slope[:, :-1]
    next_val = np.zeros_like(values)
    next_val[:, :-1] = values[:, 1:] - h * slope[:, 1:]
    out = np.where(~inside & prev_in, prev_val, out)
    return np.where(~inside & ~prev_in & next_in, next_val, out)


class Rays:
    """A family of rays ``origin + s·e`` with ``s = s0 + j·h``, j < samples."""

    def __init__(self, origins: np.ndarray, dirs: np.ndarray, s0: float, h: float, samples: int):
        self.origins, self.dirs, self.s0, self.h, self.samples = origins, dirs, s0, h, samples

    def scan(self, geometry: LayerGeometry, n: int) -> dict[str, np.ndarray]:
        """Per ray and sample: alpha, inside, restarting G0 and G1 prefixes, first-exit data."""
        chunks = []
        step = max(1, _CHUNK_SAMPLES // self.samples)
        for begin in range(0, self.origins.shape[0], step):
            chunks.append(self._scan_chunk(geometry, n, slice(begin, begin + step)))
        return {key: np.concatenate([c[key] for c in chunks]) for key in chunks[0]}

    def _starts(
        self,
        geometry: LayerGeometry,
        o: np.ndarray,
        e: np.ndarray,
        s: np.ndarray,
        inside: np.ndarray,
        g: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where each segment starts (fraction of the step before its first sample, found by
        bisection on the bilinear alpha, as the walk does) and the trapezoid of that piece.
        Sample 0 is a ray's origin: a segment starting there starts exactly there. Also the
        position ``s`` of each start (the sample's own ``s`` elsewhere)."""
        crossing = np.ones_like(g)
        partial = np.zeros_like(g)
        boundary = np.broadcast_to(s, g.shape).copy()
        start = inside.copy()
        start[:, 1:] &= ~inside[:, :-1]
        start[:, 0] = False
        rays, js = np.nonzero(start)
        if rays.size:
            t, g_b = _bisect(geometry, o[rays], e[rays], s[js - 1], self.h)
            crossing[rays, js] = t
            partial[rays, js] = (1.0 - t) * self.h * 0.5 * (g_b + g[rays, js])
            boundary[rays, js] = s[js - 1] + t * self.h
        return crossing, partial, boundary

    def _depth_scan(
        self,
        geometry: LayerGeometry,
        n: int,
        o: np.ndarray,
        e: np.ndarray,
        z: np.ndarray,
        inside: np.ndarray,
        crossing: np.ndarray,
        boundary: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """``K1 = G1 − Z`` along the rays (constant along a segment when n = 0), so that a
        lookup adds the pixel's own Z and depth steps stay sharp between rays; and the
        inward prefix of q_n(dZ/ds) for the carry past a point light's foot."""
        h = self.h
        dz = np.zeros_like(z)
        dz[:, 1:] = quantise((z[:, 1:] - z[:, :-1]) / h, n) * h
        z_b = geometry.depth_px(o[:, 0:1] + boundary * e[:, 0:1], o[:, 1:2] + boundary * e[:, 1:2])
        assert z_b is not None
        piece = (1.0 - crossing) * h
        partial = np.where(crossing < 1.0, depth_step(z, z_b, piece, n), 0.0)
        g1 = _segment_sums(dz, inside, crossing, partial)[0]
        inward = np.zeros_like(z)
        inward[:, :-1] = quantise((z[:, :-1] - z[:, 1:]) / h, n) * h
        return {"k1": np.where(inside, g1 - z, 0.0), "g1_inward": np.cumsum(inward, axis=1)}

    def _grazes(
        self,
        geometry: LayerGeometry,
        o: np.ndarray,
        e: np.ndarray,
        s: np.ndarray,
        alpha: np.ndarray,
        inside: np.ndarray,
    ) -> np.ndarray:
        """Inside samples where the ray grazes an edge unseen: the lowest alpha of three inside
        samples, whose minimum over the two steps around it (golden-section search) comes
        within ``GRAZE_MARGIN`` of 0.5. Between samples 0.5 px apart a ray nearly tangent to
        an edge (a hole) can leave the domain and come back; the walk's own steps then decide."""
        grazes = np.zeros_like(inside)
        middle = inside[:, 1:-1] & inside[:, :-2] & inside[:, 2:]
        middle &= (alpha[:, 1:-1] <= alpha[:, :-2]) & (alpha[:, 1:-1] <= alpha[:, 2:])
        middle &= alpha[:, 1:-1] < INSIDE + GRAZE_PREFILTER
        rays, js = np.nonzero(middle)
        if rays.size == 0:
            return grazes
        js = js + 1
        oo, ee = o[rays], e[rays]

        def at(t: np.ndarray) -> np.ndarray:
            return geometry.alpha(oo[:, 0] + t * ee[:, 0], oo[:, 1] + t * ee[:, 1])

        lo, hi = s[js - 1], s[js + 1]
        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        c, d = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        fc, fd = at(c), at(d)
        lowest = np.minimum(alpha[rays, js], np.minimum(fc, fd))
        for _ in range(_GOLDEN_STEPS):
            left = fc < fd  # the minimum lies in [lo, d]
            hi, lo = np.where(left, d, hi), np.where(left, lo, c)
            kept, f_kept = np.where(left, c, d), np.where(left, fc, fd)
            new = np.where(left, hi - ratio * (hi - lo), lo + ratio * (hi - lo))
            f_new = at(new)
            c, fc = np.where(left, new, kept), np.where(left, f_new, f_kept)
            d, fd = np.where(left, kept, new), np.where(left, f_kept, f_new)
            lowest = np.minimum(lowest, f_new)
        grazes[rays, js] = lowest < INSIDE + GRAZE_MARGIN
        return grazes

    def _scan_chunk(self, geometry: LayerGeometry, n: int, rays: slice) -> dict[str, np.ndarray]:
        s = self.s0 + self.h * np.arange(self.samples)
        o, e = self.origins[rays], self.dirs[rays]
        x = o[:, 0:1] + s[None, :] * e[:, 0:1]
        y = o[:, 1:2] + s[None, :] * e[:, 1:2]
        alpha, field = geometry.alpha_and_field(x, y)
        g = field[..., 0] * e[:, 0:1] + field[..., 1] * e[:, 1:2]
        inside = alpha >= INSIDE
        h = self.h
        inc = np.zeros_like(g)
        inc[:, 1:] = 0.5 * h * (g[:, :-1] + g[:, 1:])
        crossing, partial, boundary = self._starts(geometry, o, e, s, inside, g)
        g0, start = _segment_sums(inc, inside, crossing, partial)
        grazed = _since_start(self._grazes(geometry, o, e, s, alpha, inside), inside)
        out = {
            "alpha": alpha,
            "inside": inside,
            "g": g,
            "g0": g0,
            "start": start,
            "grazed": grazed,
        }
        z = geometry.depth_px(x, y)
        if z is not None:
            out.update(self._depth_scan(geometry, n, o, e, z, inside, crossing, boundary))
        return out


def _bisect(
    geometry: LayerGeometry,
    o: np.ndarray,
    e: np.ndarray,
    s_from: np.ndarray,
    h: float,
    entering: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Fraction of the step from ``s_from`` to ``s_from + h`` where the bilinear alpha
    crosses 0.5 (outside to inside when ``entering``, else inside to outside), and ``N·e``
    there."""
    lo, hi = np.zeros(s_from.shape), np.ones(s_from.shape)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        at = s_from + mid * h
        inside = geometry.alpha(o[:, 0] + at * e[:, 0], o[:, 1] + at * e[:, 1]) >= INSIDE
        beyond = inside if entering else ~inside
        hi = np.where(beyond, mid, hi)
        lo = np.where(beyond, lo, mid)
    t = 0.5 * (lo + hi)
    at = s_from + t * h
    _, field = geometry.alpha_and_field(o[:, 0] + at * e[:, 0], o[:, 1] + at * e[:, 1])
    return t, field[:, 0] * e[:, 0] + field[:, 1] * e[:, 1]


def first_exit_integral(
    scanned: dict[str, np.ndarray], geometry: LayerGeometry, rays: Rays
) -> tuple[np.ndarray, np.ndarray]:
    """Per ray: the integral of g from sample 0 to the first exit (0 where sample 0 is out),
    and where that exit is (in samples); the exit is found by bisection, as in the walk."""
    inside, g, g0 = scanned["inside"], scanned["g"], scanned["g0"]
    alive = np.logical_and.accumulate(inside, axis=1)
    last = np.maximum(alive.sum(axis=1) - 1, 0)
    index = np.arange(inside.shape[0])
    s_last = rays.s0 + rays.h * last
    t, g_b = _bisect(geometry, rays.origins, rays.dirs, s_last, rays.h, entering=False)
    total = g0[index, last] + t * rays.h * 0.5 * (g[index, last] + g_b)
    return np.where(inside[:, 0], total, 0.0), last + t


def _corners(
    shape: tuple[int, ...], a: np.ndarray, j: np.ndarray, wrap: bool
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[np.ndarray]]:
    """The four table corners (ray, sample) of each lookup at fractional indices, and their
    bilinear weights (rays wrap if asked)."""
    rays, samples = shape
    a0 = np.floor(a)
    fa = a - a0
    j = np.clip(j, 0.0, samples - 1.0)
    j0 = (
        np.minimum(np.floor(j), samples - 2).astype(np.int64)
        if samples > 1
        else np.zeros(j.shape, np.int64)
    )
    fj = j - j0
    a0 = a0.astype(np.int64)
    if wrap:
        a0, a1 = a0 % rays, (a0 + 1) % rays
    else:
        a0, a1 = np.clip(a0, 0, rays - 1), np.clip(a0 + 1, 0, rays - 1)
    j1 = np.minimum(j0 + 1, samples - 1)
    corners = [(a0, j0), (a0, j1), (a1, j0), (a1, j1)]
    weights = [(1 - fa) * (1 - fj), (1 - fa) * fj, fa * (1 - fj), fa * fj]
    return corners, weights


#: Weight every valid corner keeps where some corner is not, so that a lookup exactly at an
#: invalid corner still blends the others (:func:`interpolate` with ``valid``).
_FLOOR_WEIGHT = 1e-4


def interpolate(
    table: np.ndarray,
    a: np.ndarray,
    j: np.ndarray,
    wrap: bool,
    valid: np.ndarray,
) -> np.ndarray:
    """Bilinear lookup of ``table[ray, sample]`` at fractional indices (rays wrap if asked);
    corners where the boolean table ``valid`` is false are left out and the other weights
    renormalised (NaN where no corner is valid)."""
    corners, weights = _corners(table.shape, a, j, wrap)
    ons = [valid[c] for c in corners]
    floor = np.where(ons[0] & ons[1] & ons[2] & ons[3], 0.0, _FLOOR_WEIGHT)
    kept = [on * (w + floor) for on, w in zip(ons, weights, strict=True)]
    total = sum(kept)
    value = sum(
        k * np.where(on, table[c], 0.0) for c, k, on in zip(corners, kept, ons, strict=True)
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0.0, value / total, np.nan)


def finish_tables(
    scanned: dict[str, np.ndarray], g0: np.ndarray, g1: np.ndarray | None, h: float
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Extend the finished prefix tables one sample past each segment end (bilinear lookups
    near a boundary then stay on the segment's line); the segment starts likewise (NaN
    elsewhere outside: lookups leave such corners out; +inf on segments that grazed an
    edge before the sample, so that lookups there take the walk)."""
    inside = scanned["inside"]
    g0 = _extend(g0, inside, scanned["g"], h)
    if g1 is not None:
        g1 = _extend(g1, inside, np.zeros_like(g1), h)
    zeros = np.zeros_like(g0)
    start = _extend(np.nan_to_num(scanned["start"]), inside, zeros, 0.0)
    grazed = _extend(scanned["grazed"].astype(np.float64), inside, zeros, 0.0) > 0.5
    edge = inside.copy()
    edge[:, 1:] |= inside[:, :-1]
    edge[:, :-1] |= inside[:, 1:]
    return g0, g1, np.where(edge, np.where(grazed, np.inf, start), np.nan)


def every_corner(valid: np.ndarray, a: np.ndarray, j: np.ndarray, wrap: bool) -> np.ndarray:
    """Whether all four corners of each lookup are ``valid``."""
    corners, _ = _corners(valid.shape, a, j, wrap)
    return np.logical_and.reduce([valid[c] for c in corners])


def corner_spread(
    table: np.ndarray, a: np.ndarray, j: np.ndarray, wrap: bool, valid: np.ndarray
) -> np.ndarray:
    """Max − min of ``table`` over the four corners of each lookup that are ``valid`` (NaN
    where none is)."""
    corners, _ = _corners(table.shape, a, j, wrap)
    values = np.stack([np.where(valid[c], table[c], np.nan) for c in corners])
    with np.errstate(invalid="ignore"):
        low = np.where(np.isnan(values), np.inf, values).min(axis=0)
        high = np.where(np.isnan(values), -np.inf, values).max(axis=0)
        return np.where(np.isfinite(low), high - low, np.nan)


def walk_heights(
    geometry: LayerGeometry,
    material: Material,
    light: Light,
    x: np.ndarray,
    y: np.ndarray,
    default_ray_angle_deg: float,
    step_px: float,
) -> np.ndarray:
    """``−s0·G0 + s1·G1`` by the exact walk, for the few pixels the scan cannot serve."""
    dx, dy = ray_directions(light, x, y, default_ray_angle_deg)
    g0, g1, _ = integrate_rays(geometry, x, y, dx, dy, step_px=step_px, n=material.n)
    return -material.s0 * g0 + material.s1 * g1


def segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(c - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(c - (a + t * ab)))


def sector(
    corners: np.ndarray, foot: np.ndarray, r_max: float, oversample: float
) -> tuple[float, float, int]:
    """The fan of rays from ``foot`` (outside the convex polygon ``corners``) that covers it:
    first angle, angle step and ray count, with 2 px of margin at ``r_max``."""
    centre = corners.mean(axis=0) - foot
    phi = math.atan2(centre[1], centre[0])
    rel = np.angle(np.exp(1j * (np.arctan2(*(corners - foot)[:, ::-1].T) - phi)))
    lo, hi = float(rel.min()) - 2.0 / r_max, float(rel.max()) + 2.0 / r_max
    count = math.ceil((hi - lo) * r_max * oversample) + 2
    return phi + lo, (hi - lo) / (count - 1), count
