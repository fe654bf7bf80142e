"""Shape maps from photographs of real objects under known lights (DESIGN.md §6).

Every builder here recovers a unit surface normal ``n = (n_x, n_y, n_z)`` per pixel, in
the scene frame (x right, y down, z toward the viewer), assuming a Lambertian surface and
an orthographic camera, and stores the field ``N = (n_x, n_y)`` with thickness ``n_z``:
what the paper does with rendered normals and what a normal map gives. So a sphere's
normals are :func:`~server.scene.fields.dome_shape`'s field ``(p − o)/R``, and the shading
normals ``(N, sqrt(1 − |N|²))`` of §1 are the recovered normals. (Its heights are the
flatter mock relief of a normal map, not the photographed surface: ``n_xy/n_z`` would be
that surface's slope, but it is unbounded at a silhouette and no longer the shading normal.)

- :func:`build_photo_rg`: one photograph under a red light from the left and a green light
  from the top (the paper's §Photographing): red and green are two shadings of one normal.
- :func:`build_photo_pair`: the same two lights in two photographs (their luminances).
- :func:`build_photometric`: three or more photographs with known light directions
  (least-squares photometric stereo), which also gives the albedo.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from server.scene.builders.base import (
    BuildError,
    Built,
    Progress,
    check_inputs,
    luminance,
    report_progress,
)
from server.scene.builders.maps import masked_shape
from server.scene.shapemap import ShapeField

Unit = Annotated[float, Field(ge=0.0, le=1.0)]
Direction = tuple[
    Annotated[float, Field(allow_inf_nan=False)],
    Annotated[float, Field(allow_inf_nan=False)],
    Annotated[float, Field(allow_inf_nan=False)],
]
#: Light matrices with a larger condition number are refused: photometric stereo would
#: multiply the photographs' noise by about that much.
MAX_LIGHT_CONDITION = 100.0


class _TwoLightParams(BaseModel):
    """What the two-light builders share: the lights' elevation and the exposure rule."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    elevation_deg: float = Field(
        30.0,
        ge=5.0,
        le=80.0,
        description="angle of both lights above the picture plane (30: the paper's reading "
        "of red = green = 0.5 as a flat surface)",
    )
    white_percentile: float = Field(
        99.5,
        ge=50.0,
        le=100.0,
        description="percentile of each light's brightness inside the object taken as a "
        "surface that faces that light squarely (divides out exposure, light power and a "
        "uniform albedo)",
    )


class PhotoRGParams(_TwoLightParams):
    """One photograph: red light from the left, green light from the top."""


class PhotoPairParams(_TwoLightParams):
    """Two photographs: ``images[0]`` lit from the left, ``images[1]`` from the top."""


