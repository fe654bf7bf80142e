"""Shape maps from images that already describe a shape (DESIGN.md §6).

- :func:`build_normal`: a normal map (OpenGL or DirectX) taken as the field as it is. Its
  heights are the integral of ``(n_x, n_y)``, a flatter mock relief than the surface the
  normals came from (``n_x/n_z`` would be that surface's slope), as §6 says.
- :func:`build_height`: a height or depth map as the conservative field ``N = −∇h``, so
  that the heights of every light integrate back to ``h`` (up to ``h`` at the ray's entry).
- :func:`build_painted`: a painting read as a shape map, under an explicit convention.

:func:`masked_shape` is the last step of every builder of this package's images: it
zeroes field and thickness outside the input's alpha, which is kept as it is.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy import ndimage  # type: ignore[import-untyped]

from server.scene.builders.base import (
    Built,
    Progress,
    check_inputs,
    luminance,
    report_progress,
)
from server.scene.shapemap import BlueMode, Convention, ShapeField, decode_shape_map

#: An image whose every value is ``k/255`` to this many codes came from 8 bits.
_CODE_TOLERANCE = 1e-4

_BLUE_HELP = (
    "meaning of blue: 'thickness' (blue is T), 'nz_signed' (blue = (n_z + 1)/2, the usual "
    "normal-map encoding; T = n_z) or 'nz_unsigned' (blue = n_z; T = blue)"
)


class NormalParams(BaseModel):
    """How a normal map's pixels are read (explicit: no convention is guessed)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    convention: Literal["normal_gl", "normal_dx"] = Field(
        "normal_gl",
        description="'normal_gl' (green = up, OpenGL, Blender) or 'normal_dx' (green = down, "
        "DirectX, Unreal)",
    )
    blue: BlueMode = Field("nz_signed", description=_BLUE_HELP)


class HeightParams(BaseModel):
    """How a height (or depth) map's grey levels become heights in pixels."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    strength: float = Field(
        16.0,
        gt=0.0,
        le=10_000.0,
        description="height in canvas pixels of a white pixel: h = strength × luminance",
    )
    invert: bool = Field(
        False, description="black is high (depth maps that store distance from the camera)"
    )
    smoothing_px: float = Field(
        0.0,
        ge=0.0,
        le=64.0,
        description="Gaussian blur of h inside the alpha, in pixels (0 = none); smooths the "
        "terraces of 8-bit height maps before differencing",
    )


class PaintedParams(BaseModel):
    """How a painted shape map's pixels are read (explicit: no convention is guessed)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    convention: Convention = Field(
        "painted_lit_left",
        description="'painted_lit_left' (the paper's painting: red = light from the left, "
        "green = light from the top), 'normal_gl' (the shape-map encoding itself) or "
        "'normal_dx' (green flipped)",
    )
    blue: BlueMode = Field("thickness", description=_BLUE_HELP)


def masked_shape(field: np.ndarray, thickness: np.ndarray, alpha: np.ndarray) -> ShapeField:
    """A :class:`ShapeField` with field and thickness zeroed where ``alpha`` is 0.

    Parameters
    ----------
    field : ndarray of shape (rows, cols, 2), float64
        Scene frame.
    thickness : ndarray of shape (rows, cols), float64
        Clipped to [0, 1].
    alpha : ndarray of shape (rows, cols), float64
        Kept as it is (copied).

    Returns
    -------
    ShapeField
    """
    support = alpha > 0.0
    return ShapeField(
        field=np.where(support[..., None], field, 0.0),
        thickness=np.where(support, np.clip(thickness, 0.0, 1.0), 0.0),
        alpha=alpha.copy(),
    )


def _as_codes(image: np.ndarray) -> np.ndarray:
    """``image`` as uint8 codes when it holds 8-bit values, else as it is.

    :func:`decode_shape_map` reads the codes 127 and 128 as exactly 0 only when it sees
    integers; 8-bit images arrive here as floats ``k/255``, and without the codes a flat
    region would integrate into a slope of 1/255 per pixel. (A 16-bit image's middle is
    off by 1/65535, too little to matter.)
    """
    scaled = image * 255.0
    codes = np.rint(scaled)
    if float(np.max(np.abs(scaled - codes))) <= _CODE_TOLERANCE:
        return codes.astype(np.uint8)
    return image


def _decoded(
    images: list[np.ndarray], convention: Convention, blue: BlueMode, progress: Progress | None
) -> Built:
    """One image read as a shape map under ``convention`` and ``blue``."""
    check_inputs(images, at_least=1, at_most=1)
    image = images[0]
    report_progress(progress, 0.0, "decoding")
    decoded = decode_shape_map(_as_codes(image), convention, blue)
    report_progress(progress, 1.0, "done")
    return Built(shape=masked_shape(decoded.field, decoded.thickness, image[..., 3]))


