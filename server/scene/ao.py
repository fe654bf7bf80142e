"""Ambient occlusion (DESIGN.md §3): horizon-based, or the ShapeMap divergence filter.

Horizon AO looks, from a layer's front surface, along ``K`` directions up to ``R_ao``
over the solids of every layer (heights of the primary light). In each direction the
occlusion is measured in sines of elevation above the surface's own tangent (so a
convex dome is not darkened by its own curvature), and ``AO = 1 − strength · mean``.

Multi-scale AO (the real-time levels' cheap estimate, ``server/render/quality.py``)
compares the front surface with box averages of the scene's upper envelope at radii
2, 4, … ≤ R_ao: O(1) work per pixel whatever the radius, no direction search.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from server.scene.sampling import bilinear, masked_bilinear, mip_pyramid, sample_lod
from server.scene.shadows import Blocker


def horizon_ao(
    own: Blocker,
    solids: Sequence[Blocker | None],
    *,
    radius_px: float,
    directions: int = 8,
    strength: float = 1.0,
) -> np.ndarray:
    """Horizon AO of one layer, on the canvas grid, against every layer's solid.

    Along each of ``K`` directions, samples at distances ``r_j ≤ R_ao`` see each solid
    ``[bottom, top]`` as a band of elevations. One layer's bands along a direction merge
    into one band (from its lowest to its highest sample: at most one band per layer, so
    a GPU can sort them). The occlusion of the direction is the measure, in
    ``sin(elevation)``, of the union of the layers' bands above the surface's own
    tangent. The tangent is the slope of the receiver's own heights along the direction
    (central differences over 1 px): for a non-conservative field the solid's slope
    across the rays is not the field's. For solids that reach down past the receiver (a
    height field) this is the classic ``sin(horizon) − sin(tangent)``; a raised layer
    occludes only the band it spans, so light still comes from under it, as in the
    two-sided shadow test.

    Parameters
    ----------
    own : Blocker
        The receiving layer's solid: AO is computed over its support, its heights give
        the receiving points and tangents.
    solids : sequence of Blocker or None
        The occluders: every layer's solid for the primary light, None for layers that
        cast no shadow (they occlude no ambient light either). Include ``own`` for
        self-occlusion.
    radius_px : float
        Search radius ``R_ao``.
    directions : int
        ``K``.
    strength : float
        Scales the occlusion.

    Returns
    -------
    ndarray of shape (rows, cols), float64 in [0, 1]
    """
    if radius_px <= 0.0:
        raise ValueError(f"radius_px: expected a positive radius, got {radius_px!r}")
    support = own.heights.support
    out = np.ones(support.shape)
    rows, cols = np.nonzero(support)
    if rows.size == 0:
        return out
    x, y = cols + 0.5, rows + 0.5
    z = own.base[support] + own.heights.f0[support]
    samples = max(2, min(16, int(math.ceil(radius_px))))
    occlusion = np.zeros(x.shape)
    for k in range(directions):
        theta = 2.0 * math.pi * (k + 0.5) / directions
        ex, ey = math.cos(theta), math.sin(theta)
        tangent = _slope(own, x, y, z, ex, ey)
        floor = tangent / np.sqrt(1.0 + tangent**2)
        bands_lo, bands_hi = [], []
        for solid in (s for s in solids if s is not None):
            lo_k, hi_k = np.full(x.shape, 2.0), np.full(x.shape, -2.0)
            for j in range(1, samples + 1):
                r = radius_px * j / samples
                inside, bottom, top = solid.solid_at(x + r * ex, y + r * ey)
                lo, hi = (rise / np.sqrt(r * r + rise * rise) for rise in (bottom - z, top - z))
                lo_k = np.where(inside, np.minimum(lo_k, lo), lo_k)
                hi_k = np.where(inside, np.maximum(hi_k, hi), hi_k)
            seen = hi_k > -2.0
            bands_lo.append(np.where(seen, lo_k, 2.0))
            bands_hi.append(np.where(seen, hi_k, 2.0))
        if bands_lo:
            occlusion += _union_above(np.stack(bands_lo, 1), np.stack(bands_hi, 1), floor)
    out[support] = np.clip(1.0 - strength * occlusion / directions, 0.0, 1.0)
    return out


def _slope(
    own: Blocker, x: np.ndarray, y: np.ndarray, z: np.ndarray, ex: float, ey: float
) -> np.ndarray:
    """Slope of a layer's front surface along ``(ex, ey)``: central differences over 1 px,
    one-sided where the surface ends on one side, 0 where it ends on both."""
    in_f, _, top_f = own.solid_at(x + ex, y + ey)
    in_b, _, top_b = own.solid_at(x - ex, y - ey)
    central = 0.5 * (top_f - top_b)
    return np.where(in_f & in_b, central, np.where(in_f, top_f - z, np.where(in_b, z - top_b, 0.0)))


def _union_above(lo: np.ndarray, hi: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Length of the union of intervals ``[lo, hi]`` (rows of (P, n)) above ``floor`` (P,).

    Empty slots are marked with ``lo = hi = 2`` (above every sine).
    """
    order = np.argsort(lo, axis=1)
    lo = np.take_along_axis(lo, order, axis=1)
    hi = np.take_along_axis(np.minimum(hi, 1.0), order, axis=1)
    reach = np.maximum.accumulate(np.maximum(hi, floor[:, None]), axis=1)
    before = np.concatenate([floor[:, None], reach[:, :-1]], axis=1)
    return np.sum(np.clip(hi - np.maximum(lo, before), 0.0, None), axis=1)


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


