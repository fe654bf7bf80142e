"""Whole-document rendering: placement, local layering, reflection, blur, errors (DESIGN.md §4–5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from server.scene.fields import constant_shape, dome_shape
from server.scene.model import (
    Background,
    Canvas,
    DirectionalLight,
    Document,
    Environment,
    Layer,
    Material,
    Placement,
    RenderSettings,
)
from server.scene.render import render_document
from tests.scene.scenes import flat_images, ground_layer


def _rotated_dome_on_ground(rotation_deg: float) -> tuple[Document, dict[str, np.ndarray]]:
    images = flat_images(96)
    images["dome"] = dome_shape(40, 40, 18.0)
    dome = Layer(
        id="dome",
        channels={"shape": "dome"},
        placement=Placement(x=28.0, y=28.0, rotation_deg=rotation_deg),
    )
    light = DirectionalLight(
        direction=(-math.cos(math.radians(25)), 0.0, math.sin(math.radians(25)))
    )
    document = Document(
        id="rot",
        canvas=Canvas(width=96, height=96),
        lights=[light],
        render=RenderSettings(ao="off"),
        layers=[ground_layer(), dome],
    )
    return document, images


@pytest.mark.parametrize("rotation", [0.0, 90.0, 180.0])
def test_rotated_dome_casts_its_shadow_away_from_the_light(rotation: float) -> None:
    """Light from the left at 25°: the ground is shadowed right of the dome, never left of it."""
    document, images = _rotated_dome_on_ground(rotation)
    ground = render_document(document, images).visibility[0][0]
    row = ground[48]
    assert row[66:72].min() == 0.0  # right of the rim (x = 66): the shadow
    assert row[:29].min() == 1.0  # left of the rim (x = 30): lit


def test_rotated_dome_renders_like_the_unrotated_one() -> None:
    """A symmetric dome turned by 90° gives the same picture (its field turned with it)."""
    a = render_document(*_rotated_dome_on_ground(0.0)).rgba
    b = render_document(*_rotated_dome_on_ground(90.0)).rgba
    assert np.abs(a - b).max() < 0.02


def _crossing_planes() -> tuple[Document, dict[str, np.ndarray]]:
    images = {
        "flat": constant_shape(32, 64, (0.0, 0.0), thickness=0.0),
        "red": np.array([[[255, 0, 0]]], dtype=np.uint8),
        "blue": np.array([[[0, 0, 255]]], dtype=np.uint8),
    }
    white = Material(shadow_tint=(1.0, 1.0, 1.0))
    document = Document(
        id="cross",
        canvas=Canvas(width=64, height=32),
        ambient=1.0,
        render=RenderSettings(shadows=False, ao="off", reflection=False),
        layers=[
            Layer(
                id="a", channels={"shape": "flat", "albedo": "red"}, tilt=(0.5, 0.0), material=white
            ),
            Layer(
                id="b",
                channels={"shape": "flat", "albedo": "blue"},
                tilt=(-0.5, 0.0),
                material=white,
            ),
        ],
    )
    return document, images


def test_crossing_tilted_layers_swap_order_where_their_depths_cross() -> None:
    """Local layering: the layer rising to the right is in front on the right, the other on the left."""
    document, images = _crossing_planes()
    result = render_document(document, images)
    assert_allclose(result.rgba[16, 40:], np.broadcast_to([1.0, 0.0, 0.0, 1.0], (24, 4)))
    assert_allclose(result.rgba[16, :24], np.broadcast_to([0.0, 0.0, 1.0, 1.0], (24, 4)))
    assert_array_equal(result.order[-1, 16, 40:], 0)
    assert_array_equal(result.order[-1, 16, :24], 1)


def test_list_order_ignores_depth_when_asked() -> None:
    """layer_order = list keeps the user's order everywhere."""
    document, images = _crossing_planes()
    document = document.model_copy(
        update={"render": document.render.model_copy(update={"layer_order": "list"})}
    )
    rgba = render_document(document, images).rgba
    assert_allclose(rgba[16, :, 2], 1.0)


def _mirror_document(reflection: str, gloss: float = 0.0) -> tuple[Document, dict[str, np.ndarray]]:
    env = np.zeros((32, 32, 3), dtype=np.uint8)
    env[:16] = (255, 255, 255)
    images = {"dome": dome_shape(48, 48, 22.0), "env": env}
    mirror = Material(
        opacity=0.0, reflection=reflection, fresnel_bias=1.0, env_slide=0.0, gloss=gloss
    )
    document = Document(
        id="mirror",
        canvas=Canvas(width=48, height=48),
        environment=Environment(image="env"),
        background=Background(color=(0.5, 0.5, 0.5, 1.0)),
        render=RenderSettings(shadows=False, ao="off", refraction=False),
        layers=[Layer(id="m", channels={"shape": "dome"}, material=mirror)],
    )
    return document, images


