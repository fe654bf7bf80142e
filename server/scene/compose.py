"""Compositing in per-pixel depth order (DESIGN.md §4), premultiplied alpha.

Layer ``ℓ`` at pixel ``p`` contributes
``CI = α·FI + (1 − α)·(f·EI(R) + (1 − f)·BI(T))`` over its coverage, where ``BI`` is
everything composited behind it so far, sampled at the refracted position ``T(p)``.

Order: compositing runs in ``L`` steps; at step ``k`` each pixel composites its
``k``-th layer from the back (``order[k]``), and refraction samples the buffer as it
stood after step ``k − 1``. In list order that is exactly "every layer behind this
one"; in depth order it is the per-pixel generalisation the GPU path can also run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from server.scene._validate import check_image, render_dtype, to_unit
from server.scene.model import Document
from server.scene.sampling import bilinear, mip_pyramid, sample_lod


@dataclass(frozen=True)
class LayerPaint:
    """What one layer puts on its covered pixels (flat arrays over its ``support``)."""

    support: np.ndarray
    coverage: np.ndarray
    color: np.ndarray
    opacity: np.ndarray
    fresnel: np.ndarray
    reflected: np.ndarray
    refracted_x: np.ndarray
    refracted_y: np.ndarray
    blur_lod: np.ndarray


def rgb_plane(image: np.ndarray, name: str, *, for_render: bool = False) -> np.ndarray:
    """Any grey/RGB/RGBA image as float64 RGB in [0, 1] (alpha dropped, never converted).

    ``for_render``: an integer image in float32 (``render_dtype``: the renderers sample it
    in float64, and a whole upload in float64 is 8 bytes a sample).
    """
    check_image(image, name=name, channels=(1, 2, 3, 4), allow_gray=True)
    dtype = render_dtype(image) if for_render else np.float64
    if image.ndim == 2:
        return np.repeat(to_unit(image, dtype)[..., None], 3, axis=2)
    if image.shape[2] < 3:
        return np.repeat(to_unit(image[..., :1], dtype), 3, axis=2)
    return to_unit(image[..., :3], dtype)


def stretched(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resample an image (rows, cols, ch) bilinearly so that it spans the canvas."""
    rows, cols = image.shape[:2]
    x, y = np.meshgrid(
        (np.arange(width) + 0.5) * cols / width, (np.arange(height) + 0.5) * rows / height
    )
    return bilinear(image, x, y)


def background_plane(
    document: Document, images: Mapping[str, np.ndarray], *, for_render: bool = False
) -> np.ndarray:
    """The premultiplied RGBA background over the canvas, shape (rows, cols, 4), float64
    (``for_render``: the image is read in float32 first, as :func:`rgb_plane`)."""
    width, height = document.canvas.width, document.canvas.height
    key = document.background.image
    if key is None:
        color = np.array(document.background.color)
        rgba = np.broadcast_to(color, (height, width, 4)).copy()
    else:
        if key not in images:
            raise ValueError(f"background: image {key!r} is missing")
        check_image(images[key], name="background image", channels=(1, 2, 3, 4), allow_gray=True)
        image = images[key]
        if image.ndim == 3 and image.shape[2] == 4:
            dtype = render_dtype(image) if for_render else np.float64
            rgba = stretched(to_unit(image, dtype), width, height)
        else:
            rgb = rgb_plane(images[key], "background image", for_render=for_render)
            rgba = np.concatenate(
                [stretched(rgb, width, height), np.ones((height, width, 1))], axis=2
            )
    rgba[..., :3] *= rgba[..., 3:4]
    return rgba


def environment_pyramid(
    document: Document, images: Mapping[str, np.ndarray], *, for_render: bool = False
) -> list[np.ndarray]:
    """Mip chain of the environment image EI (a single texel for a plain colour);
    ``for_render``: float32 levels for an integer image (:func:`rgb_plane`)."""
    key = document.environment.image
    if key is None:
        return [np.array(document.environment.color, dtype=np.float64).reshape(1, 1, 3)]
    if key not in images:
        raise ValueError(f"environment: image {key!r} is missing")
    return mip_pyramid(rgb_plane(images[key], "environment image", for_render=for_render))


def depth_order(keys: Sequence[np.ndarray]) -> np.ndarray:
    """Per-pixel back-to-front order of layers by depth; ties keep list order.

    Parameters
    ----------
    keys : sequence of L arrays of shape (rows, cols)
        Each layer's front-surface depth ``z_b + F0`` (its base plane where absent).

    Returns
    -------
    int ndarray of shape (L, rows, cols)
    """
    return np.argsort(np.stack(keys), axis=0, kind="stable")


def composite(
    background: np.ndarray, paints: Sequence[LayerPaint], order: np.ndarray
) -> np.ndarray:
    """Composite layers over ``background`` (premultiplied RGBA) in ``order``.

    Parameters
    ----------
    background : ndarray of shape (rows, cols, 4)
    paints : sequence of LayerPaint, one per layer
    order : int ndarray of shape (L, rows, cols)

    Returns
    -------
    ndarray of shape (rows, cols, 4), premultiplied
    """
    buffer = background.copy()
    rows, cols = background.shape[:2]
    for step in order:
        behind = buffer.copy()
        pyramid: list[np.ndarray] | None = None
        for index, paint in enumerate(paints):
            here = (step == index)[paint.support]
            if not np.any(here):
                continue
            transmits = paint.opacity[here] < 1.0
            seen = np.zeros((int(here.sum()), 4))
            if np.any(transmits):
                if pyramid is None:
                    pyramid = mip_pyramid(behind)
                u = paint.refracted_x[here][transmits] / cols
                v = paint.refracted_y[here][transmits] / rows
                seen[transmits] = sample_lod(pyramid, u, v, paint.blur_lod[here][transmits])
            result = _layer_colour(paint, here, seen)
            cov = paint.coverage[here][:, None]
            target = np.nonzero(paint.support)
            ii, jj = target[0][here], target[1][here]
            buffer[ii, jj] = cov * result + (1.0 - cov) * behind[ii, jj]
    return buffer


def _layer_colour(paint: LayerPaint, here: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """``α·(FI, 1) + (1 − α)·(f·(EI, 1) + (1 − f)·BI(T))``, premultiplied."""
    alpha = paint.opacity[here][:, None]
    f = paint.fresnel[here][:, None]
    fi = np.concatenate([paint.color[here], np.ones((alpha.shape[0], 1))], axis=1)
    ei = np.concatenate([paint.reflected[here], np.ones((alpha.shape[0], 1))], axis=1)
    return alpha * fi + (1.0 - alpha) * (f * ei + (1.0 - f) * seen)


def unpremultiply(rgba: np.ndarray) -> np.ndarray:
    """Premultiplied RGBA → straight RGBA (colour 0 where alpha is 0)."""
    alpha = rgba[..., 3:4]
    rgb = np.where(alpha > 0.0, rgba[..., :3] / np.where(alpha > 0.0, alpha, 1.0), 0.0)
    return np.concatenate([np.clip(rgb, 0.0, 1.0), np.clip(alpha, 0.0, 1.0)], axis=-1)
