"""Shape maps from normal maps, height maps and paintings (server/scene/builders/maps.py)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from server.scene.builders.base import BuildError, Built
from server.scene.builders.maps import (
    HeightParams,
    NormalParams,
    PaintedParams,
    build_height,
    build_normal,
    build_painted,
)
from server.scene.fields import disk_alpha, dome_shape
from server.scene.geometry import layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.model import DirectionalLight, Layer, Light, PointLight
from server.scene.shapemap import ShapeField, decode_shape_map, gl_to_scene

Builder = Callable[..., Built]
N = 80
CENTRE = (43.3, 38.6)
RADIUS = 32.0
BUMP_PX = 18.0


def _rgba(grey: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    return np.concatenate([np.repeat(grey[..., None], 3, axis=-1), alpha[..., None]], axis=-1)


def _bump(rows: int, cols: int, centre: tuple[float, float], radius: float) -> np.ndarray:
    """``(1 − ρ²/R²)²`` inside the disk, 0 outside: 0 with zero slope on the rim."""
    x, y = canvas_grid(cols, rows)
    u = np.clip(((x - centre[0]) ** 2 + (y - centre[1]) ** 2) / radius**2, 0.0, 1.0)
    return (1.0 - u) ** 2


def _bump_image(
    rows: int = N, cols: int = N, centre: tuple[float, float] = CENTRE, radius: float = RADIUS
) -> np.ndarray:
    return _rgba(_bump(rows, cols, centre, radius), disk_alpha(rows, cols, centre, radius))


def _sphere_normal_map(
    rows: int, cols: int, centre: tuple[float, float], radius: float
) -> np.ndarray:
    """An OpenGL normal map of a sphere: ``(n_x, −n_y, n_z)`` (scene y is down) as ``(c+1)/2``."""
    x, y = canvas_grid(cols, rows)
    nx, ny = (x - centre[0]) / radius, (y - centre[1]) / radius
    rim = np.maximum(np.hypot(nx, ny), 1.0)
    nx, ny = nx / rim, ny / rim
    nz = np.sqrt(np.clip(1.0 - nx**2 - ny**2, 0.0, 1.0))
    gl = np.stack([nx, -ny, nz], axis=-1)
    return np.concatenate([(gl + 1.0) / 2.0, disk_alpha(rows, cols, centre, radius)[..., None]], -1)


def _as_image(shape: ShapeField) -> np.ndarray:
    """A built shape as the float RGBA shape map a layer reads (GL encoding, blue = T)."""
    gl = gl_to_scene(shape.field[..., 0], shape.field[..., 1])
    return np.concatenate(
        [(gl + 1.0) / 2.0, shape.thickness[..., None], shape.alpha[..., None]], axis=-1
    )


def test_build_normal_flat_8_bit_map_is_exactly_flat() -> None:
    """An 8-bit flat normal map (128, 128, 255) arriving as floats k/255 gives N = 0 exactly and T = n_z = 1."""
    image = np.full((4, 6, 4), [128, 127, 255, 255]) / 255.0
    built = build_normal([image], NormalParams())
    np.testing.assert_array_equal(built.shape.field, 0.0)
    np.testing.assert_array_equal(built.shape.thickness, 1.0)


@pytest.mark.parametrize(("convention", "sign"), [("normal_gl", -1.0), ("normal_dx", 1.0)])
def test_build_normal_green_convention(convention: str, sign: float) -> None:
    """Green above the middle is up (scene −y) for OpenGL maps and down (+y) for DirectX maps."""
    image = np.zeros((4, 5, 4))
    image[...] = [0.75, 0.875, 1.0, 1.0]
    built = build_normal([image], NormalParams.model_validate({"convention": convention}))
    np.testing.assert_allclose(built.shape.field[..., 0], 0.5)
    np.testing.assert_allclose(built.shape.field[..., 1], sign * 0.75)


@pytest.mark.parametrize(
    ("blue", "thickness"), [("nz_signed", 0.5), ("nz_unsigned", 0.75), ("thickness", 0.75)]
)
def test_build_normal_blue_meaning(blue: str, thickness: float) -> None:
    """Blue 0.75 is T = 2b − 1 = 0.5 as nz_signed (the default: normal maps store (n_z+1)/2), else T = b."""
    image = np.full((4, 4, 4), [0.5, 0.5, 0.75, 1.0])
    built = build_normal([image], NormalParams.model_validate({"blue": blue}))
    np.testing.assert_allclose(built.shape.thickness, thickness)


def test_build_normal_of_a_sphere_is_the_dome_field() -> None:
    """A sphere's OpenGL normal map gives dome_shape's field N = (p − o)/R (outward, scene frame)."""
    image = _sphere_normal_map(40, 50, (23.0, 19.0), 15.0)
    built = build_normal([image], NormalParams())
    dome = decode_shape_map(dome_shape(40, 50, 15.0, centre=(23.0, 19.0)))
    inside = image[..., 3] >= 1.0
    np.testing.assert_allclose(built.shape.field[inside], dome.field[inside], atol=1e-12)


def test_build_painted_lit_left_reads_red_as_light_from_the_left() -> None:
    """painted_lit_left: red 1 (lit from the left) faces left, N0 = −1; green 0.75 (lit from the top) faces up, N1 = −0.5."""
    image = np.zeros((4, 4, 4))
    image[...] = [1.0, 0.75, 0.3, 1.0]
    built = build_painted([image], PaintedParams())
    np.testing.assert_allclose(built.shape.field[..., 0], -1.0)
    np.testing.assert_allclose(built.shape.field[..., 1], -0.5)
    np.testing.assert_allclose(built.shape.thickness, 0.3)


def test_build_painted_normal_gl_is_the_shape_map_itself() -> None:
    """Under normal_gl and blue = thickness a painting decodes exactly as a shape map does (where alpha > 0)."""
    image = dome_shape(24, 30, 10.0, centre=(12.5, 11.0))
    built = build_painted([image], PaintedParams(convention="normal_gl", blue="thickness"))
    decoded = decode_shape_map(image)
    support = image[..., 3] > 0.0
    np.testing.assert_array_equal(built.shape.field[support], decoded.field[support])
    np.testing.assert_array_equal(built.shape.thickness[support], decoded.thickness[support])


def test_build_height_of_a_ramp_is_its_constant_slope() -> None:
    """h = 8·x/10 px gives N = (−0.8, 0) everywhere, one-sided differences at the image edge included."""
    x, _ = canvas_grid(10, 6)
    built = build_height([_rgba((x - 0.5) / 10.0, np.ones((6, 10)))], HeightParams(strength=8.0))
    np.testing.assert_allclose(built.shape.field[..., 0], -0.8, atol=1e-12)
    np.testing.assert_allclose(built.shape.field[..., 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(built.shape.thickness, (x - 0.5) / 10.0)


def test_build_height_does_not_difference_across_the_alpha_edge() -> None:
    """Heights under alpha 0 (here 1.0, a cliff) do not enter the slope of the pixels beside them."""
    x, y = canvas_grid(10, 8)
    grey = np.where(x > 6.0, 1.0, (x - 0.5) / 20.0)
    alpha = (x < 6.0).astype(np.float64)
    built = build_height([_rgba(grey, alpha)], HeightParams(strength=4.0))
    inside = alpha > 0.0
    np.testing.assert_allclose(built.shape.field[inside], [[-0.2, 0.0]] * int(inside.sum()))
    np.testing.assert_array_equal(built.shape.field[~inside], 0.0)
    assert built.report["clamped_px"] == 0.0


def test_build_height_clamps_steep_slopes_and_reports_them() -> None:
    """A step of 10 px between two columns is clamped to |N| = 1 on the two pixels beside it, reported as clamped_px."""
    x, _ = canvas_grid(8, 5)
    built = build_height([_rgba((x > 4.0) * 1.0, np.ones((5, 8)))], HeightParams(strength=10.0))
    slope = np.linalg.norm(built.shape.field, axis=-1)
    assert slope.max() <= 1.0 + 1e-12
    np.testing.assert_allclose(built.shape.field[:, 3:5, 0], -1.0)
    assert built.report["clamped_px"] == 10.0
    assert built.report["max_slope"] == pytest.approx(5.0)


def test_build_height_invert_reverses_the_field() -> None:
    """invert (black is high) gives the opposite field and thickness 1 − L."""
    image = _bump_image()
    plain = build_height([image], HeightParams(strength=5.0))
    inverted = build_height([image], HeightParams(strength=5.0, invert=True))
    np.testing.assert_allclose(inverted.shape.field, -plain.shape.field, atol=1e-12)
    inside = image[..., 3] > 0.0
    np.testing.assert_allclose(inverted.shape.thickness[inside], 1.0 - image[..., 0][inside])


def test_build_height_smoothing_removes_8_bit_terraces() -> None:
    """An 8-bit ramp of 1/255 per 3 px has terraced slopes (0 or 1.5× the mean); smoothing_px = 3 makes them even."""
    x, _ = canvas_grid(96, 12)
    grey = np.floor((x - 0.5) / 3.0) / 255.0
    rough = build_height([_rgba(grey, np.ones((12, 96)))], HeightParams(strength=255.0))
    smooth = build_height(
        [_rgba(grey, np.ones((12, 96)))], HeightParams(strength=255.0, smoothing_px=3.0)
    )
    middle = (slice(None), slice(12, 84), 0)
    assert np.ptp(rough.shape.field[middle]) >= 0.4
    np.testing.assert_allclose(smooth.shape.field[middle], -1.0 / 3.0, atol=0.01)


LIGHTS: dict[str, Light] = {
    "point outside": PointLight(position=(10.0, 70.0, 40.0)),
    "point over the bump": PointLight(position=(45.0, 40.0, 30.0)),
    "directional": DirectionalLight(direction=(0.6, -0.3, 0.5)),
}


@pytest.mark.parametrize("light", LIGHTS, ids=str)
def test_build_height_round_trip_through_layer_heights(light: str) -> None:
    """A bump that is 0 on its disk's rim integrates back to itself: F0 within 1 % of its height away from the rim (0.2–0.35 % measured)."""
    built = build_height([_bump_image()], HeightParams(strength=BUMP_PX))
    layer = Layer(id="bump", channels={"shape": "s"})
    geometry = layer_geometry(layer, {"s": _as_image(built.shape)})
    heights = layer_heights(geometry, layer.material, LIGHTS[light], N, N)
    x, y = canvas_grid(N, N)
    away = heights.domain & (np.hypot(x - CENTRE[0], y - CENTRE[1]) < RADIUS - 3.0)
    error = (heights.f0 - BUMP_PX * _bump(N, N, CENTRE, RADIUS))[away]
    assert np.abs(error).max() <= 0.01 * BUMP_PX


