"""Hard and soft shadows across layers with the two-sided interval test (DESIGN.md §3).

A receiving point ``P = (p, z_b + F0(p))`` is shadowed by a light iff the segment from
``P`` to the light passes *through* some layer's solid: at some ``q`` on the segment's
projection, ``z_k + F1_k(q) ≤ z_seg ≤ z_k + F0_k(q)``, with every height computed for
that light. A segment may pass under a raised layer. The projection is marched in
steps of ``shadow_step_px``; each step tests the *interval* of segment heights over
the step (so a steep or vertical segment cannot slip between samples).

Soft shadows: the light subtends an angular radius ``α`` (``asin(radius/distance)`` for
a point light, ``angular_radius_deg`` for a directional one). Visibility is the
fraction of ``M`` rays, spread evenly over the elevations ``β ± α`` in the vertical
plane through ``P`` and the light, that pass. At ``α = 0`` every ray is the central
ray, so visibility is the hard shadow; for a height-field occluder the passing
fraction is monotone in ``α``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from server.scene.heights import INSIDE, Heights
from server.scene.model import DirectionalLight, Light
from server.scene.sampling import bilinear, masked_bilinear

#: Samples on the receiver's own layer closer than this (px) are skipped (no acne).
SELF_EXCLUSION_PX = 1.0
_MAX_ELEVATION = math.radians(89.99)


@dataclass(frozen=True)
class Blocker:
    """One layer's solid for one light, sampled on the canvas grid."""

    heights: Heights
    base: np.ndarray
    tilt: tuple[float, float]
    centre: tuple[float, float]
    z: float

    def highest(self) -> float:
        """The highest point of the solid's front surface (−inf for an empty domain)."""
        domain = self.heights.domain
        if not np.any(domain):
            return -np.inf
        rows, cols = np.nonzero(domain)
        x, y = cols + 0.5, rows + 0.5
        base = self.z + self.tilt[0] * (x - self.centre[0]) + self.tilt[1] * (y - self.centre[1])
        # bilinear samples between pixel centres never exceed the corner values; the
        # tilt is linear, so its largest value over a cell is at a corner as well
        return float(np.max(base + self.heights.f0[domain])) + abs(self.tilt[0]) + abs(self.tilt[1])

    def solid_at(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(inside, bottom, top)`` of the solid at canvas points."""
        inside = bilinear(self.heights.alpha, x, y) >= INSIDE
        mask = self.heights.domain.astype(np.float64)
        base = self.z + self.tilt[0] * (x - self.centre[0]) + self.tilt[1] * (y - self.centre[1])
        top = base + masked_bilinear(self.heights.f0, mask, x, y)
        bottom = base + masked_bilinear(self.heights.f1, mask, x, y)
        return inside, bottom, top


def _exit_distance(
    x: np.ndarray, y: np.ndarray, ex: np.ndarray, ey: np.ndarray, width: int, height: int
) -> np.ndarray:
    """Distance from points inside the canvas along ``(ex, ey)`` to the canvas border."""
    big = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(ex > 0, (width - x) / ex, np.where(ex < 0, -x / ex, big))
        ty = np.where(ey > 0, (height - y) / ey, np.where(ey < 0, -y / ey, big))
    return np.minimum(tx, ty)


def _segments(
    light: Light, x: np.ndarray, y: np.ndarray, z: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per receiver: horizontal unit direction ``e`` toward the light, march length,
    central elevation ``β``, angular radius ``α`` and the height ``z_top`` of the light
    (``inf`` for a directional light; used when the segment is vertical)."""
    if isinstance(light, DirectionalLight):
        wx, wy, wz = light.direction
        horizontal = math.hypot(wx, wy)
        vertical = horizontal < 1e-6
        ex = np.full(x.shape, 0.0 if vertical else wx / horizontal)
        ey = np.full(x.shape, 0.0 if vertical else wy / horizontal)
        reach = np.zeros(x.shape) if vertical else _exit_distance(x, y, ex, ey, width, height)
        beta = np.full(x.shape, math.atan2(wz, horizontal))
        alpha = np.full(x.shape, math.radians(light.angular_radius_deg))
        return ex, ey, reach, beta, alpha, np.full(x.shape, np.inf)
    lx, ly, lz = light.position
    ox, oy = lx - x, ly - y
    t_light = np.hypot(ox, oy)
    safe = np.where(t_light > 1e-9, t_light, 1.0)
    ex = np.where(t_light > 1e-9, ox / safe, 0.0)
    ey = np.where(t_light > 1e-9, oy / safe, 0.0)
    reach = np.minimum(t_light, _exit_distance(x, y, ex, ey, width, height))
    beta = np.arctan2(lz - z, t_light)
    distance = np.sqrt(t_light**2 + (lz - z) ** 2)
    alpha = np.arcsin(np.clip(light.radius_px / np.maximum(distance, 1e-9), 0.0, 1.0))
    return ex, ey, reach, beta, alpha, np.full(x.shape, float(lz))


def visibility(
    own: Blocker,
    blockers: Sequence[Blocker | None],
    light: Light,
    *,
    receiver: int | None,
    width: int,
    height: int,
    step_px: float = 0.5,
    rays: int = 1,
) -> np.ndarray:
    """Visibility of one light from one layer's front surface, on the canvas grid.

    Parameters
    ----------
    own : Blocker
        The receiving layer's solid: its front surface holds the receiving points.
    blockers : sequence of Blocker or None
        Every layer's solid for this light (None: the layer casts no shadow).
    light : PointLight or DirectionalLight
    receiver : int or None
        Index of the receiving layer in ``blockers`` (its samples within
        ``SELF_EXCLUSION_PX`` of the receiving point are skipped), or None.
    width, height : int
        Canvas size.
    step_px : float
        March step along the segment's projection.
    rays : int
        Rays across the light's angular diameter (1 = hard shadow).

    Returns
    -------
    ndarray of shape (height, width), float64 in [0, 1]; 1 outside the receiver's support.
    """
    if step_px <= 0.0:
        raise ValueError(f"step_px: expected a positive step, got {step_px!r}")
    if rays < 1:
        raise ValueError(f"rays: expected at least 1, got {rays!r}")
    out = np.ones((height, width))
    support = own.heights.support
    rows, cols = np.nonzero(support)
    x, y = cols + 0.5, rows + 0.5
    z = own.base[support] + own.heights.f0[support]
    ex, ey, reach, beta, alpha, z_top = _segments(light, x, y, z, width, height)
    offsets = np.zeros(1) if rays == 1 else (np.arange(rays) + 0.5) / rays * 2.0 - 1.0
    elevation = np.clip(
        beta[:, None] + alpha[:, None] * offsets[None, :], -_MAX_ELEVATION, _MAX_ELEVATION
    )
    slope = np.tan(elevation)
    blocked = _vertical_hits(receiver, blockers, x, y, z, z_top, reach, slope.shape)
    steps = int(math.ceil(float(reach.max(initial=0.0)) / step_px))
    ceiling = max((b.highest() for b in blockers if b is not None), default=-np.inf)
    lowest = slope.min(axis=1)
    idx = np.arange(x.size)
    previous = [None if b is None else b.solid_at(x, y) for b in blockers]
    for k in range(steps):
        t_a = k * step_px
        t_b = np.minimum(reach[idx], t_a + step_px)
        # a segment whose lowest ray has risen above every solid cannot be blocked any more
        live = (t_b > t_a) & ~np.all(blocked[idx], axis=1)
        live &= z[idx] + t_a * lowest[idx] <= ceiling
        idx, t_b = idx[live], t_b[live]
        previous = [None if p is None else tuple(a[live] for a in p) for p in previous]
        if idx.size == 0:
            break
        qx, qy = x[idx] + t_b * ex[idx], y[idx] + t_b * ey[idx]
        z_a = z[idx, None] + t_a * slope[idx]
        z_b = z[idx, None] + t_b[:, None] * slope[idx]
        for index, blocker in enumerate(blockers):
            if blocker is None:
                continue
            now = blocker.solid_at(qx, qy)
            if index != receiver or t_a >= SELF_EXCLUSION_PX:
                blocked[idx] |= _piece_hits(previous[index], now, z_a, z_b)
            previous[index] = now
    out[support] = 1.0 - blocked.mean(axis=1)
    return out


def _piece_hits(
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    end: tuple[np.ndarray, np.ndarray, np.ndarray],
    z_a: np.ndarray,
    z_b: np.ndarray,
) -> np.ndarray:
    """Whether a straight piece of segment enters a solid between two samples.

    Segment and surfaces are linear over the piece; the piece is inside where
    ``u = z − bottom ≥ 0`` and ``w = top − z ≥ 0``. ``min(u, w)`` is concave, so its
    maximum is at an end or where ``u = w``; there each is half the thickness
    ``top − bottom``, which is tested (exactly 0 for a sheet with no thickness, where ``u``
    would be 0 only up to rounding). Where the solid covers only one end, that end is
    tested alone.
    """
    assert start is not None
    in_a, bottom_a, top_a = (a[:, None] for a in start)
    in_b, bottom_b, top_b = (a[:, None] for a in end)
    u_a, w_a = z_a - bottom_a, top_a - z_a
    u_b, w_b = z_b - bottom_b, top_b - z_b
    hit_a = in_a & (u_a >= 0.0) & (w_a >= 0.0)
    hit_b = in_b & (u_b >= 0.0) & (w_b >= 0.0)
    diff_a, diff_b = u_a - w_a, u_b - w_b
    crosses = in_a & in_b & (diff_a * diff_b < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(crosses, diff_a / (diff_a - diff_b), 0.0)
    thick_a, thick_b = top_a - bottom_a, top_b - bottom_b
    hit_mid = crosses & (thick_a + lam * (thick_b - thick_a) >= 0.0)
    return hit_a | hit_b | hit_mid


def _vertical_hits(
    receiver: int | None,
    blockers: Sequence[Blocker | None],
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    z_top: np.ndarray,
    reach: np.ndarray,
    shape: tuple[int, ...],
) -> np.ndarray:
    """Hits of segments that have no horizontal extent (light straight overhead).

    Such a segment is the vertical interval ``[z, z_top]`` above ``p``; it is blocked by
    any *other* layer whose solid overlaps that interval at ``p``.
    """
    blocked = np.zeros(shape, dtype=bool)
    vertical = reach < 1e-9
    if not np.any(vertical):
        return blocked
    for index, blocker in enumerate(blockers):
        if blocker is None or index == receiver:
            continue
        inside, bottom, top = blocker.solid_at(x[vertical], y[vertical])
        hit = inside & (z_top[vertical] >= bottom) & (z[vertical] <= top)
        blocked[vertical] |= hit[:, None]
    return blocked
