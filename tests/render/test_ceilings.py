"""The visibility march's tile ceilings, drawn on the GPU (passes.ceiling_tiles:
ceilings.frag, ceilings_top.frag), against the numpy readback they replace, and the march
they bound against the plain march (issue 15)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import moderngl
import numpy as np
import pytest

from server.render.frame import Frame
from server.render.passes import TILE_PX, ceiling_tiles
from server.render.uniforms import LayerInputs, layer_inputs
from server.scene.model import Document
from tests.render.test_frame import _marched_demo, heights_atlas, marched_visibility

pytestmark = pytest.mark.gl


def numpy_ceilings(
    layers: Sequence[LayerInputs],
    lights: int,
    atlas: np.ndarray,
    width: int,
    height: int,
    step: float,
) -> np.ndarray:
    """The oracle: per light and tile the highest top (base + F0 + the tilt's reach over a
    pixel) of every casting layer's texels within ``ceil(step) + 1`` px of the tile, + 1e-3;
    -1e30 where none is (rows of light i from i · tiles_y), in float64."""
    tiles_x, tiles_y = -(-width // TILE_PX), -(-height // TILE_PX)
    reach = math.ceil(step) + 1
    x, y = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    out = np.full((lights * tiles_y, tiles_x), -1e30)
    for row in range(lights):
        tops = np.full((height, width), -np.inf)
        for index, inputs in enumerate(layers):
            if not inputs.layer.material.casts_shadows:
                continue
            texels = atlas[row * height : (row + 1) * height, index * width : (index + 1) * width]
            tx, ty = inputs.uniforms["u_tilt"]
            cx, cy = inputs.uniforms["u_centre"]
            base = inputs.uniforms["u_z"] + tx * (x - cx) + ty * (y - cy)
            top = base + texels[..., 0] + (abs(tx) + abs(ty))
            tops = np.maximum(tops, np.where(texels[..., 3] > 0.5, top, -np.inf))
        for ty_ in range(tiles_y):
            for tx_ in range(tiles_x):
                window = tops[
                    max(ty_ * TILE_PX - reach, 0) : (ty_ + 1) * TILE_PX + reach,
                    max(tx_ * TILE_PX - reach, 0) : (tx_ + 1) * TILE_PX + reach,
                ]
                best = window.max()
                if best > -np.inf:
                    out[row * tiles_y + ty_, tx_] = best + 1e-3
    return out


def _tilted_demo() -> tuple[Document, dict[str, np.ndarray]]:
    """_marched_demo with its ring tilted (so that the tilt's reach counts) and its ground
    casting nothing (so that some tiles have no solid near)."""
    document, images = _marched_demo()
    layers = list(document.layers)
    ground = layers[0].material.model_copy(update={"casts_shadows": False})
    layers[0] = layers[0].model_copy(update={"material": ground})
    layers[1] = layers[1].model_copy(update={"tilt": (0.35, -0.2)})
    return document.model_copy(update={"layers": layers}), images


@pytest.mark.parametrize("step", [1.0, 2.5])
def test_the_gpu_tile_ceilings_are_the_readbacks(gl_frame: Frame, step: float) -> None:
    """ceilings.frag's tiles are the numpy oracle's within float32 rounding, on the demo
    with a tilted ring under two lights, at two march steps (reach 2 and 4 px), and
    ceilings_top.frag's texel is each light's highest tile. Measured: at most 3e-6 apart,
    tops up to 24. Dropping the reach past the tile, or the tilt's, fails it."""
    document, images = _tilted_demo()
    width, height = document.canvas.width, document.canvas.height
    inputs = [layer_inputs(layer, images, width, height) for layer in document.layers]
    atlas = heights_atlas(gl_frame, document, images)
    lights = len(document.lights)
    expected = numpy_ceilings(inputs, lights, atlas, width, height, step)
    heights = gl_frame.upload(atlas)
    tiles, tops, owned = ceiling_tiles(
        gl_frame, inputs, document.lights, heights, width, height, step
    )
    try:
        got = gl_frame.read_target(owned[1])[..., 0].astype(np.float64)
        highest = gl_frame.read_target(owned[3])[:, 0, 0].astype(np.float64)
    finally:
        gl_frame.release(heights, *owned)
    assert got.shape == expected.shape
    near = expected > -1e29
    assert near.mean() > 0.5 and (~near).any()  # solids near most tiles, and tiles with none
    assert np.array_equal(got <= -1e29, ~near)
    assert np.abs(got - expected)[near].max() <= 1e-4 * max(1.0, np.abs(expected[near]).max())
    per_light = expected.reshape(lights, -1).max(axis=1)
    assert np.allclose(highest, per_light, rtol=1e-6, atol=1e-4)


class _Unbounded(Frame):
    """A frame whose tile ceilings are all 1e30: the march skips nothing and never stops
    early (the plain march)."""

    def __init__(self, frame: Frame) -> None:
        self.__dict__.update(frame.__dict__)

    def draw(
        self,
        name: str,
        fbo: moderngl.Framebuffer,
        rect: tuple[int, int, int, int],
        uniforms: Mapping[str, Any],
        textures: Mapping[str, moderngl.Texture],
    ) -> None:
        if name in ("ceilings", "ceilings_top"):
            self.clear(fbo, (1e30, 0.0, 0.0, 1.0), rect)
            return
        super().draw(name, fbo, rect, uniforms, textures)


@pytest.mark.parametrize("filtered", [False, True])
def test_the_march_bounded_by_the_ceilings_is_the_plain_march(
    gl_frame: Frame, filtered: bool
) -> None:
    """The tiles only skip pieces that cannot block a ray, and the march stops only above
    every solid: the visibility is the plain march's to the bit (the tilted demo, two
    marched soft lights, every layer casting), on both marches. Ceilings 2 px too low fail
    it."""
    document, images = _tilted_demo()
    bounded = marched_visibility(gl_frame, document, images, filtered=filtered)
    plain = marched_visibility(_Unbounded(gl_frame), document, images, filtered=filtered)
    assert ((plain > 0.0) & (plain < 1.0)).mean() > 0.02  # penumbrae to compare
    assert np.array_equal(bounded, plain)
