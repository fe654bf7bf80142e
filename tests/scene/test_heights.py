"""Heights along rays from a light: the oracles of DESIGN.md §2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from server.scene.fields import constant_shape, dome_shape, rotational_shape
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.heights import canvas_grid, integrate_rays, layer_heights, quantise
from server.scene.model import DirectionalLight, Layer, Light, Material, Placement, PointLight

R = 40.0
SIZE = 100
LIGHTS: list[Light] = [
    PointLight(position=(50.0, 50.0, 80.0)),
    PointLight(position=(63.3, 41.7, 30.0)),
    PointLight(position=(-70.0, 20.0, 60.0)),
    PointLight(position=(150.0, 180.0, 10.0)),
    DirectionalLight(direction=(1.0, 0.3, 0.5)),
    DirectionalLight(direction=(-0.2, -1.0, 0.4)),
]


def _geometry(image: np.ndarray, placement: Placement | None = None) -> LayerGeometry:
    layer = Layer(id="a", channels={"shape": "s"}, placement=placement or Placement())
    return layer_geometry(layer, {"s": image})


def _rho(cx: float = 50.0, cy: float = 50.0) -> np.ndarray:
    x, y = canvas_grid(SIZE, SIZE)
    return np.hypot(x - cx, y - cy)


@pytest.mark.parametrize(
    "light",
    LIGHTS,
    ids=lambda light: f"{light.kind}{getattr(light, 'position', getattr(light, 'direction', ''))}",
)
def test_heights_disk_field_is_a_dome_for_every_light(light: Light) -> None:
    """The conservative disk field gives (R² − ρ²)/(2R) within 0.5 px, lights inside or outside."""
    image = dome_shape(SIZE, SIZE, R)
    before = image.copy()
    heights = layer_heights(_geometry(image), Material(), light, SIZE, SIZE)
    rho = _rho()
    away = heights.domain & (rho < R - 2.0)
    error = np.abs(heights.f0 - (R * R - rho**2) / (2 * R))[away]
    assert away.sum() > 4000
    assert error.max() <= 0.5
    np.testing.assert_array_equal(image, before)


def _box_exit(
    x: np.ndarray,
    y: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    box: tuple[float, float, float, float],
) -> np.ndarray:
    """Distance from (x, y) along −d to the border of box = (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (x - x0) / dx, np.where(dx < 0, (x - x1) / dx, np.inf))
        ty = np.where(dy > 0, (y - y0) / dy, np.where(dy < 0, (y - y1) / dy, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize(
    "light",
    [
        PointLight(position=(32.3, 31.1, 40.0)),
        PointLight(position=(-30.0, 90.0, 40.0)),
        DirectionalLight(direction=(0.5, -0.7, 0.5)),
    ],
    ids=["inside", "outside", "directional"],
)
def test_heights_constant_field_on_rectangle(light: Light) -> None:
    """A constant field gives F0 = −N·(p − p0), p0 on the box border toward (and past) the light."""
    n = np.array([0.3, -0.45])
    box = (6.0, 4.0, 58.0, 60.0)
    heights = layer_heights(
        _geometry(constant_shape(64, 64, (0.3, -0.45), box)), Material(), light, 64, 64
    )
    x, y = canvas_grid(64, 64)
    if isinstance(light, PointLight):
        dx, dy = x - light.position[0], y - light.position[1]
        norm = np.hypot(dx, dy)
        dx, dy = dx / norm, dy / norm
    else:
        w = np.array(light.direction[:2])
        dx, dy = np.full(x.shape, -w[0] / np.hypot(*w)), np.full(x.shape, -w[1] / np.hypot(*w))
    t = _box_exit(x, y, dx, dy, box)
    expected = -(n[0] * dx + n[1] * dy) * t
    core = (
        heights.domain & (x > box[0] + 1) & (x < box[2] - 1) & (y > box[1] + 1) & (y < box[3] - 1)
    )
    error = np.abs(heights.f0 - expected)[core]
    # Rays that leave near a corner see the anti-aliased corner rounded off (product of
    # two edge ramps), so the bound is loose there and tight everywhere else.
    assert error.max() <= 0.25
    assert np.quantile(error, 0.95) <= 0.01


def _rotational_expected(light: Light, k: float, default_deg: float = 90.0) -> np.ndarray:
    x, y = canvas_grid(SIZE, SIZE)
    if isinstance(light, PointLight):
        dx, dy = x - light.position[0], y - light.position[1]
        norm = np.hypot(dx, dy)
        degenerate = norm < 1e-6
        norm = np.where(degenerate, 1.0, norm)
        dx = np.where(degenerate, math.cos(math.radians(default_deg)), dx / norm)
        dy = np.where(degenerate, math.sin(math.radians(default_deg)), dy / norm)
    else:
        w = np.array(light.direction[:2])
        if np.hypot(*w) < 1e-6:
            w = -np.array(
                [math.cos(math.radians(default_deg)), math.sin(math.radians(default_deg))]
            )
        dx, dy = np.full(x.shape, -w[0] / np.hypot(*w)), np.full(x.shape, -w[1] / np.hypot(*w))
    px, py = x - 50.0, y - 50.0
    along = px * dx + py * dy
    t = along + np.sqrt(np.maximum(along**2 - (px**2 + py**2) + R * R, 0.0))
    c_perp = px * dy - py * dx
    return -(k / R) * c_perp * t


@pytest.mark.parametrize(
    "light", LIGHTS[:3] + LIGHTS[4:5], ids=["above", "inside", "outside", "directional"]
)
def test_heights_rotational_field_closed_form(light: Light) -> None:
    """The curl field gives F0 = −(k/R)·c⊥·|p − p0|: a well-defined height although no height has this gradient."""
    heights = layer_heights(
        _geometry(rotational_shape(SIZE, SIZE, R, k=0.8)), Material(), light, SIZE, SIZE
    )
    away = heights.domain & (_rho() < R - 2.0)
    error = np.abs(heights.f0 - _rotational_expected(light, 0.8))[away]
    assert error.max() <= 0.5


def test_heights_rotational_field_depends_on_the_light() -> None:
    """View dependence: two lights give different solids for the same non-conservative field."""
    geometry = _geometry(rotational_shape(SIZE, SIZE, R, k=0.8))
    a = layer_heights(geometry, Material(), LIGHTS[2], SIZE, SIZE)
    b = layer_heights(geometry, Material(), LIGHTS[3], SIZE, SIZE)
    away = a.domain & (_rho() < R - 2.0)
    assert np.max(np.abs(a.f0 - b.f0)[away]) > 10.0


def test_heights_restart_at_every_reentry_of_a_non_convex_domain() -> None:
    """Two boxes under a light from the left: the right box's heights start again at its own left edge."""
    left = constant_shape(40, 80, (-0.5, 0.0), (10.0, 5.0, 30.0, 35.0))
    right = constant_shape(40, 80, (-0.5, 0.0), (45.0, 5.0, 70.0, 35.0))
    image = np.maximum(left, right)
    heights = layer_heights(
        _geometry(image), Material(), DirectionalLight(direction=(-1.0, 0.0, 1.0)), 80, 40
    )
    x, _ = canvas_grid(80, 40)
    expected = np.where(x < 38.0, 0.5 * (x - 10.0), 0.5 * (x - 45.0))
    assert_allclose(heights.f0[heights.domain], expected[heights.domain], atol=0.02)


def test_heights_of_a_rotated_dome_are_a_dome() -> None:
    """The field rotates with its layer: a dome drawn off-centre and turned 90° is still a dome where it lands."""
    image = dome_shape(60, 60, 20.0, centre=(22.0, 30.0))
    placement = Placement(x=20.0, y=20.0, rotation_deg=90.0)
    heights = layer_heights(_geometry(image, placement), Material(), LIGHTS[2], SIZE, SIZE)
    # local centre (22, 30) about the layer centre (30, 30), turned clockwise by 90°, lands at (50, 42) + (0, 0)
    rho = _rho(50.0, 42.0)
    away = heights.domain & (rho < 18.0)
    assert away.sum() > 900
    assert np.max(np.abs(heights.f0 - (400.0 - rho**2) / 40.0)[away]) <= 0.5


@pytest.mark.parametrize(
    ("flip_x", "flip_y", "expected"), [(True, False, (-0.4, 0.2)), (False, True, (0.4, -0.2))]
)
def test_field_flips_with_its_layer(
    flip_x: bool, flip_y: bool, expected: tuple[float, float]
) -> None:
    """A flipped layer's field is mirrored too."""
    geometry = _geometry(constant_shape(8, 8, (0.4, 0.2)), Placement(flip_x=flip_x, flip_y=flip_y))
    assert_allclose(geometry.field(np.array([4.0]), np.array([4.0])), [expected], atol=1e-9)


def test_heights_scale_with_the_layer() -> None:
    """A layer scaled by 2 is a dome twice as high (slopes are scale-free)."""
    image = dome_shape(50, 50, 20.0)
    heights = layer_heights(
        _geometry(image, Placement(x=25.0, y=25.0, scale=2.0)), Material(), LIGHTS[0], SIZE, SIZE
    )
    assert abs(heights.f0[49, 49] - 20.0) < 0.5


def test_g1_integrates_the_quantised_depth_slope() -> None:
    """With s0 = 0, F0 = s1·Σ q_n(dZ/ds) ds: a depth ramp of slope 0.3 quantised with n = 2 climbs 0.5 per px."""
    shape = constant_shape(16, 64, (0.0, 0.0))
    x, _ = canvas_grid(64, 16)
    depth = 0.3 * x / 64.0
    layer = Layer(id="a", channels={"shape": "s", "depth": "z"}, material=Material(s0=0.0, n=2))
    geometry = layer_geometry(layer, {"s": shape, "z": depth})
    light = DirectionalLight(direction=(-1.0, 0.0, 1.0))
    quantised = layer_heights(geometry, layer.material, light, 64, 16)
    plain = layer_heights(geometry, layer.material.model_copy(update={"n": 0}), light, 64, 16)
    core = (x > 2) & (x < 62)
    # Channels are clamp-extended from the outermost pixel centre to the border, so the
    # first half pixel (x in [0, 0.5]) adds no depth: Z climbs from x = 0.5.
    assert_allclose(quantised.f0[core], 0.5 * (x[core] - 0.5), atol=0.02)
    assert_allclose(plain.f0[core], 0.3 * (x[core] - 0.5), atol=0.02)


def test_quantise_rounds_to_multiples_of_one_over_n() -> None:
    """q_n(x) = floor(n·x + 0.5)/n, and n = 0 means no quantisation."""
    x = np.array([0.1, 0.26, -0.26, 0.74])
    assert_allclose(quantise(x, 2), [0.0, 0.5, -0.5, 0.5])
    assert_allclose(quantise(x, 0), x)


def test_back_surface_is_front_minus_scaled_thickness() -> None:
    """F1 = F0 − s2·T·D_layer, D_layer = the layer's larger side in canvas pixels."""
    image = constant_shape(20, 40, (0.0, 0.0), thickness=0.25)
    heights = layer_heights(_geometry(image), Material(s2=0.5), LIGHTS[0], 40, 20)
    assert_allclose(heights.f1[5:15, 5:35], -0.5 * 0.25 * 40.0, atol=1e-9)


def test_light_at_the_pixel_uses_the_default_ray_angle() -> None:
    """At a point light's foot (a pixel centre) the ray of default_ray_angle_deg is used."""
    geometry = _geometry(rotational_shape(SIZE, SIZE, R, k=0.8))
    light = PointLight(position=(60.5, 50.5, 30.0))
    for angle in (90.0, 0.0):
        heights = layer_heights(
            geometry, Material(), light, SIZE, SIZE, default_ray_angle_deg=angle
        )
        assert abs(heights.f0[50, 60] - _rotational_expected(light, 0.8, angle)[50, 60]) < 0.1


def test_overhead_light_uses_the_default_ray_angle() -> None:
    """A directional light straight overhead integrates along default_ray_angle_deg."""
    geometry = _geometry(rotational_shape(SIZE, SIZE, R, k=0.8))
    light = DirectionalLight(direction=(0.0, 0.0, 1.0))
    for angle in (90.0, 30.0):
        heights = layer_heights(
            geometry, Material(), light, SIZE, SIZE, default_ray_angle_deg=angle
        )
        away = heights.domain & (_rho() < R - 2.0)
        expected = _rotational_expected(light, 0.8, angle)
        assert np.max(np.abs(heights.f0 - expected)[away]) <= 0.5


def test_empty_domain_gives_empty_heights() -> None:
    """A fully transparent shape map has no domain and zero heights (no error)."""
    heights = layer_heights(_geometry(np.zeros((8, 8, 4))), Material(), LIGHTS[0], 8, 8)
    assert not heights.domain.any()
    assert not heights.f0.any() and not heights.f1.any()


def test_heights_reject_bad_step_and_canvas() -> None:
    """A non-positive step or an empty canvas raise ValueError naming the argument."""
    geometry = _geometry(dome_shape(8, 8, 3.0))
    with pytest.raises(ValueError, match="step_px"):
        integrate_rays(
            geometry,
            np.array([4.0]),
            np.array([4.0]),
            np.array([1.0]),
            np.array([0.0]),
            step_px=0.0,
        )
    with pytest.raises(ValueError, match="canvas"):
        layer_heights(geometry, Material(), LIGHTS[0], 0, 8)
