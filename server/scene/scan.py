"""Heights as scans along rays (the fast CPU path of DESIGN.md §8, issue "real time").

Along one ray from the light the direction is constant, so ``G0`` is a prefix sum of
``N·e`` along the ray, restarted where the ray re-enters the domain. The layer is
resampled on a family of rays — polar about a point light's foot, parallel lines for a
directional light — with ``oversample`` samples per pixel, scanned with ``cumsum``, and read
back per pixel by bilinear interpolation between neighbouring rays and samples.

The walk of DESIGN §2 goes toward the light *through and past its foot*: a pixel whose ray
from the foot never leaves the domain continues on the opposite ray to its first exit. That
part is one number per ray (the "carry": minus the opposite ray's integral up to its first
exit), added to every sample before the ray's first exit.

Exactness: the restart position comes from the linear interpolation of alpha between the
two samples around the crossing, and the scan integrates along sampled rays, so the result
differs from the exact walk (``heights.layer_heights``) by interpolation error; the tests
bound it against the walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from server.scene.geometry import LayerGeometry
from server.scene.heights import Heights, depth_step, heights_on_canvas
from server.scene.lights import parallel_direction
from server.scene.model import DirectionalLight, Light, Material
from server.scene.rayscan import (
    Rays,
    corner_spread,
    every_corner,
    finish_tables,
    first_exit_integral,
    interpolate,
    layer_corners,
    sector,
    segment_distance,
    walk_heights,
)

#: Largest difference between the segment starts of the rays a lookup blends (px). Straight
#: edges met at a slant give differences of h/tan(angle); 2 px keeps edges met at more than
#: ~14° (and the common 2:1 slope, exactly at 1 px) interpolated, grazing ones walked.
START_SPREAD_PX = 2.0
#: Largest difference of K1 = G1 − Z between the rays a lookup blends (px).
DEPTH_SPREAD_PX = 0.25


@dataclass(frozen=True)
class PolarLayout:
    """Polar rays about a point light's foot: angle ``theta0 + a·dtheta``, radius
    ``s0 + j·h``; ``full`` when the foot lies on the layer (all angles, from the foot)."""

    full: bool
    count: int
    theta0: float
    dtheta: float
    s0: float
    h: float
    samples: int


@dataclass(frozen=True)
class ParallelLayout:
    """Parallel lines along ``d``: line ``a`` at ``u0 + a·h`` across, sample ``j`` at
    ``v0 + j·h`` along."""

    count: int
    u0: float
    v0: float
    h: float
    samples: int
    normal: tuple[float, float]


def polar_layout(
    geometry: LayerGeometry, foot: np.ndarray, oversample: float, angular: float = 1.0
) -> PolarLayout:
    """The polar rays that cover a layer, for a point light whose foot is ``foot``: their
    spacing at their far end is ``h / angular`` (``angular``: Quality.angular)."""
    corners = layer_corners(geometry)
    h = 1.0 / oversample
    r_max = float(np.max(np.linalg.norm(corners - foot, axis=1))) + 1.0
    u, v = geometry.local(np.array(foot[0]), np.array(foot[1]))
    rows, cols = geometry.shape.shape
    full = -1.0 <= float(u) <= cols + 1.0 and -1.0 <= float(v) <= rows + 1.0
    if full:
        count = 2 * math.ceil(math.pi * r_max * oversample * angular)
        theta0, dtheta, s0 = 0.0, 2.0 * math.pi / count, 0.0
    else:
        theta0, dtheta, count = sector(corners, foot, r_max, oversample * angular)
        edges = [(0, 1), (1, 3), (3, 2), (2, 0)]
        r_min = min(segment_distance(foot, corners[i], corners[j]) for i, j in edges)
        s0 = max(0.0, r_min - h)
    samples = math.ceil((r_max - s0) / h) + 2
    return PolarLayout(full, count, theta0, dtheta, s0, h, samples)


def parallel_layout(geometry: LayerGeometry, d: np.ndarray, oversample: float) -> ParallelLayout:
    """The parallel lines along ``d`` that cover a layer."""
    corners = layer_corners(geometry)
    h = 1.0 / oversample
    normal = np.array([-d[1], d[0]])
    u, v = corners @ normal, corners @ d
    u0, v0 = float(u.min()), float(v.min()) - h
    lines = math.ceil((float(u.max()) - u0) / h) + 2
    samples = math.ceil((float(v.max()) - v0) / h) + 2
    return ParallelLayout(lines, u0, v0, h, samples, (float(normal[0]), float(normal[1])))


def _point_light_tables(
    geometry: LayerGeometry, n: int, foot: np.ndarray, oversample: float, angular: float
) -> tuple[tuple[np.ndarray, np.ndarray | None, np.ndarray], dict[str, float]]:
    """G0 and G1 tables on polar rays about ``foot``, and how to index them."""
    lay = polar_layout(geometry, foot, oversample, angular)
    full, count, theta0, dtheta, s0, h, samples = (
        lay.full,
        lay.count,
        lay.theta0,
        lay.dtheta,
        lay.s0,
        lay.h,
        lay.samples,
    )
    theta = theta0 + dtheta * np.arange(count)
    dirs = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    rays = Rays(np.broadcast_to(foot, (count, 2)), dirs, s0, h, samples)
    scanned = rays.scan(geometry, n)
    g0, g1 = scanned["g0"], scanned.get("k1")
    if full:
        # the walk goes on past the foot: the opposite ray's integral up to its first exit
        opposite = (np.arange(count) + count // 2) % count
        alive = np.logical_and.accumulate(scanned["inside"], axis=1)
        exit_integral, exit_at = first_exit_integral(scanned, geometry, rays)
        g0 = g0 - alive * exit_integral[opposite][:, None]
        # the segment of an alive sample starts at the opposite ray's exit, "behind" the foot,
        # and it grazed an edge if the opposite ray did on its way to that exit
        last = np.maximum(alive.sum(axis=1) - 1, 0)
        grazed_out = scanned["grazed"][np.arange(count), last] & scanned["inside"][:, 0]
        scanned = {
            **scanned,
            "start": np.where(alive, -exit_at[opposite][:, None], scanned["start"]),
            "grazed": scanned["grazed"] | (alive & grazed_out[opposite][:, None]),
        }
        if g1 is not None:
            # G1 walked back from the first exit to the foot: the ray's own steps, and the
            # piece from the exit to the last sample before it
            inward = scanned["g1_inward"][np.arange(count), np.maximum(last - 1, 0)]
            inward = np.where(last > 0, inward, 0.0)
            ends = foot + (s0 + h * np.stack([last, exit_at], axis=1))[..., None] * dirs[:, None]
            z_ends = geometry.depth_px(ends[..., 0], ends[..., 1])
            assert z_ends is not None
            inward = inward + depth_step(z_ends[:, 0], z_ends[:, 1], (exit_at - last) * h, n)
            g1 = g1 + alive * np.where(scanned["inside"][:, 0], inward, 0.0)[opposite][:, None]
    index = {"theta0": theta0, "dtheta": dtheta, "s0": s0, "h": h, "full": float(full)}
    return finish_tables(scanned, g0, g1, h), index


def _directional_tables(
    geometry: LayerGeometry, n: int, d: np.ndarray, oversample: float
) -> tuple[tuple[np.ndarray, np.ndarray | None, np.ndarray], dict[str, float]]:
    """G0 and G1 tables on parallel lines along ``d``, and how to index them."""
    lay = parallel_layout(geometry, d, oversample)
    h, u0, v0, lines, samples = lay.h, lay.u0, lay.v0, lay.count, lay.samples
    normal = np.array(lay.normal)
    origins = (u0 + h * np.arange(lines))[:, None] * normal + v0 * d
    scanned = Rays(origins, np.broadcast_to(d, (lines, 2)), 0.0, h, samples).scan(geometry, n)
    index = {"u0": u0, "v0": v0, "h": h, "nx": float(normal[0]), "ny": float(normal[1])}
    return finish_tables(scanned, scanned["g0"], scanned.get("k1"), h), index


def scan_heights(
    geometry: LayerGeometry,
    material: Material,
    light: Light,
    width: int,
    height: int,
    *,
    default_ray_angle_deg: float = 90.0,
    oversample: float = 2.0,
    angular: float = 1.0,
    step_px: float = 0.25,
    edges: str = "walk",
) -> Heights:
    """Front and back heights of one layer for one light by scans along rays.

    Same contract as :func:`server.scene.heights.layer_heights`; ``oversample`` is the ray
    samples per pixel, along and across rays (``angular``: polar rays per sample spacing at
    their far end, Quality.angular); ``step_px`` is the step of the exact walk
    that serves the pixels where neighbouring rays disagree. ``edges``: where a lookup's
    corner lies on no segment (the domain's rim, the canvas border), ``walk`` takes the
    exact walk and ``blend`` the other corners' blend (cheaper: the real-time levels).
    """
    if edges not in ("walk", "blend"):
        raise ValueError(f"edges: expected 'walk' or 'blend', got {edges!r}")
    if not 0.25 <= oversample <= 16.0:
        raise ValueError(f"oversample: expected 0.25 to 16 samples per pixel, got {oversample!r}")
    if not 0.25 <= angular <= 4.0:
        raise ValueError(f"angular: expected 0.25 to 4 rays per sample spacing, got {angular!r}")

    def front(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        if isinstance(light, DirectionalLight):
            d = np.array(parallel_direction(light, default_ray_angle_deg))
            (g0, g1, start), k = _directional_tables(geometry, material.n, d, oversample)
            a = (px * k["nx"] + py * k["ny"] - k["u0"]) / k["h"]
            j = (px * d[0] + py * d[1] - k["v0"]) / k["h"]
            wrap = False
        else:
            foot = np.array(light.position[:2], dtype=np.float64)
            (g0, g1, start), k = _point_light_tables(
                geometry, material.n, foot, oversample, angular
            )
            dx, dy = px - foot[0], py - foot[1]
            r = np.hypot(dx, dy)
            theta = np.where(r < 1e-6, math.radians(default_ray_angle_deg), np.arctan2(dy, dx))
            if k["full"]:
                a = np.mod(theta, 2.0 * math.pi) / k["dtheta"]
            else:
                a = np.angle(np.exp(1j * (theta - k["theta0"]))) / k["dtheta"]
            j = (r - k["s0"]) / k["h"]
            wrap = bool(k["full"])
        # corners on no segment (rays that miss the domain there) walk, or are left out of
        # the blend
        valid = ~np.isnan(start)
        value = -material.s0 * interpolate(g0, a, j, wrap, valid)
        if g1 is not None:
            # the table holds K1 = G1 − Z: add the pixel's own depth back
            own = geometry.depth_px(px, py)
            assert own is not None
            value = value + material.s1 * (interpolate(g1, a, j, wrap, valid) + own)
        spread = corner_spread(start, a, j, wrap, valid)
        # where neighbouring rays start their segments far apart (rays grazing an edge,
        # restarts in a non-convex domain) interpolation between rays is not the pixel's
        # own ray: those pixels take the exact walk, as do those no corner serves. Polar
        # rays `angular` times as many as the samples spread their starts 1/angular times
        # as far apart for the same edge: the limit follows, so as to walk the same edges.
        widening = 1.0 if isinstance(light, DirectionalLight) else angular
        exact = ~(spread <= START_SPREAD_PX * oversample / widening)
        if edges == "walk":
            exact |= ~every_corner(valid, a, j, wrap)
        if g1 is not None:
            # K1 = G1 − Z is smooth between rays unless their segments start on two sides of
            # a depth step: then, too, the pixel's own ray decides
            exact |= ~(corner_spread(g1, a, j, wrap, valid) <= DEPTH_SPREAD_PX)
        if np.any(exact):
            value[exact] = walk_heights(
                geometry, material, light, px[exact], py[exact], default_ray_angle_deg, step_px
            )
        return value

    return heights_on_canvas(geometry, material, width, height, front)