@pytest.mark.parametrize("mode", ["field", "plane"])
def test_a_mirror_reflects_the_sky_on_its_upper_half(mode: str) -> None:
    """With f = 1 the dome shows the environment: its upward-facing half reflects the white top."""
    rgba = render_document(*_mirror_document(mode)).rgba
    assert rgba[8, 24, :3].min() > 0.99  # faces up: the white half
    assert rgba[40, 24, :3].max() < 0.01  # faces down: the black half


def test_gloss_blurs_the_reflection() -> None:
    """A higher gloss mip level softens the reflected edge."""
    sharp = render_document(*_mirror_document("field", 0.0)).rgba[:, 24, 0]
    blurred = render_document(*_mirror_document("field", 3.0)).rgba[:, 24, 0]
    assert np.abs(np.diff(blurred[6:42])).max() < 0.6 * np.abs(np.diff(sharp[6:42])).max()


def test_transparent_background_gives_alpha() -> None:
    """Outside every layer a transparent background stays transparent; the dome is opaque."""
    images = {"dome": dome_shape(32, 32, 12.0)}
    document = Document(
        id="alpha",
        canvas=Canvas(width=32, height=32),
        background=Background(color=(0.0, 0.0, 0.0, 0.0)),
        layers=[Layer(id="d", channels={"shape": "dome"})],
    )
    rgba = render_document(document, images).rgba
    assert rgba[0, 0, 3] == 0.0 and rgba[16, 16, 3] == 1.0


def test_no_lights_renders_with_ambient_only() -> None:
    """A document without lights still renders: w = ambient · AO."""
    images = flat_images(16)
    document = Document(
        id="dark",
        canvas=Canvas(width=16, height=16),
        ambient=0.0,
        render=RenderSettings(ao="off"),
        layers=[ground_layer()],
    )
    result = render_document(document, images)
    assert_allclose(result.rgba[..., :3], np.broadcast_to([0.1, 0.2, 0.4], (16, 16, 3)), atol=1e-12)


def test_missing_image_names_layer_and_channel() -> None:
    """A channel key with no image is a ValueError naming the layer and the channel."""
    document = Document(
        id="x",
        canvas=Canvas(width=8, height=8),
        layers=[Layer(id="hero", channels={"shape": "s", "albedo": "nowhere"})],
    )
    with pytest.raises(ValueError, match="layer 'hero': shape image 's' is missing"):
        render_document(document, {})
    with pytest.raises(ValueError, match="layer 'hero': albedo image 'nowhere' is missing"):
        render_document(document, {"s": dome_shape(8, 8, 3.0)})


def test_malformed_channel_names_layer_and_channel() -> None:
    """A shape image with NaNs is refused, naming where it came from."""
    document = Document(
        id="x", canvas=Canvas(width=8, height=8), layers=[Layer(id="hero", channels={"shape": "s"})]
    )
    with pytest.raises(ValueError, match="layer 'hero' channel 'shape': rgba: contains NaN"):
        render_document(document, {"s": np.full((8, 8, 4), np.nan)})


def test_render_leaves_its_inputs_unchanged() -> None:
    """Rendering never mutates the image table."""
    document, images = _rotated_dome_on_ground(90.0)
    before = {k: v.copy() for k, v in images.items()}
    render_document(document, images)
    for key, value in images.items():
        assert_array_equal(value, before[key])


def test_scaled_document_is_the_same_scene_with_more_pixels() -> None:
    """Scaling a document by 2 doubles its heights and renders the same picture, finer."""
    from server.scene.resize import scale_document

    document, images = _rotated_dome_on_ground(30.0)
    sizes = {key: image.shape[:2] for key, image in images.items()}
    big = scale_document(document, 192, sizes=sizes)
    assert (big.canvas.width, big.canvas.height) == (192, 192)
    small_result = render_document(document, images)
    big_result = render_document(big, images)
    f0_small = small_result.heights[0][1].f0
    f0_big = big_result.heights[0][1].f0
    assert abs(f0_big.max() - 2.0 * f0_small.max()) < 0.5
    coarse = big_result.rgba.reshape(96, 2, 96, 2, 4).mean(axis=(1, 3))
    assert np.abs(coarse - small_result.rgba).mean() < 0.02


def test_scale_document_needs_every_shape_size() -> None:
    """A missing shape size is named."""
    from server.scene.resize import scale_document

    document, _ = _rotated_dome_on_ground(0.0)
    with pytest.raises(ValueError, match="shape size of layer 'ground'"):
        scale_document(document, 50, sizes={})
