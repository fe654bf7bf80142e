"""Shape maps: RGBA images that hold a 2D vector field, a thickness and a domain.

Encoding (DESIGN.md §1): ``r = (N0 + 1)/2``, ``g = (N1 + 1)/2``, ``b = T``, ``a`` = domain,
with ``(N0, N1)`` in the OpenGL normal-map convention (N1 toward *up*). In the scene
frame y points down, so the scene field is ``(N0, −N1)``; that flip lives in
:func:`gl_to_scene` and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from server.scene._validate import (
    check_field,
    check_image,
    check_plane,
    lookup,
    to_unit,
    unit_table,
)

Convention = Literal["normal_gl", "normal_dx", "painted_lit_left"]
BlueMode = Literal["thickness", "nz_signed", "nz_unsigned"]
CONVENTIONS: tuple[str, ...] = ("normal_gl", "normal_dx", "painted_lit_left")
BLUE_MODES: tuple[str, ...] = ("thickness", "nz_signed", "nz_unsigned")


@dataclass(frozen=True)
class ShapeField:
    """A decoded shape map, all arrays float64 (float32 for rendering) of the image's
    (rows, cols).

    Attributes
    ----------
    field : ndarray of shape (rows, cols, 2)
        The vector field N in the scene frame (x right, y down).
    thickness : ndarray of shape (rows, cols)
        T in [0, 1].
    alpha : ndarray of shape (rows, cols)
        Domain channel in [0, 1]; inside where the bilinear alpha is ≥ 0.5.
    """

    field: np.ndarray
    thickness: np.ndarray
    alpha: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.alpha.shape[0]), int(self.alpha.shape[1]))


def gl_to_scene(n0: np.ndarray, n1: np.ndarray) -> np.ndarray:
    """Stack GL-convention components into a scene-frame field (the one y flip).

    The map is its own inverse, so encoding uses it too.
    """
    return np.stack([n0, -n1], axis=-1)


def _signed(channel: np.ndarray, raw: np.ndarray) -> np.ndarray:
    """``2c − 1``, with the two integer codes nearest the middle decoded as exactly 0.

    An 8-bit channel cannot hold 0.5: 127 and 128 both mean "no tilt" (otherwise a
    flat painted region would integrate into a slope of 1/255 per pixel).
    """
    value = 2.0 * channel - 1.0
    if raw.dtype.kind == "u":
        top = np.iinfo(raw.dtype).max
        value = np.where(np.abs(2 * raw.astype(np.int64) - top) <= 1, 0.0, value)
    return value


def _tables(
    codes: np.dtype[np.unsignedinteger], blue: BlueMode, dtype: type[np.floating]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per code of an integer shape map: ``2c − 1`` (:func:`_signed`), the thickness and
    the unit value, computed in float64 (as per sample before) and rounded once to
    ``dtype`` (in float32 ``2c − 1`` would lose bits near 0: what a browser computes is
    the float64 value rounded)."""
    every = np.arange(np.iinfo(codes).max + 1, dtype=codes)
    unit = unit_table(codes, np.float64)
    signed = _signed(unit, every)
    thickness = unit if blue in ("thickness", "nz_unsigned") else np.clip(signed, 0.0, 1.0)
    return signed.astype(dtype), thickness.astype(dtype), unit.astype(dtype)


def decode_shape_map(
    rgba: np.ndarray,
    convention: Convention = "normal_gl",
    blue: BlueMode = "thickness",
    *,
    dtype: type[np.floating] = np.float64,
) -> ShapeField:
    """Decode a shape-map image into field, thickness and domain.

    Parameters
    ----------
    rgba : ndarray of shape (rows, cols, 4) or (rows, cols, 3)
        uint8, uint16 or float in [0, 1]. Without alpha the whole image is the domain.
    convention : {'normal_gl', 'normal_dx', 'painted_lit_left'}
        ``normal_dx`` has green flipped (N1 toward down); ``painted_lit_left`` is the
        paper's painting convention (red = light from the left), so red is flipped.
    blue : {'thickness', 'nz_signed', 'nz_unsigned'}
        Meaning of blue. For ``nz_*`` (normal maps that store n_z as ``(nz+1)/2`` or
        ``nz``) the thickness is taken as ``clip(nz, 0, 1)``.
    dtype : float64 or float32
        Of the decoded arrays: float64 for the builders' maths, float32 for rendering
        (the renderers sample it in float64; a 40 MP map is 0.6 GB less).

    Returns
    -------
    ShapeField

    Examples
    --------
    >>> img = np.array([[[255, 0, 51, 255]]], dtype=np.uint8)
    >>> decode_shape_map(img).field[0, 0].tolist()
    [1.0, 1.0]
    """
    check_image(rgba, name="rgba", channels=(3, 4))
    if convention not in CONVENTIONS:
        raise ValueError(
            f"convention: expected one of {', '.join(CONVENTIONS)}, got {convention!r}"
        )
    if blue not in BLUE_MODES:
        raise ValueError(f"blue: expected one of {', '.join(BLUE_MODES)}, got {blue!r}")
    if rgba.dtype.kind == "u":
        return _decode_codes(rgba, convention, blue, dtype)
    unit = to_unit(rgba, dtype)
    n0 = _signed(unit[..., 0], rgba[..., 0])
    n1 = _signed(unit[..., 1], rgba[..., 1])
    if convention == "normal_dx":
        n1 = -n1
    elif convention == "painted_lit_left":
        n0 = -n0
    b = unit[..., 2]
    if blue == "thickness":
        thickness = b
    elif blue == "nz_signed":
        thickness = np.clip(_signed(b, rgba[..., 2]), 0.0, 1.0)
    else:
        thickness = b.copy()
    alpha = unit[..., 3] if rgba.shape[2] == 4 else np.ones(rgba.shape[:2], dtype)
    return ShapeField(field=gl_to_scene(n0, n1), thickness=thickness, alpha=alpha)


