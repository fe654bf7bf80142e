"""Per-pixel shading terms (DESIGN.md §4, companion-formulas §1–4).

Two-image barycentric diffuse, Blinn–Phong specular, the refraction and reflection
lookups and the 4-knot Fresnel curve. All functions work on flat arrays of ``P``
shaded points so the renderer can evaluate only the pixels a layer covers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from server.scene.model import Material

#: The ShapeMap prototype's light slide for the ``field`` reflection (0.2/(0.1 + |l_z|)).
SLIDE_Z_BIAS = 0.1


def ramp(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``clamp01((x − lo)/(hi − lo))``: the style ramp; close knots give toon bands."""
    if hi <= lo:
        raise ValueError(f"ramp: hi ({hi}) must exceed lo ({lo})")
    return np.clip((np.asarray(x, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)


def illumination(
    normal: np.ndarray,
    light_dirs: Sequence[np.ndarray],
    gains: Sequence[np.ndarray],
    material: Material,
    ambient: float,
    ao: np.ndarray,
    *,
    specular: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric weight ``w`` and specular colour for ``P`` points.

    ``w = clamp01(ambient + Σ_i ramp(n·l_i) · gain_i) · AO`` per colour channel, where
    ``gain_i = I_i · colour_i · atten_i · vis_i``. Specular is
    ``Σ_i k_s (n·h_i)^e · gain_i`` with ``h_i = normalize(l_i + v)``, ``v = (0, 0, 1)``.

    Parameters
    ----------
    normal : ndarray of shape (P, 3)
    light_dirs : sequence of ndarray of shape (P, 3)
        Unit vectors toward each light.
    gains : sequence of ndarray of shape (P, 3)
    material : Material
    ambient : float
    ao : ndarray of shape (P,)
    specular : ndarray of shape (P, 3) or None
        ``k_s`` per point (None: no specular term).

    Returns
    -------
    w : ndarray of shape (P, 3) in [0, 1]
    spec : ndarray of shape (P, 3)
    """
    total = np.full(normal.shape[:1] + (3,), float(ambient))
    spec = np.zeros(normal.shape[:1] + (3,))
    view = np.array([0.0, 0.0, 1.0])
    for to_light, gain in zip(light_dirs, gains, strict=True):
        cos = np.sum(normal * to_light, axis=-1)
        total += ramp(cos, material.ramp_lo, material.ramp_hi)[:, None] * gain
        if specular is not None:
            half = to_light + view
            half /= np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-12)
            n_dot_h = np.clip(np.sum(normal * half, axis=-1), 0.0, 1.0)
            facing = (cos > 0.0)[:, None]
            spec += np.where(facing, specular * (n_dot_h**material.shininess)[:, None] * gain, 0.0)
    return np.clip(total, 0.0, 1.0) * ao[:, None], spec


def fresnel_knots(material: Material) -> tuple[np.ndarray, np.ndarray]:
    """Knot positions (in ``c = n_z``, decreasing from 1) and values of the 4-knot curve.

    ``mock3d`` (companion §3.5): knots ``(1, A), (k1, 0), (k2, C), (0, 1)`` with
    ``ν = (a + 1)/2``, ``A = lerp(0.02, 0.30, ν)``, ``C = lerp(0.4, 1, ν)``,
    ``k = sqrt(1 − β²), sqrt(1 − γ²)``. ``shapemap`` (companion §1.3): its Chebyshev
    angle proxy read as ``sin θ``, so a proxy value ``k`` sits at ``c = sqrt(1 − k²)``,
    with the prototype's /4.
    """
    a = material.refraction_a
    if material.fresnel == "mock3d":
        nu = (a + 1.0) / 2.0
        positions = [
            1.0,
            math.sqrt(1 - material.fresnel_beta**2),
            math.sqrt(1 - material.fresnel_gamma**2),
            0.0,
        ]
        values = [0.02 + 0.28 * nu, 0.0, 0.4 + 0.6 * nu, 1.0]
    elif material.fresnel == "shapemap":
        t = (1.0 + a) / 2.0
        e, k2, k1, f0 = 0.8 + 0.2 * t, 0.6 + 0.1 * t, 0.5 - 0.3 * t, 1.0 - 0.9 * t
        positions = [1.0, math.sqrt(1 - k1**2), math.sqrt(1 - k2**2), math.sqrt(1 - e**2)]
        values = [f0 / 4.0, 0.0, 0.0, 0.25]
    else:
        raise ValueError(f"fresnel: {material.fresnel!r} is not a piecewise-linear preset")
    return np.array(positions), np.array(values)


def fresnel(c: np.ndarray, material: Material) -> np.ndarray:
    """Fresnel weight ``f`` of reflection against refraction at ``c = n_z``.

    Piecewise linear through the preset's knots (constant beyond the end knots), or
    Schlick's ``F0 + (1 − F0)(1 − c)^5`` with ``F0 = ((ior − 1)/(ior + 1))²``; then
    the bias ``φ``: ``φ + (1 − φ) f`` for ``φ > 0``, ``(1 + φ) f`` otherwise.
    """
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    if material.fresnel == "schlick":
        f0 = ((material.ior - 1.0) / (material.ior + 1.0)) ** 2
        f = f0 + (1.0 - f0) * (1.0 - c) ** 5
    else:
        positions, values = fresnel_knots(material)
        # np.interp wants increasing positions; equal knots are separated by a hair.
        xp = positions[::-1] + np.arange(4) * 1e-9
        f = np.interp(c, xp, values[::-1])
    phi = material.fresnel_bias
    return phi + (1.0 - phi) * f if phi > 0.0 else (1.0 + phi) * f


def refraction_offset(
    material: Material, field: np.ndarray, normal: np.ndarray, thick_px: np.ndarray
) -> np.ndarray:
    """Where a refracting layer samples what lies behind it, relative to ``p`` (px).

    ``linear``: ``−a · thick · N`` (``a > 0`` samples toward the centre of a dome:
    magnifies). ``snell``: refract ``(0, 0, −1)`` at ``n`` with ``η = 1/ior``, travel
    ``thick + gap`` and offset by ``t_xy/|t_z|`` times that.

    Parameters
    ----------
    field : ndarray of shape (P, 2)
    normal : ndarray of shape (P, 3)
    thick_px : ndarray of shape (P,)
        ``F0 − F1``.

    Returns
    -------
    ndarray of shape (P, 2)
    """
    if material.refraction == "linear":
        return -material.refraction_a * thick_px[:, None] * field
    eta = 1.0 / material.ior
    cos_i = normal[:, 2]
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    incident = np.array([0.0, 0.0, -1.0])
    t = eta * incident + (eta * cos_i - np.sqrt(np.maximum(k, 0.0)))[:, None] * normal
    depth = thick_px + material.refraction_gap_px
    return t[:, :2] / np.maximum(np.abs(t[:, 2:3]), 1e-6) * depth[:, None]


def reflection_uv(
    material: Material,
    field: np.ndarray,
    normal: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    canvas: tuple[int, int],
    toward_light: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Environment texture coordinates ``(u, v)`` (unwrapped) for ``P`` points.

    ``field``: like a lit sphere, ``0.5 + 0.5·s·N`` minus a slide
    ``env_slide · l_xy/(0.1 + |l_z|)`` with the primary light. ``plane``: the
    environment is a plane ``G = env_distance_px`` away, ``p + G · n_xy/n_z`` over
    the canvas size.
    """
    width, height = canvas
    if material.reflection == "field":
        slide = material.env_slide * toward_light[:2] / (SLIDE_Z_BIAS + abs(toward_light[2]))
        uv = 0.5 + 0.5 * material.s * field - slide
        return uv[:, 0], uv[:, 1]
    nz = np.maximum(normal[:, 2], 1e-3)
    rx = x + material.env_distance_px * normal[:, 0] / nz
    ry = y + material.env_distance_px * normal[:, 1] / nz
    return rx / width, ry / height