def upper_envelope(solids: Sequence[Blocker | None]) -> tuple[np.ndarray, np.ndarray]:
    """The highest front surface of the casting layers on the canvas grid, and where any
    covers the pixel (E = 0 where none does)."""
    tops = [
        np.where(s.heights.domain, s.base + s.heights.f0, -np.inf) for s in solids if s is not None
    ]
    if not tops:
        raise ValueError("solids: no casting layer")
    top = np.max(np.stack(tops), axis=0)
    weight = np.isfinite(top).astype(np.float64)
    return np.where(weight > 0.0, top, 0.0), weight


def multiscale_ao(
    own: Blocker,
    solids: Sequence[Blocker | None],
    *,
    radius_px: float,
    strength: float = 1.0,
) -> np.ndarray:
    """Multi-scale AO of one layer against the upper envelope ``E`` of the casting layers.

    The pyramid of ``(E·w, w, x·w, y·w)`` (2×2 boxes, ``mip_pyramid``) gives, at level
    ``k``, the envelope's mean ``Ē`` over ``2^k`` px and the centroid ``c`` of the pixels it
    covers there. What a locally planar front surface would show there is
    ``Z + ∇Z·(c − p)`` (``∇Z`` by central differences over 1 px, one-sided at the layer's
    edge, as the horizon AO's tangent); the rise above that, ``x = (Ē − Z − ∇Z·(c − p))/2^k``,
    counts as the sine of its elevation, ``max(x, 0)/√(1 + x²)``, at every level with
    ``2^k ≤ R_ao`` (at least level 1), and ``AO = 1 − strength · mean over the levels``.
    So a plane (any tilt) or a dome is not darkened, not even at its rim; a hollow and the
    ground next to a taller layer are. Outside the receiver's support AO is 1.
    """
    if radius_px <= 0.0:
        raise ValueError(f"radius_px: expected a positive radius, got {radius_px!r}")
    support = own.heights.support
    out = np.ones(support.shape)
    rows, cols = np.nonzero(support)
    if rows.size == 0 or all(s is None for s in solids):
        return out  # nothing to shade, or nothing occludes ambient light
    envelope, weight = upper_envelope(solids)
    height, width = envelope.shape
    gx, gy = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    pyramid = mip_pyramid(
        np.stack([envelope, np.ones_like(gx), gx, gy], axis=-1) * weight[..., None]
    )
    x, y = cols + 0.5, rows + 0.5
    z = own.base[support] + own.heights.f0[support]
    slope_x = _slope(own, x, y, z, 1.0, 0.0)
    slope_y = _slope(own, x, y, z, 0.0, 1.0)
    levels = [k for k in range(1, len(pyramid)) if 2.0**k <= radius_px] or [1]
    occlusion = np.zeros(x.shape)
    for k in levels:
        mean = sample_lod(pyramid, x / width, y / height, float(min(k, len(pyramid) - 1)))
        seen = mean[..., 1] > 0.0
        w = np.where(seen, mean[..., 1], 1.0)
        planar = z + slope_x * (mean[..., 2] / w - x) + slope_y * (mean[..., 3] / w - y)
        rise = np.where(seen, np.maximum((mean[..., 0] / w - planar) / 2.0**k, 0.0), 0.0)
        occlusion += rise / np.sqrt(1.0 + rise * rise)
    out[support] = np.clip(1.0 - strength * occlusion / len(levels), 0.0, 1.0)
    return out