class PhotometricParams(BaseModel):
    """Photometric stereo: one light direction per photograph, in order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    light_dirs: list[Direction] = Field(
        min_length=3,
        max_length=32,
        description="direction toward each photograph's light, scene frame (x right, y down, "
        "z toward the camera, z > 0), one per photograph in order; normalised here",
    )
    ambient: Unit = Field(0.0, description="brightness every photograph has without its light")
    shadow_threshold: Unit = Field(
        0.02, description="samples at most this bright (after ambient) are shadows: not fitted"
    )
    saturation: Unit = Field(
        0.98, description="samples with a channel at least this bright are clipped: not fitted"
    )
    shadow_tint: tuple[Unit, Unit, Unit] = Field(
        (0.25, 0.25, 0.35),
        description="the dark painting is the albedo times this (Material.shadow_tint's default)",
    )

    @field_validator("light_dirs")
    @classmethod
    def _unit_spanning(cls, value: list[Direction]) -> list[Direction]:
        unit: list[Direction] = []
        for index, (x, y, z) in enumerate(value):
            norm = math.sqrt(x * x + y * y + z * z)
            if norm < 1e-12:
                raise ValueError(f"light_dirs[{index}] is the zero vector")
            if z <= 0.0:
                raise ValueError(f"light_dirs[{index}] must point toward the camera (z > 0)")
            unit.append((x / norm, y / norm, z / norm))
        condition = float(np.linalg.cond(np.array(unit)))
        if not condition <= MAX_LIGHT_CONDITION:
            raise ValueError(
                f"the directions are (nearly) coplanar with the origin: the light matrix's "
                f"condition number is {condition:.3g} (at most {MAX_LIGHT_CONDITION:g}); "
                "photometric stereo needs lights from at least three independent directions"
            )
        return unit


def _photo_shape(normals: np.ndarray, alpha: np.ndarray) -> ShapeField:
    """Unit normals to field ``(n_x, n_y)`` and thickness ``n_z``, as a ShapeField."""
    return masked_shape(normals[..., :2], normals[..., 2], alpha)


def _alpha_of(images: list[np.ndarray]) -> np.ndarray:
    """The object: where every photograph has alpha (their pixelwise minimum)."""
    alpha = images[0][..., 3].copy()
    for image in images[1:]:
        np.minimum(alpha, image[..., 3], out=alpha)
    return alpha


def _gain(level: np.ndarray, inside: np.ndarray, percentile: float, where: str) -> float:
    """Brightness of a surface facing the light squarely: a percentile inside the object."""
    if not np.any(inside):
        raise BuildError(where, "no pixel has alpha ≥ 0.5: there is no object to measure")
    gain = float(np.percentile(level[inside], percentile))
    if gain <= 1e-6:
        raise BuildError(where, "is black inside the object: its light is missing")
    return gain


def _two_light_normals(
    left: np.ndarray, top: np.ndarray, elevation_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals whose shadings under the left and top lights are ``left`` and ``top``.

    The lights point to ``l_L = (−c, 0, s)`` and ``l_T = (0, −c, s)`` (``s, c`` = sine and
    cosine of the elevation). With ``n_z = t``, ``n·l_L = a`` and ``n·l_T = b`` give
    ``n_x = (s·t − a)/c``, ``n_y = (s·t − b)/c`` and ``|n| = 1`` a quadratic in ``t``,
    ``(1 + s²)t² − 2s(a + b)t + a² + b² − c² = 0``. Its two roots are mirror images in
    the plane of the two lights; the larger ``t`` is taken (normals tilted toward both
    lights beyond that plane are read as their mirror). Where the roots are complex
    (brightness no unit normal gives), the vertex is taken and the vector normalised.

    Returns
    -------
    normals : ndarray of shape (rows, cols, 3)
    unreachable : ndarray of shape (rows, cols), bool
    """
    s, c = math.sin(math.radians(elevation_deg)), math.cos(math.radians(elevation_deg))
    a, b = np.clip(left, 0.0, 1.0), np.clip(top, 0.0, 1.0)
    half = s * (a + b)
    discriminant = half * half - (1.0 + s * s) * (a * a + b * b - c * c)
    t = np.clip((half + np.sqrt(np.maximum(discriminant, 0.0))) / (1.0 + s * s), 0.0, 1.0)
    normals = np.stack([(s * t - a) / c, (s * t - b) / c, t], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return normals, discriminant < 0.0


def _two_light_build(
    left: np.ndarray,
    top: np.ndarray,
    alpha: np.ndarray,
    params: _TwoLightParams,
    where: tuple[str, str],
    progress: Progress | None,
) -> Built:
    """The shared body of the two-light builders, from each light's brightness."""
    report_progress(progress, 0.1, "exposure")
    inside = alpha >= 0.5
    gain_left = _gain(left, inside, params.white_percentile, where[0])
    gain_top = _gain(top, inside, params.white_percentile, where[1])
    report_progress(progress, 0.4, "normals")
    normals, unreachable = _two_light_normals(
        left / gain_left, top / gain_top, params.elevation_deg
    )
    shadowed = inside & ((left <= 1e-3 * gain_left) | (top <= 1e-3 * gain_top))
    report_progress(progress, 1.0, "done")
    return Built(
        shape=_photo_shape(normals, alpha),
        report={
            "gain_left": gain_left,
            "gain_top": gain_top,
            "shadowed_px": float(np.count_nonzero(shadowed)),
            "unreachable_px": float(np.count_nonzero(inside & unreachable)),
        },
    )


def build_photo_rg(
    images: list[np.ndarray], params: PhotoRGParams, progress: Progress | None = None
) -> Built:
    """One photograph under a red light from the left and a green light from the top.

    Red is the shading ``ρ_r·I_r·max(0, n·l_L)`` and green ``ρ_g·I_g·max(0, n·l_T)``; each
    is divided by its ``white_percentile`` inside the object (which stands for ``ρ·I``),
    then :func:`_two_light_normals` gives the normal. Blue is not used.

    Two numbers per pixel determine the normal's two degrees of freedom and nothing
    more, so only an albedo that is uniform (in red and in green separately) is divided
    out; albedo texture reads as shape. Attached shadows (a channel at 0) give the
    normal on the shadow's edge, not beyond it.

    Parameters
    ----------
    images : list of one ndarray of shape (rows, cols, 4), float64 in [0, 1]
        Linear RGB (undo the camera's gamma first); alpha = the object.
    params : PhotoRGParams
    progress : callable, optional

    Returns
    -------
    Built
        Field ``(n_x, n_y)``, thickness ``n_z``, the photograph's alpha. ``report`` has the
        gains used, ``shadowed_px`` and ``unreachable_px`` (brightness pairs no normal
        gives under the model).

    Raises
    ------
    BuildError
        For anything but one RGBA float64 image, an image without an object (alpha ≥ 0.5)
        or with a black red or green channel there.
    """
    check_inputs(images, at_least=1, at_most=1)
    photo = images[0]
    return _two_light_build(
        photo[..., 0],
        photo[..., 1],
        photo[..., 3],
        params,
        ("images[0] (red)", "images[0] (green)"),
        progress,
    )


def build_photo_pair(
    images: list[np.ndarray], params: PhotoPairParams, progress: Progress | None = None
) -> Built:
    """Two photographs, lit from the left (``images[0]``) and from the top (``images[1]``).

    As :func:`build_photo_rg`, with each photograph's luminance as its light's shading:
    a uniform albedo of any colour divides out, albedo texture still reads as shape.

    Parameters
    ----------
    images : list of two ndarrays of shape (rows, cols, 4), float64 in [0, 1]
        Linear RGB of the same view; the object is where both alphas are.
    params : PhotoPairParams
    progress : callable, optional

    Returns
    -------
    Built
        As :func:`build_photo_rg`; alpha is the smaller of the two photographs'.

    Raises
    ------
    BuildError
        For anything but two RGBA float64 images of one size, no object, or a black
        photograph.
    """
    check_inputs(images, at_least=2, at_most=2)
    return _two_light_build(
        luminance(images[0]),
        luminance(images[1]),
        _alpha_of(images),
        params,
        ("images[0]", "images[1]"),
        progress,
    )


def _samples(
    images: list[np.ndarray], params: PhotometricParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample brightness (luminance − ambient), whether it is unclipped, and whether it
    is usable (unclipped and no shadow), each of shape (pixels, photos)."""
    level = np.stack([luminance(image).reshape(-1) for image in images], axis=1)
    level -= params.ambient
    unclipped = np.stack(
        [image[..., :3].max(axis=-1).reshape(-1) < params.saturation for image in images], axis=1
    )
    return level, unclipped, unclipped & (level > params.shadow_threshold)


def _pattern_solvers(
    lights: np.ndarray, usable: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares solvers for each pixel's set of usable samples.

    Pixels share the solver of their set (there are few distinct sets), so each is a
    pseudo-inverse of the light matrix with the unusable rows zeroed. A set of fewer than
    three samples, or one as badly conditioned as :data:`MAX_LIGHT_CONDITION` allows the
    whole matrix, falls back to all samples (its shadows then count as ``n·l = 0``).

    Returns
    -------
    solvers : ndarray of shape (sets, 3, photos)
    index : ndarray of shape (pixels,), int
        Each pixel's set.
    fallback : ndarray of shape (sets,), bool
    """
    codes = usable.astype(np.int64) @ (1 << np.arange(usable.shape[1], dtype=np.int64))
    unique, index = np.unique(codes, return_inverse=True)
    masks = (unique[:, None] >> np.arange(usable.shape[1])) & 1 == 1
    weighted = np.where(masks[..., None], lights, 0.0)
    singular = np.linalg.svd(weighted, compute_uv=False)
    fallback = (masks.sum(axis=1) < 3) | (singular[:, -1] * MAX_LIGHT_CONDITION < singular[:, 0])
    weighted[fallback] = lights
    return np.linalg.pinv(weighted), index.reshape(-1), fallback


def _fitted_normals(
    lights: np.ndarray, level: np.ndarray, usable: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (pixels, 3) from ``g = ρ·n`` fitted to the usable samples, and which
    pixels fell back to all samples (pixels,). A ``g`` facing away (``g_z < 0``) is laid
    into the picture plane; a black pixel (``g = 0``) faces the camera."""
    solvers, index, fallback = _pattern_solvers(lights, usable)
    g = np.zeros((level.shape[0], 3))
    for k in range(level.shape[1]):
        g += solvers[index, :, k] * level[:, k, None]
    g[:, 2] = np.maximum(g[:, 2], 0.0)
    length = np.linalg.norm(g, axis=1, keepdims=True)
    normals = np.where(length > 1e-9, g / np.maximum(length, 1e-9), np.array([0.0, 0.0, 1.0]))
    return normals, fallback[index]


def _albedo(
    normals: np.ndarray,
    lights: np.ndarray,
    images: list[np.ndarray],
    unclipped: np.ndarray,
    ambient: float,
) -> np.ndarray:
    """Per-channel albedo ``Σ s·I / Σ s²`` over unclipped samples, ``s = max(0, n·l)``,
    shape (pixels, 3), clipped to [0, 1]."""
    shading = np.maximum(normals @ lights.T, 0.0) * unclipped
    numerator = np.zeros(normals.shape)
    for k, image in enumerate(images):
        colour = np.maximum(image[..., :3].reshape(-1, 3) - ambient, 0.0)
        numerator += shading[:, k, None] * colour
    denominator = np.sum(shading * shading, axis=1, keepdims=True)
    return np.clip(numerator / np.maximum(denominator, 1e-12), 0.0, 1.0)


def build_photometric(
    images: list[np.ndarray], params: PhotometricParams, progress: Progress | None = None
) -> Built:
    """Photometric stereo: normal and albedo per pixel from photographs under known lights.

    Per pixel, ``g = ρ·n`` is the least-squares solution of ``L·g = I`` over the samples
    that are neither shadowed nor clipped (``L``: the unit light directions, ``I``: each
    photograph's luminance minus ``ambient``, lights of equal power assumed); ``n = g/|g|``
    (a normal facing away, ``n_z < 0``, is laid into the picture plane). The albedo colour
    is then fitted per channel. A pixel with fewer than three usable samples is solved
    with all of them (``shadowed_px`` counts those).

    Parameters
    ----------
    images : list of ndarrays of shape (rows, cols, 4), float64 in [0, 1]
        Three or more linear-RGB photographs of the same view, one per light direction;
        the object is where every alpha is.
    params : PhotometricParams
    progress : callable, optional

    Returns
    -------
    Built
        Field ``(n_x, n_y)``, thickness ``n_z``, the smallest alpha; channels ``light``
        (the albedo, alpha as the shape's) and ``dark`` (albedo × ``shadow_tint``).
        ``report``: ``shadowed_px`` and ``residual`` (RMS of photograph − model, in
        brightness, over the object's fitted samples).

    Raises
    ------
    BuildError
        For fewer than three images, images of different sizes, or a number of light
        directions that is not the number of images.
    """
    rows, cols = check_inputs(images, at_least=3)
    lights = np.array(params.light_dirs)
    if len(lights) != len(images):
        raise BuildError(
            "params.light_dirs",
            f"{len(lights)} directions for {len(images)} images: give one per image",
        )
    report_progress(progress, 0.0, "samples")
    alpha = _alpha_of(images)
    level, unclipped, usable = _samples(images, params)
    report_progress(progress, 0.3, "normals")
    normals, fallback = _fitted_normals(lights, level, usable)
    report_progress(progress, 0.7, "albedo")
    albedo = _albedo(normals, lights, images, unclipped, params.ambient)
    inside = alpha.reshape(-1) >= 0.5
    model = luminance(albedo)[:, None] * np.maximum(normals @ lights.T, 0.0)
    fitted = usable & inside[:, None]
    residual = float(np.sqrt(np.mean((level - model)[fitted] ** 2))) if np.any(fitted) else 0.0
    light = np.concatenate([albedo.reshape(rows, cols, 3), alpha[..., None]], axis=-1)
    light[alpha <= 0.0] = 0.0
    dark = light * np.array([*params.shadow_tint, 1.0])
    report_progress(progress, 1.0, "done")
    return Built(
        shape=_photo_shape(normals.reshape(rows, cols, 3), alpha),
        channels={"light": light, "dark": dark},
        report={
            "shadowed_px": float(np.count_nonzero(fallback & inside)),
            "residual": residual,
        },
    )