def build_normal(
    images: list[np.ndarray], params: NormalParams, progress: Progress | None = None
) -> Built:
    """A normal map as a shape map: ``N = (n_x, n_y)`` in the scene frame.

    Parameters
    ----------
    images : list of one ndarray of shape (rows, cols, 4), float64 in [0, 1]
        The normal map (``r = (n_x + 1)/2``, ``g = (±n_y + 1)/2``), alpha = domain.
    params : NormalParams
    progress : callable, optional

    Returns
    -------
    Built
        The field integrated as it is (no renormalisation), thickness from blue per
        ``params.blue``, the image's alpha.

    Raises
    ------
    BuildError
        For anything but one RGBA float64 image in [0, 1].

    Examples
    --------
    >>> flat = np.full((4, 4, 4), [128, 128, 255, 255]) / 255.0
    >>> built = build_normal([flat], NormalParams())
    >>> bool(np.all(built.shape.field == 0.0)), float(built.shape.thickness.min())
    (True, 1.0)
    """
    return _decoded(images, params.convention, params.blue, progress)


def build_painted(
    images: list[np.ndarray], params: PaintedParams, progress: Progress | None = None
) -> Built:
    """A painted image as a shape map, as it is (the paper: any image is a shape map).

    Parameters
    ----------
    images : list of one ndarray of shape (rows, cols, 4), float64 in [0, 1]
    params : PaintedParams
    progress : callable, optional

    Returns
    -------
    Built
        :func:`~server.scene.shapemap.decode_shape_map` of the image under
        ``params.convention`` and ``params.blue``; the image's alpha.

    Raises
    ------
    BuildError
        For anything but one RGBA float64 image in [0, 1].

    Examples
    --------
    >>> lit_from_left_and_top = np.full((4, 4, 4), [1.0, 0.75, 0.3, 1.0])
    >>> build_painted([lit_from_left_and_top], PaintedParams()).shape.field[0, 0].tolist()
    [-1.0, -0.5]
    """
    return _decoded(images, params.convention, params.blue, progress)


def _derivative(h: np.ndarray, valid: np.ndarray, axis: int) -> np.ndarray:
    """``∂h`` along an array axis in units per pixel, using valid pixels only.

    Central differences where both neighbours along the axis are valid, one-sided where
    one is, 0 where none is: nothing is differenced across the domain's edge.
    """
    h_axis = np.moveaxis(h, axis, 0)
    v_axis = np.moveaxis(valid, axis, 0)
    pair = v_axis[1:] & v_axis[:-1]
    step = np.where(pair, h_axis[1:] - h_axis[:-1], 0.0)
    total = np.zeros(h_axis.shape)
    count = np.zeros(h_axis.shape)
    total[:-1] += step
    total[1:] += step
    count[:-1] += pair
    count[1:] += pair
    return np.moveaxis(total / np.maximum(count, 1.0), 0, axis)


def _smoothed(h: np.ndarray, valid: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur of ``h`` over the valid pixels only (normalised convolution)."""
    weight = valid.astype(np.float64)
    blurred = ndimage.gaussian_filter(h * weight, sigma_px, mode="constant")
    norm = ndimage.gaussian_filter(weight, sigma_px, mode="constant")
    return np.where(norm > 1e-12, blurred / np.maximum(norm, 1e-12), h)


def build_height(
    images: list[np.ndarray], params: HeightParams, progress: Progress | None = None
) -> Built:
    """A height map as the conservative field ``N = −∇h``, in pixels per pixel.

    ``h = strength · L`` with ``L`` the luminance (``1 − L`` when ``invert``), blurred by
    ``smoothing_px`` if asked. The gradient is taken in the scene frame (x = columns,
    y = rows, down) by central differences over the pixels with alpha > 0, one-sided at
    their edge. Where ``|N| > 1`` it is scaled back to 1 (the field's range): those
    pixels no longer integrate back to ``h``, and ``report["clamped_px"]`` counts them.

    Parameters
    ----------
    images : list of one ndarray of shape (rows, cols, 4), float64 in [0, 1]
        The height map (grey: any channel; colour: its luminance), alpha = domain.
    params : HeightParams
    progress : callable, optional

    Returns
    -------
    Built
        Field ``−∇h``; thickness ``h / strength`` (the grey level after invert and
        blur: a white pixel is full thickness); the image's alpha. ``report`` has
        ``clamped_px`` and ``max_slope`` (the largest ``|∇h|`` before the clamp).

    Raises
    ------
    BuildError
        For anything but one RGBA float64 image in [0, 1].

    Examples
    --------
    >>> ramp = np.ones((4, 4, 4)); ramp[..., :3] = (np.arange(4) / 4.0)[:, None]
    >>> build_height([ramp], HeightParams(strength=1.0)).shape.field[0, :, 0].tolist()
    [-0.25, -0.25, -0.25, -0.25]
    """
    check_inputs(images, at_least=1, at_most=1)
    image = images[0]
    report_progress(progress, 0.0, "heights")
    valid = image[..., 3] > 0.0
    level = luminance(image)
    if params.invert:
        level = 1.0 - level
    if params.smoothing_px > 0.0:
        level = _smoothed(level, valid, params.smoothing_px)
    h = params.strength * level
    report_progress(progress, 0.5, "gradient")
    field = -np.stack([_derivative(h, valid, 1), _derivative(h, valid, 0)], axis=-1)
    slope = np.linalg.norm(field, axis=-1)
    clamped = valid & (slope > 1.0)
    field = field / np.maximum(slope, 1.0)[..., None]
    report_progress(progress, 1.0, "done")
    return Built(
        shape=masked_shape(field, level, image[..., 3]),
        report={
            "clamped_px": float(np.count_nonzero(clamped)),
            "max_slope": float(slope[valid].max()) if np.any(valid) else 0.0,
        },
    )