def _decode_codes(
    rgba: np.ndarray, convention: Convention, blue: BlueMode, dtype: type[np.floating]
) -> ShapeField:
    """:func:`decode_shape_map` of an integer image through per-code tables: the same
    values, and no whole-image array but the outputs (field, thickness, alpha)."""
    signed, thickness_of, unit = _tables(rgba.dtype, blue, dtype)
    # the scene field is (N0, −N1) (gl_to_scene); the conventions flip one component
    first = -signed if convention == "painted_lit_left" else signed
    second = signed if convention == "normal_dx" else -signed
    field = np.empty((*rgba.shape[:2], 2), dtype)
    lookup(first, rgba[..., 0], field[..., 0])
    lookup(second, rgba[..., 1], field[..., 1])
    thickness = lookup(thickness_of, rgba[..., 2])
    alpha = lookup(unit, rgba[..., 3]) if rgba.shape[2] == 4 else np.ones(rgba.shape[:2], dtype)
    return ShapeField(field=field, thickness=thickness, alpha=alpha)


def encode_shape_map(
    field: np.ndarray,
    thickness: np.ndarray,
    alpha: np.ndarray,
    *,
    convention: Convention = "normal_gl",
    bits: Literal[8, 16] = 8,
) -> np.ndarray:
    """Encode a scene-frame field, thickness and domain as an RGBA shape map.

    Parameters
    ----------
    field : ndarray of shape (rows, cols, 2), float
        Components are clipped to [−1, 1].
    thickness, alpha : ndarray of shape (rows, cols), float
        Clipped to [0, 1].
    convention : {'normal_gl', 'normal_dx', 'painted_lit_left'}
    bits : {8, 16}

    Returns
    -------
    ndarray of shape (rows, cols, 4), uint8 or uint16
    """
    check_field(field, name="field")
    rows_cols = (field.shape[0], field.shape[1])
    check_plane(thickness, name="thickness", shape=rows_cols)
    check_plane(alpha, name="alpha", shape=rows_cols)
    if bits not in (8, 16):
        raise ValueError(f"bits: expected 8 or 16, got {bits!r}")
    if convention not in CONVENTIONS:
        raise ValueError(
            f"convention: expected one of {', '.join(CONVENTIONS)}, got {convention!r}"
        )
    gl = gl_to_scene(field[..., 0], field[..., 1])
    n0, n1 = gl[..., 0], gl[..., 1]
    if convention == "normal_dx":
        n1 = -n1
    elif convention == "painted_lit_left":
        n0 = -n0
    top = 255 if bits == 8 else 65535
    unit = np.stack(
        [
            (np.clip(n0, -1.0, 1.0) + 1.0) / 2.0,
            (np.clip(n1, -1.0, 1.0) + 1.0) / 2.0,
            np.clip(thickness, 0.0, 1.0),
            np.clip(alpha, 0.0, 1.0),
        ],
        axis=-1,
    )
    return np.rint(unit * top).astype(np.uint8 if bits == 8 else np.uint16)


def shading_normals(field: np.ndarray, s: float = 1.0) -> np.ndarray:
    """Unit normals ``(sN0, sN1, sqrt(1 − s²|N|²))`` for local shading.

    Where ``s²|N|² > 1`` the root is clamped to 0 and the vector normalised.

    Parameters
    ----------
    field : ndarray of shape (..., 2), float
    s : float in (0, 1]

    Returns
    -------
    ndarray of shape (..., 3), float64
    """
    if not 0.0 < s <= 1.0:
        raise ValueError(f"s: expected a value in (0, 1], got {s!r}")
    scaled = s * np.asarray(field, dtype=np.float64)
    nz = np.sqrt(np.maximum(0.0, 1.0 - np.sum(scaled * scaled, axis=-1)))
    normal = np.concatenate([scaled, nz[..., None]], axis=-1)
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    return normal / np.where(length > 0.0, length, 1.0)