def _centroid(shape: ShapeField) -> np.ndarray:
    """Centre of the field's magnitude (weighted by alpha) in scene pixels."""
    rows, cols = shape.shape
    x, y = canvas_grid(cols, rows)
    weight = shape.alpha * np.linalg.norm(shape.field, axis=-1)
    centre: np.ndarray = np.array([np.sum(weight * x), np.sum(weight * y)]) / np.sum(weight)
    return centre


MAP_BUILDERS: dict[str, tuple[Builder, BaseModel, np.ndarray]] = {
    "normal": (build_normal, NormalParams(), _sphere_normal_map(40, 56, (35.5, 14.5), 9.0)),
    "height": (build_height, HeightParams(strength=4.0), _bump_image(40, 56, (35.5, 14.5), 9.0)),
    "painted": (build_painted, PaintedParams(), _sphere_normal_map(40, 56, (35.5, 14.5), 9.0)),
}


@pytest.mark.parametrize("name", MAP_BUILDERS, ids=str)
def test_map_builders_keep_size_alpha_and_position(name: str) -> None:
    """An off-centre object on a transparent background: same size, alpha as given, nothing outside it, and the field centred where the object is."""
    build, params, image = MAP_BUILDERS[name]
    before = image.copy()
    built = build([image], params, None)
    assert built.shape.shape == (40, 56)
    np.testing.assert_array_equal(built.shape.alpha, image[..., 3])
    outside = image[..., 3] == 0.0
    np.testing.assert_array_equal(built.shape.field[outside], 0.0)
    np.testing.assert_array_equal(built.shape.thickness[outside], 0.0)
    np.testing.assert_allclose(_centroid(built.shape), [35.5, 14.5], atol=1e-9)
    np.testing.assert_array_equal(image, before)


