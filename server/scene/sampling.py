"""Bilinear and mip-mapped sampling in scene coordinates (float64).

Scene coordinates are pixel units with pixel ``(row, col)`` centred at
``(col + 0.5, row + 0.5)`` (DESIGN.md §1), so an image of ``cols × rows`` spans
``[0, cols] × [0, rows]``. These functions mirror what the GPU's ``texture()``
does with LINEAR filtering, so the GLSL path can be checked against them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Wrap = Literal["clamp", "mirror"]


def _corners(
    shape: tuple[int, int], x: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rows, cols = shape
    u = np.asarray(x, dtype=np.float64) - 0.5
    v = np.asarray(y, dtype=np.float64) - 0.5
    j0 = np.floor(u)
    i0 = np.floor(v)
    fx = u - j0
    fy = v - i0
    j0 = j0.astype(np.int64)
    i0 = i0.astype(np.int64)
    ja = np.clip(j0, 0, cols - 1)
    jb = np.clip(j0 + 1, 0, cols - 1)
    ia = np.clip(i0, 0, rows - 1)
    ib = np.clip(i0 + 1, 0, rows - 1)
    return ia, ib, ja, jb, fx, fy


def _weights(fx: np.ndarray, fy: np.ndarray, extra_dims: int) -> list[np.ndarray]:
    w = [(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]
    return [wk.reshape(wk.shape + (1,) * extra_dims) for wk in w]


def bilinear(
    image: np.ndarray, x: np.ndarray, y: np.ndarray, *, zero_outside: bool = False
) -> np.ndarray:
    """Sample ``image`` bilinearly at scene points ``(x, y)``.

    Parameters
    ----------
    image : ndarray of shape (rows, cols) or (rows, cols, ch)
    x, y : ndarray of equal shape S
        Scene coordinates in pixels.
    zero_outside : bool
        If true the image is surrounded by zeros (a full-alpha image then crosses
        0.5 exactly on its border); otherwise edges are clamped.

    Returns
    -------
    ndarray of shape S or S + (ch,), float64

    Examples
    --------
    >>> img = np.array([[0.0, 1.0]])
    >>> bilinear(img, np.array([1.0]), np.array([0.5])).tolist()
    [0.5]
    """
    if zero_outside:
        pad = [(1, 1), (1, 1)] + [(0, 0)] * (image.ndim - 2)
        image = np.pad(image, pad)
        x = np.asarray(x) + 1.0
        y = np.asarray(y) + 1.0
    ia, ib, ja, jb, fx, fy = _corners(image.shape[:2], x, y)
    w = _weights(fx, fy, image.ndim - 2)
    return w[0] * image[ia, ja] + w[1] * image[ia, jb] + w[2] * image[ib, ja] + w[3] * image[ib, jb]


def masked_bilinear(
    image: np.ndarray, mask: np.ndarray, x: np.ndarray, y: np.ndarray
) -> np.ndarray:
    """Bilinear sample of ``image`` using only texels weighted by ``mask``.

    ``Σ w·m·image / Σ w·m`` (normalised convolution): values outside a layer's domain
    (whatever a painter left there) never leak into samples near its edge; where
    all four weights vanish the result is 0.

    Parameters
    ----------
    image : ndarray of shape (rows, cols) or (rows, cols, ch)
    mask : ndarray of shape (rows, cols), non-negative
    x, y : ndarray of equal shape S
    """
    ia, ib, ja, jb, fx, fy = _corners(image.shape[:2], x, y)
    w = [
        wk * mask[i, j]
        for wk, i, j in zip(_weights(fx, fy, 0), (ia, ia, ib, ib), (ja, jb, ja, jb), strict=True)
    ]
    total = w[0] + w[1] + w[2] + w[3]
    safe = np.where(total > 0.0, total, 1.0)
    extra = image.ndim - 2
    w = [(wk / safe).reshape(wk.shape + (1,) * extra) for wk in w]
    return w[0] * image[ia, ja] + w[1] * image[ia, jb] + w[2] * image[ib, ja] + w[3] * image[ib, jb]


def mip_pyramid(image: np.ndarray) -> list[np.ndarray]:
    """Box-filtered mip chain of ``image`` (level 0 first, down to 1×1).

    Odd sizes repeat their last row or column before halving. A float32 image keeps its
    type (level 0 is not copied); anything else is float64.
    """
    dtype = np.float32 if image.dtype == np.float32 else np.float64
    levels: list[np.ndarray] = [np.asarray(image, dtype=dtype)]
    while max(levels[-1].shape[:2]) > 1:
        level = levels[-1]
        if level.shape[0] % 2:
            level = np.concatenate([level, level[-1:]], axis=0)
        if level.shape[1] % 2:
            level = np.concatenate([level, level[:, -1:]], axis=1)
        if level.shape[0] == 1:
            level = np.concatenate([level, level], axis=0)
        if level.shape[1] == 1:
            level = np.concatenate([level, level], axis=1)
        levels.append(
            0.25 * (level[::2, ::2] + level[1::2, ::2] + level[::2, 1::2] + level[1::2, 1::2])
        )
    return levels


def wrap_uv(uv: np.ndarray, wrap: Wrap) -> np.ndarray:
    """Apply ``clamp`` or true mirrored-repeat wrapping to texture coordinates."""
    if wrap == "clamp":
        return np.clip(uv, 0.0, 1.0)
    period = np.mod(uv, 2.0)
    return 1.0 - np.abs(period - 1.0)


def sample_lod(
    pyramid: list[np.ndarray],
    u: np.ndarray,
    v: np.ndarray,
    lod: np.ndarray | float,
    wrap: Wrap = "clamp",
) -> np.ndarray:
    """Trilinear sample of a mip chain at texture coordinates ``(u, v)`` in [0, 1].

    ``lod`` is the mip level (0 = full resolution), clamped to the chain.
    """
    u = wrap_uv(np.asarray(u, dtype=np.float64), wrap)
    v = wrap_uv(np.asarray(v, dtype=np.float64), wrap)
    lod = np.clip(
        np.broadcast_to(np.asarray(lod, dtype=np.float64), u.shape), 0.0, len(pyramid) - 1
    )
    low = np.floor(lod).astype(np.int64)
    frac = lod - low
    out = np.zeros(u.shape + pyramid[0].shape[2:])
    extra = pyramid[0].ndim - 2
    for level in np.unique(
        np.concatenate([low.ravel(), np.minimum(low + 1, len(pyramid) - 1).ravel()])
    ):
        img = pyramid[level]
        weight = np.where(low == level, 1.0 - frac, 0.0) + np.where(
            np.minimum(low + 1, len(pyramid) - 1) == level, frac, 0.0
        )
        if not np.any(weight):
            continue
        rows, cols = img.shape[:2]
        sample = bilinear(img, u * cols, v * rows)
        out += weight.reshape(weight.shape + (1,) * extra) * sample
    return out
