"""Multi-scale AO on the GPU against the numpy reference (server/scene/ao.py)."""

from __future__ import annotations

import numpy as np
import pytest

from server.render.frame import Frame
from server.render.relight import render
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
