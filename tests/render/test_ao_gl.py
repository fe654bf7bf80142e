"""AO on the GPU against the numpy reference (server/scene/ao.py): the multi-scale AO, and
the horizon AO's variants."""

from __future__ import annotations

import numpy as np
import pytest

from server.render.frame import Frame
from server.render.passes import ao_pass
from server.render.relight import render
from server.render.uniforms import layer_inputs
from server.scene.fields import constant_shape, dome_shape
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Material,
    Placement,
    RenderSettings,
)
from server.scene.render import render_document
from tests.scene.scenes import shrink

pytestmark = pytest.mark.gl


def test_multiscale_ao_matches_the_reference(gl_frame: Frame) -> None:
    """Ground, a dome and a raised tilted board (its own envelope above the ground): the
    GPU's AO equals the reference's within float32 noise; the ground next to the dome is
    darkened and the dome is not (away from its anti-aliased rim)."""
    images = {
        "flat": constant_shape(80, 80, (0.0, 0.0), thickness=0.0),
        "dome": dome_shape(40, 40, 16.0),
        "board": constant_shape(24, 24, (0.0, 0.0), thickness=0.1),
    }
    document = Document(
        id="ms",
        canvas=Canvas(width=80, height=80),
        lights=[DirectionalLight(direction=(0.4, 0.3, 0.8))],
        render=RenderSettings(ao="multiscale", ao_radius=0.12, shadows=False),
        layers=[
            Layer(id="ground", channels={"shape": "flat"}),
            Layer(id="dome", channels={"shape": "dome"}, placement=Placement(x=-12.0, y=-12.0)),
            Layer(
                id="board",
                channels={"shape": "board"},
                placement=Placement(x=22.0, y=20.0),
                z=6.0,
                tilt=(0.2, 0.0),
                material=Material(casts_shadows=True),
            ),
        ],
    )
    reference = render_document(document, images)
    # the walk's heights, as the reference's: what is compared is the AO pass itself
    gl = render(gl_frame, document, images, passes=True, heights="walk")
    assert gl.passes is not None
    for layer, ao in enumerate(reference.ao):
        np.testing.assert_allclose(gl.passes.ao[layer], ao, atol=2e-3, err_msg=str(layer))
    ground = reference.ao[0]
    assert ground.min() < 0.9 and ground.max() == 1.0
    inner = shrink(reference.heights[0][1].domain, 2)  # the rim's fringe sits at F0 = 0
    assert reference.ao[1][inner].min() > 0.95


def _ao_three_ways(
    frame: Frame, document: Document, images: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The horizon AO pass alone on the walk's heights of ``document`` (its layers side by
    side), read back: with texel fetches, ``filtered`` (every level's frames) and with the
    ``gradient`` too (the reduced levels')."""
    drawn = render(frame, document, images, passes=True, heights="walk")
    assert drawn.passes is not None
    width, height = document.canvas.width, document.canvas.height
    layers = [layer_inputs(layer, images, width, height) for layer in document.layers]
    heights = frame.upload(np.concatenate(list(drawn.passes.heights[0]), axis=1))
    prepared = frame.upload(np.concatenate(list(drawn.passes.prepared), axis=1))
    textures, fbo = frame.target(len(layers) * width, height)
    try:
        out = []
        for filtered, gradient in ((False, False), (True, False), (True, True)):
            ao_pass(
                frame, document, layers, heights, prepared, fbo, width, height,
                filtered=filtered, gradient=gradient,
            )  # fmt: skip
            out.append(frame.read_target(fbo)[..., 0])
        return out[0], out[1], out[2]
    finally:
        frame.release(heights, prepared, *textures, fbo)


@pytest.mark.parametrize("casters", [1, 2, 3])
def test_the_horizon_ao_variants_agree(gl_frame: Frame, casters: int) -> None:
    """Where one layer casts or two, the AO takes a variant with the bands' union written
    out (ao_one, ao_two; three take the generic pass): the numpy reference's AO within 1e-4
    (measured 2.6e-6, as the generic pass's). The frames' variants (ao_filtered*) read light
    0's heights premultiplied and filtered by the GPU, one fetch a sample: within 1e-5 of the
    texel-fetch pass (llvmpipe filters in float; measured 6e-7). The reduced levels'
    (ao_gradient*) also take the receiver's slope along each direction from its gradient
    (4 samples a pixel, not 2 a direction): within 0.012 of the texel-fetch pass 2 px inside
    each domain (the dome's curvature: measured 0.011), 0.1 at its rim, and 1e-3 on
    average."""
    images = {"flat": constant_shape(64, 64, (0.0, 0.0), thickness=0.0)}
    images["dome"] = dome_shape(30, 30, 12.0)
    images["bump"] = dome_shape(20, 20, 8.0)
    document = Document(
        id="ao",
        canvas=Canvas(width=64, height=64),
        lights=[DirectionalLight(direction=(0.4, 0.3, 0.8))],
        render=RenderSettings(ao="horizon", ao_radius=0.15, shadows=False),
        layers=[
            Layer(
                id="ground",
                channels={"shape": "flat"},
                material=Material(casts_shadows=casters >= 2),
            ),
            Layer(id="dome", channels={"shape": "dome"}, placement=Placement(x=9.0, y=13.0)),
            Layer(
                id="bump",
                channels={"shape": "bump"},
                placement=Placement(x=36.0, y=30.0),
                z=3.0,
                material=Material(casts_shadows=casters == 3),
            ),
        ],
    )
    reference = render_document(document, images)
    exact, filtered, gradient = _ao_three_ways(gl_frame, document, images)
    for layer, ao in enumerate(reference.ao):
        np.testing.assert_allclose(exact[:, layer * 64 : (layer + 1) * 64], ao, atol=1e-4)
    assert reference.ao[0].min() < 0.9  # the ground next to the dome is occluded
    np.testing.assert_allclose(filtered, exact, atol=1e-5)
    delta = np.abs(gradient - exact)
    assert delta.mean() <= 1e-3 and delta.max() <= 0.1
    for layer, heights in enumerate(reference.heights[0]):
        inner = shrink(heights.domain, 2)
        assert delta[:, layer * 64 : (layer + 1) * 64][inner].max() <= 0.012, layer
