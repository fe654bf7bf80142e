"""Ambient occlusion (DESIGN.md §3): horizon-based, or the ShapeMap divergence filter.

Horizon AO looks, from a layer's front surface, along ``K`` directions up to ``R_ao``
over the *top surface of the scene* (the highest front surface of any layer, heights
of the primary light). In each direction the occlusion is the sine of the horizon
angle minus the sine of the surface's own tangent angle (so a convex dome is not
darkened by its own curvature), and ``AO = 1 − strength · mean``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from server.scene.sampling import bilinear, masked_bilinear


def top_surface(
    tops: Sequence[np.ndarray], domains: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Highest front surface over all layers, and where any layer is present.

    Parameters
    ----------
    tops : sequence of ndarray of shape (rows, cols)
        Each layer's ``z_b + F0``.
    domains : sequence of bool ndarray of shape (rows, cols)

    Returns
    -------
    height : ndarray of shape (rows, cols), 0 where no layer is present
    present : bool ndarray of shape (rows, cols)
    """
    height = np.full(tops[0].shape, -np.inf)
    for top, domain in zip(tops, domains, strict=True):
        height = np.where(domain, np.maximum(height, top), height)
    present = np.isfinite(height)
    return np.where(present, height, 0.0), present


def horizon_ao(
    receiver_top: np.ndarray,
    receiver_field: np.ndarray,
    support: np.ndarray,
    scene_height: np.ndarray,
    scene_present: np.ndarray,
    *,
    radius_px: float,
    directions: int = 8,
    strength: float = 1.0,
    s0: float = 1.0,
) -> np.ndarray:
    """Horizon AO of one layer, on the canvas grid.

    Parameters
    ----------
    receiver_top : ndarray of shape (rows, cols)
        The layer's ``z_b + F0``.
    receiver_field : ndarray of shape (rows, cols, 2)
        Canvas-frame field; the tangent slope along ``e`` is ``−s0 · N·e``.
    support : bool ndarray of shape (rows, cols)
        Pixels to evaluate; 1 elsewhere.
    scene_height, scene_present : from :func:`top_surface`
    radius_px : float
        Search radius ``R_ao``.
    directions : int
        ``K``.
    strength : float
        Scales the occlusion.
    s0 : float
        The layer's field scale (tangents follow the heights).

    Returns
    -------
    ndarray of shape (rows, cols), float64 in [0, 1]
    """
    if radius_px <= 0.0:
        raise ValueError(f"radius_px: expected a positive radius, got {radius_px!r}")
    out = np.ones(receiver_top.shape)
    rows, cols = np.nonzero(support)
    if rows.size == 0:
        return out
    x, y, z = cols + 0.5, rows + 0.5, receiver_top[support]
    field = receiver_field[support]
    samples = max(2, min(16, int(math.ceil(radius_px))))
    mask = scene_present.astype(np.float64)
    occlusion = np.zeros(x.shape)
    for k in range(directions):
        theta = 2.0 * math.pi * (k + 0.5) / directions
        ex, ey = math.cos(theta), math.sin(theta)
        tangent = -s0 * (field[:, 0] * ex + field[:, 1] * ey)
        sin_tangent = tangent / np.sqrt(1.0 + tangent**2)
        sin_horizon = sin_tangent.copy()
        for j in range(1, samples + 1):
            r = radius_px * j / samples
            qx, qy = x + r * ex, y + r * ey
            valid = bilinear(mask, qx, qy) >= 0.5
            rise = masked_bilinear(scene_height, mask, qx, qy) - z
            sin_elev = rise / np.sqrt(r * r + rise * rise)
            sin_horizon = np.where(valid, np.maximum(sin_horizon, sin_elev), sin_horizon)
        occlusion += np.clip(sin_horizon - sin_tangent, 0.0, 1.0)
    out[support] = np.clip(1.0 - strength * occlusion / directions, 0.0, 1.0)
    return out


def divergence_ao(
    field: np.ndarray,
    domain: np.ndarray,
    support: np.ndarray,
    *,
    radius_px: float,
    strength: float = 1.0,
) -> np.ndarray:
    """The ShapeMap prototype's divergence AO (companion-formulas §2), in scene units.

    ``A = Σ w (N(p+o) − N(p))·o / Σ w |o|²`` over the 16 offsets ``o ∈ {±r/2, ±r}²``
    with ``w = 2^(−|o|²/r²)`` times the domain; ``A`` is about half the divergence.
    Concave regions (``A < 0``) darken: ``AO = clamp01(1 + strength · r · A)``, convex
    ones stay at 1.

    Parameters
    ----------
    field : ndarray of shape (rows, cols, 2)
    domain, support : bool ndarray of shape (rows, cols)
    radius_px : float
    strength : float

    Returns
    -------
    ndarray of shape (rows, cols), float64 in [0, 1]
    """
    if radius_px <= 0.0:
        raise ValueError(f"radius_px: expected a positive radius, got {radius_px!r}")
    out = np.ones(domain.shape)
    rows, cols = np.nonzero(support)
    if rows.size == 0:
        return out
    x, y = cols + 0.5, rows + 0.5
    mask = domain.astype(np.float64)
    centre = field[support]
    numerator = np.zeros(x.shape)
    denominator = np.zeros(x.shape)
    steps = (-radius_px, -radius_px / 2.0, radius_px / 2.0, radius_px)
    for ox in steps:
        for oy in steps:
            qx, qy = x + ox, y + oy
            w = 2.0 ** (-(ox * ox + oy * oy) / radius_px**2) * bilinear(mask, qx, qy)
            delta = masked_bilinear(field, mask, qx, qy) - centre
            numerator += w * (delta[:, 0] * ox + delta[:, 1] * oy)
            denominator += w * (ox * ox + oy * oy)
    a = numerator / np.maximum(denominator, 1e-12)
    out[support] = np.clip(1.0 + strength * radius_px * np.minimum(a, 0.0), 0.0, 1.0)
    return out
