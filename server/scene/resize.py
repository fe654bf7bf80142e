"""Rendering a document at another resolution: scale every length in it.

A document's lengths are canvas pixels (DESIGN.md §1). Scaling the canvas by ``k`` and
every length with it (layer positions and scales, base depths, light positions and radii,
material distances in pixels) gives the same scene, seen with ``k`` times as many pixels;
heights follow by themselves, because they are integrated in canvas pixels. Slopes (tilt,
the field), angles, fractions (``ao_radius``) and ray steps (a sampling density, in pixels
of the canvas rendered) stay as they are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from server.scene.model import Canvas, DirectionalLight, Document, Layer, Light


def _light(light: Light, k: float) -> Light:
    if isinstance(light, DirectionalLight):
        return light
    x, y, z = light.position
    return light.model_copy(
        update={"position": (x * k, y * k, z * k), "radius_px": light.radius_px * k}
    )


def _layer(layer: Layer, k: float, rows: int, cols: int) -> Layer:
    """The layer on a canvas scaled by ``k``: P = t + c + R·s·F·(u − c) becomes k·P, so
    the scale becomes k·s and the offset k·t + (k − 1)·c, with c the image centre."""
    placement = layer.placement
    material = layer.material.model_copy(
        update={
            "refraction_gap_px": layer.material.refraction_gap_px * k,
            "env_distance_px": layer.material.env_distance_px * k,
        }
    )
    moved = placement.model_copy(
        update={
            "x": placement.x * k + (k - 1.0) * cols / 2.0,
            "y": placement.y * k + (k - 1.0) * rows / 2.0,
            "scale": placement.scale * k,
        }
    )
    return layer.model_copy(update={"placement": moved, "z": layer.z * k, "material": material})


def scale_lights(lights: list[Light], k: float) -> list[Light]:
    """Lights for a canvas scaled by ``k`` (directional lights do not change)."""
    return [_light(light, k) for light in lights]


def resized(
    document: Document,
    images: Mapping[str, np.ndarray],
    lights: Sequence[Light] | None,
    size: tuple[int, int],
) -> tuple[Document, list[Light] | None]:
    """``document`` (and replacement ``lights``) for a ``(width, height)`` canvas."""
    sizes = {
        layer.channels["shape"]: tuple(images[layer.channels["shape"]].shape[:2])
        for layer in document.layers
        if layer.channels["shape"] in images
    }
    scaled = scale_document(document, size[0], size[1], sizes=sizes)
    k = size[0] / document.canvas.width
    return scaled, None if lights is None else scale_lights(list(lights), k)


def scale_document(
    document: Document, width: int, height: int | None = None, *, sizes: dict[str, tuple[int, int]]
) -> Document:
    """The same document on a ``width × height`` canvas (height: keep the aspect ratio).

    Parameters
    ----------
    document : Document
    width, height : int
        The new canvas size in pixels. The scale factor is ``width / canvas.width``; a
        different ``height`` only changes how much of the scene is seen vertically.
    sizes : dict of str to (rows, cols)
        The size of each layer's shape image (placements are about the layer centre).

    Raises
    ------
    ValueError
        If the size is not positive or a layer's shape size is missing.
    """
    if width < 1 or (height is not None and height < 1):
        raise ValueError(f"width, height: expected a positive size, got {width}×{height}")
    k = width / document.canvas.width
    new_height = height if height is not None else max(1, round(document.canvas.height * k))
    layers = []
    for layer in document.layers:
        key = layer.channels["shape"]
        if key not in sizes:
            raise ValueError(f"sizes: the shape size of layer {layer.id!r} ({key!r}) is missing")
        rows, cols = sizes[key]
        layers.append(_layer(layer, k, rows, cols))
    return document.model_copy(
        update={
            "canvas": Canvas(width=width, height=new_height),
            "lights": [_light(light, k) for light in document.lights],
            "layers": layers,
        }
    )