def test_map_builders_report_progress() -> None:
    """Progress goes from 0 to 1 in order."""
    seen: list[float] = []
    build_height([_bump_image()], HeightParams(), lambda fraction, _: seen.append(fraction))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


@pytest.mark.parametrize("name", MAP_BUILDERS, ids=str)
def test_map_builders_want_one_image(name: str) -> None:
    """Two images are refused, naming images."""
    build, params, image = MAP_BUILDERS[name]
    with pytest.raises(BuildError, match=r"^images: expected exactly 1 image\(s\), got 2$"):
        build([image, image], params, None)


def test_map_builders_refuse_integer_images() -> None:
    """Images arrive decoded to float64; a uint8 array is refused naming images[0]."""
    with pytest.raises(BuildError, match=r"^images\[0\]: expected finite float64"):
        build_normal([np.zeros((4, 4, 4), dtype=np.uint8)], NormalParams())


@pytest.mark.parametrize(
    ("model", "fields", "match"),
    [
        (HeightParams, {"strength": 0.0}, "strength"),
        (HeightParams, {"smoothing_px": -1.0}, "smoothing_px"),
        (HeightParams, {"scale": 2.0}, "Extra inputs are not permitted"),
        (NormalParams, {"convention": "painted_lit_left"}, "convention"),
        (PaintedParams, {"blue": "alpha"}, "blue"),
    ],
)
def test_map_params_refuse_bad_values(
    model: type[BaseModel], fields: dict[str, object], match: str
) -> None:
    """Out-of-range, unknown and misspelt parameters are validation errors naming the field."""
    with pytest.raises(ValidationError, match=match):
        model(**fields)
