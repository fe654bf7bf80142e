"""What the shaders read of a layer: float textures and uniform values, from the model.

Shape maps are uploaded raw (unit floats, no flip) and decoded in GLSL
(``lib/shape.glsl``), so the browser, which uploads PNGs as they are, runs the same code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

from server.scene.compose import rgb_plane
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.model import Layer
from server.scene.shapemap import ShapeField

PAINT_MODES = {"dark_light": 0, "albedo": 1, "color": 2}


@dataclass(frozen=True)
class LayerInputs:
    """A visible layer, ready to upload: RGBA float32 images and uniform values."""

    layer: Layer
    geometry: LayerGeometry
    images: dict[str, np.ndarray]
    uniforms: dict[str, Any]
    paint_mode: int
    #: (x, y, w, h): the canvas pixels the shape map can cover (covered_rect)
    covered: tuple[int, int, int, int]


def _rgba(rgb: np.ndarray) -> np.ndarray:
    """RGB with alpha 1, float32, filled in place (no float64 copy of the image)."""
    out = np.empty((*rgb.shape[:2], 4), dtype=np.float32)
    out[..., :3] = rgb
    out[..., 3] = 1.0
    return out


def _premultiplied(shape: ShapeField) -> np.ndarray:
    """``(α·N0, α·N1, α, α·T)`` as float32 (lib/shape.glsl: shapeTexel), filled in place
    (products of float32 samples are exact in float64: computing them in float32 rounds
    them as casting the float64 products would)."""
    out = np.empty((*shape.alpha.shape, 4), dtype=np.float32)
    np.multiply(shape.field, shape.alpha[..., None], out=out[..., :2], casting="same_kind")
    out[..., 2] = shape.alpha
    np.multiply(shape.thickness, shape.alpha, out=out[..., 3], casting="same_kind")
    return out


def _channel(layer: Layer, images: Mapping[str, np.ndarray], kind: str) -> np.ndarray | None:
    key = layer.channels.get(kind)  # type: ignore[call-overload]
    if key is None:
        return None
    if key not in images:
        raise ValueError(f"layer {layer.id!r}: {kind} image {key!r} is missing")
    return _rgba(rgb_plane(images[key], f"layer {layer.id!r} channel {kind!r}", for_render=True))


def layer_inputs(
    layer: Layer, images: Mapping[str, np.ndarray], width: int, height: int
) -> LayerInputs:
    """Decode-check a layer (through the scene's own validation) and gather its inputs."""
    # validates the shape and depth channels; float32 for uploads, sampled in float64
    geometry = layer_geometry(layer, images, for_render=True)
    # decoded once here, premultiplied (lib/shape.glsl: shapeTexel)
    uploads = {"shape": _premultiplied(geometry.shape)}
    if geometry.depth is not None:
        depth = np.zeros(geometry.depth.shape + (4,), dtype=np.float32)
        depth[..., 0] = geometry.depth
        uploads["depth"] = depth
    for kind in ("dark", "light", "albedo", "specular", "transparency"):
        channel = _channel(layer, images, kind)
        if channel is not None:
            uploads[kind] = channel
    mode = 0 if "dark" in uploads else (1 if "albedo" in uploads else 2)
    m = geometry.to_local
    cx, cy = geometry.centre
    uniforms = {
        "u_to_local_x": (float(m[0, 0]), float(m[0, 1]), float(m[0, 2])),
        "u_to_local_y": (float(m[1, 0]), float(m[1, 1]), float(m[1, 2])),
        "u_vectors_x": (float(geometry.vectors[0, 0]), float(geometry.vectors[0, 1])),
        "u_vectors_y": (float(geometry.vectors[1, 0]), float(geometry.vectors[1, 1])),
        "u_size_px": float(geometry.size_px),
        "u_has_depth": int(geometry.depth is not None),
        "u_z": float(layer.z),
        "u_tilt": (float(layer.tilt[0]), float(layer.tilt[1])),
        "u_centre": (float(cx), float(cy)),
    }
    covered = covered_rect(geometry, width, height)
    return LayerInputs(layer, geometry, uploads, uniforms, mode, covered)


def covered_rect(geometry: LayerGeometry, width: int, height: int) -> tuple[int, int, int, int]:
    """``(x, y, w, h)``: the canvas pixels a layer's shape map can cover: its image
    rectangle, one local pixel wider each way for the bilinear rim, mapped onto the canvas
    (``to_canvas``) and clipped to it. Passes whose output is read only where the layer
    covers draw there alone."""
    rows, cols = geometry.shape.shape
    u, v = np.meshgrid([-1.0, cols + 1.0], [-1.0, rows + 1.0])
    m = geometry.to_canvas
    xs = m[0, 0] * u + m[0, 1] * v + m[0, 2]
    ys = m[1, 0] * u + m[1, 1] * v + m[1, 2]
    x0, y0 = max(0, math.floor(xs.min())), max(0, math.floor(ys.min()))
    x1, y1 = min(width, math.ceil(xs.max())), min(height, math.ceil(ys.max()))
    return x0, y0, max(0, x1 - x0), max(0, y1 - y0)


def set_uniforms(program: moderngl.Program, values: Mapping[str, Any]) -> None:
    """Set every uniform the program kept (compilers drop unused ones: those are skipped,
    and trim arrays to the elements used: those get the first elements of the value)."""
    for name, value in values.items():
        if name in program:
            member = program[name]
            assert isinstance(member, moderngl.Uniform)
            if isinstance(value, list) and member.array_length < len(value):
                value = value[: member.array_length]
                if member.array_length == 1:
                    value = value[0]
            member.value = value


def padded(values: list[Any], length: int, fill: Any) -> list[Any]:
    """``values`` padded with ``fill`` to a uniform array's ``length``."""
    return list(values) + [fill] * (length - len(values))
