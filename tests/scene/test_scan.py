"""Heights by scans along rays agree with the exact walk (the fast CPU path)."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.fields import constant_shape, dome_shape, ring_shape, rotational_shape
from server.scene.geometry import layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.model import DirectionalLight, Layer, Light, Material, Placement, PointLight
from server.scene.scan import scan_heights

N = 96
SHAPES = {
    "dome": dome_shape(N, N, 38.0),
    "curl": rotational_shape(N, N, 38.0, k=0.7),
    "ring": ring_shape(N, N, 15.0, 42.0, twist=0.3),
}
LIGHTS: dict[str, Light] = {
    "centre": PointLight(position=(48.3, 45.2, 40.0)),
    "inside": PointLight(position=(52.0, 75.0, 30.0)),
    "outside": PointLight(position=(-30.0, 20.0, 50.0)),
    "directional": DirectionalLight(direction=(0.6, -0.3, 0.5)),
}


def _compare(
    layer: Layer, images: dict[str, np.ndarray], light: Light, **kwargs: float
) -> tuple[float, float]:
    geometry = layer_geometry(layer, images)
    exact = layer_heights(geometry, layer.material, light, N, N, **kwargs)
    fast = scan_heights(geometry, layer.material, light, N, N, **kwargs)
    np.testing.assert_array_equal(fast.domain, exact.domain)
    error = (fast.f0 - exact.f0)[exact.domain]
    largest = float(np.abs(exact.f0[exact.domain]).max())
    return float(np.sqrt(np.mean(error**2))) / largest, float(np.abs(error).max())


@pytest.mark.parametrize("light", LIGHTS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_scan_matches_the_walk(shape: str, light: str) -> None:
    """Relative RMS ≤ 1e-3 of the largest height, max ≤ 0.5 px (domes, curl fields, rings)."""
    layer = Layer(id="a", channels={"shape": "s"})
    rms, worst = _compare(layer, {"s": SHAPES[shape]}, LIGHTS[light])
    assert rms <= 1e-3
    assert worst <= 0.5


def _depth_layer(n: int) -> tuple[Layer, dict[str, np.ndarray]]:
    x, _ = canvas_grid(60, 50)
    layer = Layer(
        id="a",
        channels={"shape": "s", "depth": "z"},
        placement=Placement(x=20.0, y=18.0, rotation_deg=35.0, scale=0.9, flip_y=True),
        material=Material(n=n),
    )
    depth = 0.2 * x / 60.0 + 0.1 * (x > 20) + 0.1 * (x > 40)
    return layer, {"s": dome_shape(50, 60, 22.0), "z": depth}


@pytest.mark.parametrize(
    "light",
    [LIGHTS["outside"], PointLight(position=(52.0, 45.0, 30.0)), LIGHTS["directional"]],
    ids=["outside", "on the layer", "directional"],
)
def test_scan_of_a_placed_layer_with_depth(light: Light) -> None:
    """Rotation, scale, flips and a depth channel (a ramp and two steps) go through the scan,
    with the foot off the layer, on it (G1 carried past the foot from the opposite ray's exit)
    and for parallel rays."""
    layer, images = _depth_layer(0)
    rms, worst = _compare(layer, images, light)
    assert rms <= 1e-3 and worst <= 0.5


@pytest.mark.parametrize("foot", [(53.7, 33.7), (57.4, 14.675)], ids=str)
def test_scan_of_rays_grazing_the_hole(foot: tuple[float, float]) -> None:
    """Feet whose rays pass the ring's hole between two samples: the segments after such a
    graze take the walk, so the pixels behind it keep their own side of the hole."""
    layer = Layer(id="a", channels={"shape": "s"})
    rms, worst = _compare(layer, {"s": SHAPES["ring"]}, PointLight(position=(*foot, 40.0)))
    assert rms <= 1e-3 and worst <= 0.5


def test_scan_with_quantised_depth_is_as_close_as_the_walk_is_to_itself() -> None:
    """With q_n the integral depends on the step (rounding flips): the scan stays within twice
    the walk's own change between steps 0.25 and 0.125 px."""
    layer, images = _depth_layer(2)
    geometry = layer_geometry(layer, images)
    light = LIGHTS["outside"]
    walk = layer_heights(geometry, layer.material, light, N, N)
    finer = layer_heights(geometry, layer.material, light, N, N, step_px=0.125)
    fast = scan_heights(geometry, layer.material, light, N, N)
    inside = walk.domain
    self_change = np.sqrt(np.mean((finer.f0 - walk.f0)[inside] ** 2))
    scan_error = np.sqrt(np.mean((fast.f0 - walk.f0)[inside] ** 2))
    assert self_change > 0.0
    assert scan_error <= 2.0 * self_change


@pytest.mark.parametrize("angle", [90.0, 20.0])
def test_scan_degenerate_rays_use_the_default_angle(angle: float) -> None:
    """A light at a pixel centre, or straight overhead, integrates along default_ray_angle_deg."""
    layer = Layer(id="a", channels={"shape": "s"})
    for light in (
        PointLight(position=(40.5, 50.5, 30.0)),
        DirectionalLight(direction=(0.0, 0.0, 1.0)),
    ):
        rms, worst = _compare(layer, {"s": SHAPES["curl"]}, light, default_ray_angle_deg=angle)
        assert rms <= 1e-3 and worst <= 0.5


def test_scan_of_an_empty_layer_is_empty() -> None:
    """No domain: zero heights, as the walk."""
    geometry = layer_geometry(Layer(id="a", channels={"shape": "s"}), {"s": np.zeros((8, 8, 4))})
    heights = scan_heights(geometry, Material(), LIGHTS["centre"], 8, 8)
    assert not heights.domain.any() and not heights.f0.any()


def test_scan_refuses_silly_oversampling() -> None:
    """oversample is bounded and named."""
    geometry = layer_geometry(
        Layer(id="a", channels={"shape": "s"}), {"s": constant_shape(8, 8, (0.0, 0.0))}
    )
    with pytest.raises(ValueError, match="oversample"):
        scan_heights(geometry, Material(), LIGHTS["centre"], 8, 8, oversample=0.0)


def test_a_graze_marks_the_rest_of_its_segment_only() -> None:
    """A graze flags the inside samples after it up to the segment's end, not the next one."""
    from server.scene.rayscan import _since_start

    inside = np.array([[True, True, True, True, False, True, True]])
    grazes = np.array([[False, False, True, False, False, False, False]])
    expected = np.array([[False, False, True, True, False, False, False]])
    np.testing.assert_array_equal(_since_start(grazes, inside), expected)


@pytest.mark.parametrize("angular", [1.0, 0.5])
@pytest.mark.parametrize("light", LIGHTS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_blend_edges_stay_near_the_walk_at_one_sample_per_pixel(
    shape: str, light: str, angular: float
) -> None:
    """``edges="blend"`` (the real-time levels: lookup corners on no segment are left out of
    the blend, not walked) at one sample per pixel, and with half the polar rays (the
    quarter level): relative RMS ≤ 1e-2 of the largest height against the walk, and finite
    everywhere."""
    layer = Layer(id="a", channels={"shape": "s"})
    geometry = layer_geometry(layer, {"s": SHAPES[shape]})
    exact = layer_heights(geometry, layer.material, LIGHTS[light], N, N)
    fast = scan_heights(
        geometry,
        layer.material,
        LIGHTS[light],
        N,
        N,
        oversample=1.0,
        angular=angular,
        edges="blend",
    )
    assert np.all(np.isfinite(fast.f0))
    error = (fast.f0 - exact.f0)[exact.domain]
    largest = float(np.abs(exact.f0[exact.domain]).max())
    assert float(np.sqrt(np.mean(error**2))) / largest <= 1e-2


def test_edges_must_be_walk_or_blend() -> None:
    layer = Layer(id="a", channels={"shape": "s"})
    geometry = layer_geometry(layer, {"s": SHAPES["dome"]})
    with pytest.raises(ValueError, match="edges: expected 'walk' or 'blend'"):
        scan_heights(geometry, Material(), LIGHTS["centre"], N, N, edges="nearest")
    with pytest.raises(ValueError, match="angular: expected 0.25 to 4"):
        scan_heights(geometry, Material(), LIGHTS["centre"], N, N, angular=0.1)
