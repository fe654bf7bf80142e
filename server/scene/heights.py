"""Heights of the mock-3D solid along rays from a light (DESIGN.md §2).

For a pixel ``p`` in a layer's domain and the unit direction ``d`` from the ray centre
to ``p``, walk from ``p`` along ``−d`` (toward the light, through and past its foot)
until the walk first leaves the domain: that is ``p0``. Then

* ``G0(p) = ∫_{p0}^{p} N·d ds`` and ``G1(p) = ∫_{p0}^{p} q_n(dZ/ds) ds``;
* ``F0 = −s0·G0 + s1·G1`` and ``F1 = F0 − s2·T·D_layer``.

This is the exact reference: a march with sub-pixel steps, trapezoidal integration of
the bilinearly sampled field, and the exit point located by bisection on the bilinear
alpha (so anti-aliased edges give sub-pixel boundaries).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from server.scene.geometry import LayerGeometry
from server.scene.lights import ray_directions
from server.scene.model import Light, Material

INSIDE = 0.5
#: Halvings of a step to locate the exit (0.25 px / 2**18 ≈ 1e-6 px).
_BISECTIONS = 18


@dataclass(frozen=True)
class Heights:
    """Per-light heights of one layer on the canvas grid, all of shape (rows, cols).

    ``f0``/``f1`` hold the front and back surface (relative to the layer's base depth)
    where ``alpha > 0`` and 0 elsewhere. Pixels whose own alpha is below 0.5 (an
    anti-aliased fringe) sit on the boundary, where heights are 0 by definition.
    """

    f0: np.ndarray
    f1: np.ndarray
    alpha: np.ndarray
    domain: np.ndarray

    @property
    def support(self) -> np.ndarray:
        """Pixels the layer covers at all (``alpha > 0``)."""
        return self.alpha > 0.0


def quantise(slope: np.ndarray, n: int) -> np.ndarray:
    """``q_n(x) = floor(n·x + 0.5)/n``; ``n = 0`` leaves ``x`` unchanged."""
    if n == 0:
        return slope
    return np.floor(n * slope + 0.5) / n


def depth_step(z_near: np.ndarray, z_far: np.ndarray, length: np.ndarray, n: int) -> np.ndarray:
    """``∫ q_n(dZ/ds) ds`` over one step of ``length`` from ``z_far`` to ``z_near``."""
    safe = np.where(length > 1e-12, length, 1.0)
    return np.where(length > 1e-12, quantise((z_near - z_far) / safe, n) * length, 0.0)


def _exit_fraction(
    geometry: LayerGeometry,
    x: np.ndarray,
    y: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    step: float,
) -> np.ndarray:
    """Fraction of a step from an inside point to its outside successor where alpha = 0.5."""
    lo = np.zeros(x.shape)
    hi = np.ones(x.shape)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        inside = geometry.alpha(x - mid * step * dx, y - mid * step * dy) >= INSIDE
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return 0.5 * (lo + hi)


def _along(
    geometry: LayerGeometry, x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Alpha and ``N·d`` at points."""
    alpha, field = geometry.alpha_and_field(x, y)
    return alpha, field[..., 0] * dx + field[..., 1] * dy


def integrate_rays(
    geometry: LayerGeometry,
    x: np.ndarray,
    y: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    *,
    step_px: float = 0.25,
    n: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``G0``, ``G1`` and the walk length ``|p − p0|`` for points inside the domain.

    Parameters
    ----------
    geometry : LayerGeometry
    x, y : ndarray of shape (m,)
        Canvas points with bilinear alpha ≥ 0.5.
    dx, dy : ndarray of shape (m,)
        Unit ray directions (from the ray centre toward the point).
    step_px : float
        March step in canvas pixels.
    n : int
        Quantisation of ``dZ/ds`` for ``G1`` (0 = none).

    Returns
    -------
    g0, g1, length : ndarray of shape (m,), float64
    """
    if step_px <= 0.0 or not math.isfinite(step_px):
        raise ValueError(f"step_px: expected a positive step, got {step_px!r}")
    m = x.shape[0]
    g0, g1, length = np.zeros(m), np.zeros(m), np.zeros(m)
    has_depth = geometry.depth is not None
    idx = np.arange(m)
    px, py, cx, cy = (np.asarray(a, dtype=np.float64).copy() for a in (x, y, dx, dy))
    _, f_prev = _along(geometry, px, py, cx, cy)
    z_prev = geometry.depth_px(px, py) if has_depth else None
    rows, cols = geometry.shape.shape
    diagonal = math.hypot(rows, cols) * float(
        np.sqrt(abs(np.linalg.det(geometry.to_canvas[:, :2])))
    )
    for _ in range(int(math.ceil((diagonal + 4.0) / step_px)) + 2):
        if idx.size == 0:
            break
        qx, qy = px - step_px * cx, py - step_px * cy
        alpha, f_next = _along(geometry, qx, qy, cx, cy)
        inside = alpha >= INSIDE
        out = ~inside
        if np.any(out):
            frac = _exit_fraction(geometry, px[out], py[out], cx[out], cy[out], step_px)
            h = frac * step_px
            bx, by = px[out] - h * cx[out], py[out] - h * cy[out]
            g0[idx[out]] += h * 0.5 * (f_prev[out] + _along(geometry, bx, by, cx[out], cy[out])[1])
            length[idx[out]] += h
            z_b = geometry.depth_px(bx, by)
            if z_prev is not None and z_b is not None:
                g1[idx[out]] += depth_step(z_prev[out], z_b, h, n)
        idx, px, py, cx, cy = idx[inside], qx[inside], qy[inside], cx[inside], cy[inside]
        f_next = f_next[inside]
        g0[idx] += step_px * 0.5 * (f_prev[inside] + f_next)
        length[idx] += step_px
        f_prev = f_next
        z_next = geometry.depth_px(px, py) if has_depth else None
        if z_prev is not None and z_next is not None:
            g1[idx] += depth_step(z_prev[inside], z_next, np.full(idx.shape, step_px), n)
            z_prev = z_next
    if idx.size:
        raise RuntimeError("ray walk did not leave the layer; this is a bug")
    return g0, g1, length


def canvas_grid(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates ``(x, y)`` of a canvas, each of shape (height, width)."""
    if width < 1 or height < 1:
        raise ValueError(f"canvas: expected a positive size, got {width}×{height}")
    return np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)


def layer_heights(
    geometry: LayerGeometry,
    material: Material,
    light: Light,
    width: int,
    height: int,
    *,
    default_ray_angle_deg: float = 90.0,
    step_px: float = 0.25,
) -> Heights:
    """Front and back heights of one layer for one light, on the canvas grid.

    Parameters
    ----------
    geometry : LayerGeometry
    material : Material
        Supplies ``s0, s1, s2, n``.
    light : PointLight or DirectionalLight
        The ray centre.
    width, height : int
        Canvas size in pixels.
    default_ray_angle_deg : float
        Ray direction where the light gives none (DESIGN.md §2).
    step_px : float
        March step.

    Returns
    -------
    Heights
    """

    def front(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        dx, dy = ray_directions(light, xs, ys, default_ray_angle_deg)
        g0, g1, _ = integrate_rays(geometry, xs, ys, dx, dy, step_px=step_px, n=material.n)
        return -material.s0 * g0 + material.s1 * g1

    return heights_on_canvas(geometry, material, width, height, front)


def heights_on_canvas(
    geometry: LayerGeometry,
    material: Material,
    width: int,
    height: int,
    front: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> Heights:
    """Assemble :class:`Heights` on the canvas grid from ``front(x, y) → −s0·G0 + s1·G1``
    at the domain's pixel centres (the walk and the scans differ only there): fringe
    pixels sit on the boundary (F0 = 0), F1 = F0 − s2·T·D_layer over the support."""
    x, y = canvas_grid(width, height)
    alpha = geometry.alpha(x, y)
    domain = alpha >= INSIDE
    f0 = np.zeros((height, width))
    if np.any(domain):
        f0[domain] = front(x[domain], y[domain])
    support = alpha > 0.0
    f1 = np.where(support, f0 - material.s2 * geometry.thickness_px(x, y), 0.0)
    return Heights(f0=f0, f1=f1, alpha=alpha, domain=domain)
