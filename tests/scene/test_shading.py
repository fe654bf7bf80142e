"""Barycentric shading, specular, Fresnel and the refraction lookup (DESIGN.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from server.scene.fields import constant_shape, dome_shape
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Material,
    PointLight,
    RenderSettings,
)
from server.scene.render import render_document
from server.scene.shading import fresnel, fresnel_knots, ramp, refraction_offset
from server.scene.shapemap import decode_shape_map, shading_normals
from tests.scene.scenes import DARK, GROUND_COLOR, billboard_document

LIGHT_COLOR = (1.0, 0.8, 0.5)


def _dome_document(**material: object) -> tuple[Document, dict[str, np.ndarray]]:
    images = {
        "dome": dome_shape(48, 48, 20.0),
        "dark": np.broadcast_to(DARK, (2, 2, 3)).copy(),
        "light": np.broadcast_to(np.array(GROUND_COLOR), (2, 2, 3)).copy(),
    }
    document = Document(
        id="shade",
        canvas=Canvas(width=48, height=48),
        lights=[DirectionalLight(direction=(-0.6, -0.3, 0.74), color=LIGHT_COLOR, intensity=0.9)],
        render=RenderSettings(shadows=False, ao="off", reflection=False),
        layers=[
            Layer(
                id="d",
                channels={"shape": "dome", "dark": "dark", "light": "light"},
                material=Material(**material),
            )
        ],  # type: ignore[arg-type]
    )
    return document, images


def test_barycentric_diffuse_equals_the_closed_form() -> None:
    """Shadows and AO off: FI = lerp(dark, light, clamp01(ramp(n·l)·I·colour)) per channel."""
    document, images = _dome_document(ramp_lo=0.1, ramp_hi=0.9, s=0.8)
    rgba = render_document(document, images).rgba
    field = decode_shape_map(images["dome"]).field
    normal = shading_normals(field, 0.8)
    light = document.lights[0]
    cos = normal @ np.array(light.direction)
    w = np.clip(ramp(cos, 0.1, 0.9)[..., None] * 0.9 * np.array(LIGHT_COLOR), 0.0, 1.0)
    expected = DARK + (np.array(GROUND_COLOR) - DARK) * w
    inside = decode_shape_map(images["dome"]).alpha >= 1.0
    assert inside.sum() > 1000
    assert_allclose(rgba[..., :3][inside], expected[inside], atol=1e-9)


def test_specular_adds_blinn_phong() -> None:
    """k_s (n·h)^e · I · colour is added to the diffuse colour."""
    plain, images = _dome_document()
    shiny, _ = _dome_document(specular=0.5, shininess=20.0)
    added = (
        render_document(shiny, images).rgba[..., :3] - render_document(plain, images).rgba[..., :3]
    )
    normal = shading_normals(decode_shape_map(images["dome"]).field)
    to_light = np.array(plain.lights[0].direction)
    half = (to_light + [0, 0, 1]) / np.linalg.norm(to_light + [0, 0, 1])
    spec = 0.5 * np.clip(normal @ half, 0, 1)[..., None] ** 20.0 * 0.9 * np.array(LIGHT_COLOR)
    inside = decode_shape_map(images["dome"]).alpha >= 1.0
    unclipped = inside & (render_document(shiny, images).rgba[..., :3].max(axis=-1) < 1.0)
    assert_allclose(added[unclipped], spec[unclipped], atol=1e-9)
    assert spec[unclipped].max() > 0.2


def test_fully_shadowed_pixel_is_the_dark_painting() -> None:
    """In a raised board's cast shadow the ground takes the dark painting's colours, never black."""
    document, images = billboard_document(
        80, [DirectionalLight(direction=(-1.0, 0.0, 1.0))], z=20.0
    )
    result = render_document(document, images)
    exposed = (result.visibility[0][0] == 0.0) & (result.layers[1].alpha == 0.0)
    assert exposed.sum() > 100
    assert_allclose(
        result.rgba[..., :3][exposed], np.broadcast_to(DARK, (int(exposed.sum()), 3)), atol=1e-12
    )


def test_hidden_layers_neither_show_nor_cast() -> None:
    """A layer with visible = False casts no shadow."""
    document, images = billboard_document(80, [DirectionalLight(direction=(0.0, 0.0, 1.0))], z=20.0)
    hidden = document.layers[1].model_copy(update={"visible": False})
    document = document.model_copy(update={"layers": [document.layers[0], hidden]})
    result = render_document(document, images)
    assert len(result.layers) == 1
    assert result.visibility[0][0].min() == 1.0


def test_ramp_is_a_clamped_linear_map() -> None:
    """ramp(x) = clamp01((x − lo)/(hi − lo)); equal knots are refused."""
    assert_allclose(ramp(np.array([-1.0, 0.25, 0.5, 2.0]), 0.0, 1.0), [0.0, 0.25, 0.5, 1.0])
    assert_allclose(ramp(np.array([0.49, 0.51]), 0.49, 0.51), [0.0, 1.0])
    with pytest.raises(ValueError, match="hi"):
        ramp(np.zeros(1), 0.5, 0.5)


def test_fresnel_mock3d_preset_passes_through_its_knots() -> None:
    """mock3d: f(1) = A, f(k1) = 0, f(k2) = C, f(0) = 1 (companion §3.5)."""
    material = Material(fresnel="mock3d", refraction_a=0.0)
    positions, values = fresnel_knots(material)
    assert_allclose(positions, [1.0, math.sqrt(1 - 0.09), math.sqrt(1 - 0.36), 0.0])
    assert_allclose(fresnel(positions, material), values, atol=1e-6)
    assert_allclose(values, [0.16, 0.0, 0.7, 1.0])


def test_fresnel_shapemap_preset_and_bias() -> None:
    """shapemap: centre lobe f0/4, zero band, rim 1/4; the bias φ lifts or lowers the curve."""
    material = Material(fresnel="shapemap", refraction_a=-1.0)
    assert_allclose(fresnel(np.array([1.0, 0.0]), material), [0.25, 0.25])
    assert_allclose(fresnel(np.array([math.sqrt(1 - 0.55**2)]), material), [0.0], atol=1e-9)
    lifted = material.model_copy(update={"fresnel_bias": 0.5})
    lowered = material.model_copy(update={"fresnel_bias": -0.5})
    assert_allclose(fresnel(np.array([1.0]), lifted), [0.5 + 0.5 * 0.25])
    assert_allclose(fresnel(np.array([1.0]), lowered), [0.5 * 0.25])


def test_fresnel_schlick_preset() -> None:
    """schlick: F0 at normal incidence, 1 at grazing."""
    material = Material(fresnel="schlick", ior=1.5)
    assert_allclose(fresnel(np.array([1.0, 0.0]), material), [0.04, 1.0])


def test_refraction_offsets_point_inward_for_positive_a_and_snell() -> None:
    """a > 0 and glass (ior > 1) both sample toward −N: a convex lens magnifies."""
    field = np.array([[0.6, 0.0]])
    normal = shading_normals(field)
    thick = np.array([10.0])
    linear = refraction_offset(Material(refraction_a=0.5), field, normal, thick)
    assert_allclose(linear, [[-3.0, 0.0]])
    snell = refraction_offset(Material(refraction="snell", ior=1.5), field, normal, thick)
    assert snell[0, 0] < 0.0 and abs(snell[0, 1]) < 1e-12


def _behind_glass(
    stripes: np.ndarray, glass_field: tuple[float, float], glass_thickness: float, glass: Material
) -> np.ndarray:
    """Row 16 of a 64×32 render: ``stripes`` (lit flat, ambient 1) behind a clear layer."""
    images = {
        "flat": constant_shape(32, 64, (0.0, 0.0), thickness=0.0),
        "stripes": stripes,
        "glass": constant_shape(32, 64, glass_field, thickness=glass_thickness),
    }
    document = Document(
        id="glass",
        canvas=Canvas(width=64, height=32),
        lights=[PointLight(position=(32.0, 16.0, 100.0))],
        ambient=1.0,
        render=RenderSettings(shadows=False, ao="off", reflection=False),
        layers=[
            Layer(
                id="back",
                channels={"shape": "flat", "albedo": "stripes"},
                material=Material(shadow_tint=(1.0, 1.0, 1.0)),
            ),
            Layer(id="glass", channels={"shape": "glass"}, material=glass),
        ],
    )
    return render_document(document, images).rgba[16]


def _ramp_stripes() -> tuple[np.ndarray, np.ndarray]:
    x = (np.arange(64) + 0.5) / 64.0
    return x, np.broadcast_to(np.stack([x, 1 - x, 0.5 * np.ones(64)], axis=-1), (32, 64, 3)).copy()


def test_glass_layer_refracts_the_layers_behind_it() -> None:
    """A clear layer (opacity 0, no reflection) shows what lies behind, moved by −a·thick·N."""
    x, stripes = _ramp_stripes()
    row = _behind_glass(stripes, (0.5, 0.0), 0.4, Material(opacity=0.0, refraction_a=0.5))
    # thick = s2·T·D = 0.5·0.4·64 = 12.8 px; offset = −0.5·12.8·(0.5, 0) = (−3.2, 0)
    shifted = np.interp(np.arange(64) + 0.5 - 3.2, np.arange(64) + 0.5, x)
    assert_allclose(row[8:56, 0], shifted[8:56], atol=1e-9)


def test_translucency_blurs_what_the_glass_shows() -> None:
    """A frosted layer (translucency LOD 2) shows the stripes behind it with less contrast."""
    stripes = np.zeros((32, 64, 3))
    stripes[:, ::4] = 1.0
    stripes[:, 1::4] = 1.0
    clear = _behind_glass(stripes, (0.0, 0.0), 0.2, Material(opacity=0.0))[8:56, 0]
    frosted = _behind_glass(stripes, (0.0, 0.0), 0.2, Material(opacity=0.0, translucency=2.0))[
        8:56, 0
    ]
    assert clear.max() - clear.min() > 0.99
    assert frosted.max() - frosted.min() < 0.2


def test_snell_refraction_follows_snells_law() -> None:
    """Glass (ior 1.5) under a normal tilted by θi shifts the background by tan(θi − θt)·thick toward −N."""
    x, stripes = _ramp_stripes()
    row = _behind_glass(
        stripes, (0.5, 0.0), 0.4, Material(opacity=0.0, refraction="snell", ior=1.5)
    )
    theta_i = math.asin(0.5)
    theta_t = math.asin(math.sin(theta_i) / 1.5)
    shift = -math.tan(theta_i - theta_t) * 12.8  # thick = 0.5·0.4·64
    expected = np.interp(np.arange(64) + 0.5 + shift, np.arange(64) + 0.5, x)
    assert_allclose(row[8:56, 0], expected[8:56], atol=1e-9)
