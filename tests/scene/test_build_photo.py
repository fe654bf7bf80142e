"""Shape maps from photographs (server/scene/builders/photo.py), against rendered truth.

The photographs are rendered here: a sphere and a torus (seen along its axis) under
Lambertian lights with an albedo, normals in the scene frame (y down, z to the viewer).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from server.scene.builders.base import BuildError, Built
from server.scene.builders.photo import (
    PhotometricParams,
    PhotoPairParams,
    PhotoRGParams,
    build_photo_pair,
    build_photo_rg,
    build_photometric,
)
from server.scene.fields import disk_alpha, dome_shape
from server.scene.heights import canvas_grid
from server.scene.shapemap import decode_shape_map, shading_normals

N = 96
Object = tuple[np.ndarray, np.ndarray]
FOUR_LIGHTS = [(1.0, 1.0, 1.4), (-1.0, 1.0, 1.4), (-1.0, -1.0, 1.4), (1.0, -1.0, 1.4)]
THREE_LIGHTS = [(1.0, 0.0, 1.0), (-0.5, 0.87, 1.0), (-0.5, -0.87, 1.0)]


def _sphere(rows: int, cols: int, centre: tuple[float, float], radius: float) -> Object:
    """Unit normals (rows, cols, 3) and the anti-aliased disk alpha of a sphere."""
    x, y = canvas_grid(cols, rows)
    n_xy = np.stack([x - centre[0], y - centre[1]], axis=-1) / radius
    n_xy /= np.maximum(np.linalg.norm(n_xy, axis=-1, keepdims=True), 1.0)
    n_z = np.sqrt(np.clip(1.0 - np.sum(n_xy**2, axis=-1), 0.0, 1.0))
    normals = np.concatenate([n_xy, n_z[..., None]], axis=-1)
    return normals, disk_alpha(rows, cols, centre, radius)


def _torus(rows: int, cols: int, ring: float, tube: float) -> Object:
    """A torus of ring radius ``ring`` and tube radius ``tube`` around the image centre."""
    x, y = canvas_grid(cols, rows)
    dx, dy = x - cols / 2.0, y - rows / 2.0
    rho = np.hypot(dx, dy)
    across = np.clip((rho - ring) / tube, -1.0, 1.0)
    normals = np.stack([across * dx / rho, across * dy / rho, np.sqrt(1.0 - across**2)], axis=-1)
    alpha = np.clip(np.minimum(ring + tube - rho, rho - ring + tube) + 0.5, 0.0, 1.0)
    return normals, alpha


OBJECTS: dict[str, Object] = {
    "sphere": _sphere(N, N, (48.0, 48.0), 40.0),
    "torus": _torus(N, N, 28.0, 14.0),
}


def _shading(normals: np.ndarray, direction: tuple[float, float, float]) -> np.ndarray:
    light = np.array(direction) / np.linalg.norm(direction)
    shading: np.ndarray = np.maximum(normals @ light, 0.0)
    return shading


def _photo(obj: Object, direction: tuple[float, float, float], albedo: np.ndarray) -> np.ndarray:
    """A linear RGBA photograph of ``obj`` under one white light, albedo (rows, cols, 3) or (3,)."""
    normals, alpha = obj
    colour = np.broadcast_to(albedo, normals.shape) * _shading(normals, direction)[..., None]
    return np.concatenate([colour, alpha[..., None]], axis=-1)


def _two_lights(elevation_deg: float) -> tuple[tuple[float, float, float], ...]:
    s, c = math.sin(math.radians(elevation_deg)), math.cos(math.radians(elevation_deg))
    return (-c, 0.0, s), (0.0, -c, s)


def _rg_photo(obj: Object, elevation_deg: float) -> np.ndarray:
    """Red light from the left, green from the top, albedo (0.9, 0.7) in red and green."""
    left, top = _two_lights(elevation_deg)
    normals, alpha = obj
    return np.stack(
        [
            0.9 * _shading(normals, left),
            0.7 * _shading(normals, top),
            np.full(alpha.shape, 0.1),
            alpha,
        ],
        axis=-1,
    )


def _pair(obj: Object, elevation_deg: float) -> list[np.ndarray]:
    """Left and top photographs of an orange object, the top light at 0.8 of the left's power."""
    left, top = _two_lights(elevation_deg)
    albedo = np.array([0.8, 0.6, 0.4])
    return [_photo(obj, left, albedo), _photo(obj, top, 0.8 * albedo)]


def _median_error_deg(built: Built, obj: Object) -> float:
    """Median angle between the shading normals of the built field and the truth, inside."""
    normals, alpha = obj
    recovered = shading_normals(built.shape.field)
    cosine = np.clip(np.sum(recovered * normals, axis=-1), -1.0, 1.0)
    return float(np.median(np.degrees(np.arccos(cosine[alpha >= 1.0]))))


@pytest.mark.parametrize(("name", "bound"), [("sphere", 3.0), ("torus", 1.0)])
def test_build_photo_rg_recovers_the_normals(name: str, bound: float) -> None:
    """Red from the left, green from the top at 30°: median error 2.6° (sphere), 0.6° (torus), from the 99.5th-percentile gains."""
    built = build_photo_rg([_rg_photo(OBJECTS[name], 30.0)], PhotoRGParams())
    assert _median_error_deg(built, OBJECTS[name]) <= bound


def test_build_photo_rg_with_exact_gains_is_exact_where_both_lights_reach() -> None:
    """With white_percentile 100 at 45° the lit, unambiguous part of the sphere comes back to 0.05° (median)."""
    built = build_photo_rg(
        [_rg_photo(OBJECTS["sphere"], 45.0)],
        PhotoRGParams(elevation_deg=45.0, white_percentile=100.0),
    )
    assert _median_error_deg(built, OBJECTS["sphere"]) <= 0.1
    assert built.report["gain_left"] == pytest.approx(0.9, abs=1e-3)
    assert built.report["gain_top"] == pytest.approx(0.7, abs=1e-3)


def test_build_photo_rg_of_a_sphere_points_like_dome_shape() -> None:
    """A photographed sphere gives dome_shape's outward field N = (p − o)/R (median difference ≤ 0.05)."""
    built = build_photo_rg([_rg_photo(OBJECTS["sphere"], 30.0)], PhotoRGParams())
    dome = decode_shape_map(dome_shape(N, N, 40.0))
    inside = OBJECTS["sphere"][1] >= 1.0
    difference = np.linalg.norm(built.shape.field - dome.field, axis=-1)[inside]
    assert np.median(difference) <= 0.05


@pytest.mark.parametrize(("name", "bound"), [("sphere", 1.5), ("torus", 1.0)])
def test_build_photo_pair_recovers_the_normals(name: str, bound: float) -> None:
    """Two photographs at 45°, lights of unequal power, coloured albedo: median error 1.2° (sphere), 0.6° (torus)."""
    built = build_photo_pair(_pair(OBJECTS[name], 45.0), PhotoPairParams(elevation_deg=45.0))
    assert _median_error_deg(built, OBJECTS[name]) <= bound


def _textured_albedo() -> np.ndarray:
    x, y = canvas_grid(N, N)
    return np.stack([np.full(x.shape, 0.8), 0.4 + 0.4 * x / N, 0.3 + 0.2 * y / N], axis=-1)


@pytest.mark.parametrize("lights", [FOUR_LIGHTS, THREE_LIGHTS], ids=["4 lights", "3 lights"])
@pytest.mark.parametrize("name", OBJECTS, ids=str)
def test_build_photometric_recovers_normals_and_albedo(
    name: str, lights: list[tuple[float, float, float]]
) -> None:
    """Textured albedo, 3 or 4 lights: median normal error ≤ 0.1° (0° measured) and the albedo to 1e-6 where the fit is clean."""
    albedo = _textured_albedo()
    photos = [_photo(OBJECTS[name], light, albedo) for light in lights]
    built = build_photometric(photos, PhotometricParams(light_dirs=lights))
    assert _median_error_deg(built, OBJECTS[name]) <= 0.1
    inside = OBJECTS[name][1] >= 1.0
    recovered = built.channels["light"][..., :3]
    assert np.median(np.abs(recovered - albedo)[inside]) <= 1e-6


@pytest.mark.parametrize("lights", [FOUR_LIGHTS, THREE_LIGHTS], ids=["4 lights", "3 lights"])
@pytest.mark.parametrize("name", OBJECTS, ids=str)
def test_build_photometric_tolerates_noise(
    name: str, lights: list[tuple[float, float, float]]
) -> None:
    """Gaussian noise of σ = 0.01 on grey photographs: median error ≤ 2° (0.8–1.2° measured)."""
    rng = np.random.default_rng(0)
    photos = [_photo(OBJECTS[name], light, np.full(3, 0.7)) for light in lights]
    for photo in photos:
        noise = rng.normal(0.0, 0.01, photo[..., :3].shape)
        photo[..., :3] = np.clip(photo[..., :3] + noise, 0.0, 1.0)
    built = build_photometric(photos, PhotometricParams(light_dirs=lights))
    assert _median_error_deg(built, OBJECTS[name]) <= 2.0


def test_build_photometric_dark_is_the_tinted_albedo() -> None:
    """The dark painting is the light one times shadow_tint, with the shape's alpha in both."""
    photos = [_photo(OBJECTS["sphere"], light, _textured_albedo()) for light in FOUR_LIGHTS]
    params = PhotometricParams(light_dirs=FOUR_LIGHTS, shadow_tint=(0.5, 0.25, 0.1))
    built = build_photometric(photos, params)
    light, dark = built.channels["light"], built.channels["dark"]
    np.testing.assert_allclose(dark[..., :3], light[..., :3] * [0.5, 0.25, 0.1])
    np.testing.assert_array_equal(light[..., 3], built.shape.alpha)
    np.testing.assert_array_equal(dark[..., 3], built.shape.alpha)


def test_photometric_params_normalise_the_directions() -> None:
    """Light directions are stored as unit vectors."""
    params = PhotometricParams(light_dirs=[(3.0, 0.0, 4.0), (0.0, 1.0, 1.0), (-1.0, -1.0, 2.0)])
    np.testing.assert_allclose(np.linalg.norm(params.light_dirs, axis=1), 1.0)
    assert params.light_dirs[0] == pytest.approx((0.6, 0.0, 0.8))


OFF_CENTRE = _sphere(40, 56, (36.5, 14.5), 9.0)
WHITE = np.ones(3)


def _builds_of_the_off_centre_sphere() -> dict[str, Built]:
    return {
        "rg": build_photo_rg([_rg_photo(OFF_CENTRE, 30.0)], PhotoRGParams()),
        "pair": build_photo_pair(_pair(OFF_CENTRE, 30.0), PhotoPairParams()),
        "photometric": build_photometric(
            [_photo(OFF_CENTRE, light, WHITE) for light in FOUR_LIGHTS],
            PhotometricParams(light_dirs=FOUR_LIGHTS),
        ),
    }


def test_photo_builders_keep_size_alpha_and_position() -> None:
    """An off-centre sphere on a transparent background: same size, alpha as given, nothing outside it, and the fitted dome centre where the sphere is (to 0.1 px)."""
    x, y = canvas_grid(56, 40)
    for name, built in _builds_of_the_off_centre_sphere().items():
        assert built.shape.shape == (40, 56), name
        np.testing.assert_array_equal(built.shape.alpha, OFF_CENTRE[1])
        outside = OFF_CENTRE[1] == 0.0
        np.testing.assert_array_equal(built.shape.field[outside], 0.0)
        inside = OFF_CENTRE[1] >= 1.0
        # a dome N = (p − o)/R: every pixel estimates o = p − R·N; their median is the centre
        centre_x = np.median((x - 9.0 * built.shape.field[..., 0])[inside])
        centre_y = np.median((y - 9.0 * built.shape.field[..., 1])[inside])
        np.testing.assert_allclose([centre_x, centre_y], [36.5, 14.5], atol=0.1, err_msg=name)
        for channel in built.channels.values():
            assert channel.shape == (40, 56, 4)
            np.testing.assert_array_equal(channel[outside], 0.0)


def test_photo_builders_leave_their_inputs_unchanged() -> None:
    """The photographs are not written to."""
    photos = [_photo(OFF_CENTRE, light, WHITE) for light in FOUR_LIGHTS]
    copies = [photo.copy() for photo in photos]
    build_photometric(photos, PhotometricParams(light_dirs=FOUR_LIGHTS))
    build_photo_pair(photos[:2], PhotoPairParams())
    build_photo_rg(photos[:1], PhotoRGParams())
    for photo, copy in zip(photos, copies, strict=True):
        np.testing.assert_array_equal(photo, copy)


def test_build_photo_rg_wants_one_image() -> None:
    """Two photographs for photo_rg are refused, naming images."""
    photo = _rg_photo(OFF_CENTRE, 30.0)
    with pytest.raises(BuildError, match=r"^images: expected exactly 1 image\(s\), got 2$"):
        build_photo_rg([photo, photo], PhotoRGParams())


def test_build_photo_rg_needs_both_lights() -> None:
    """A photograph without the green light is refused, naming the channel."""
    photo = _rg_photo(OFF_CENTRE, 30.0)
    photo[..., 1] = 0.0
    with pytest.raises(BuildError, match=r"^images\[0\] \(green\): is black inside the object"):
        build_photo_rg([photo], PhotoRGParams())


def test_build_photo_rg_needs_an_object() -> None:
    """A fully transparent photograph has nothing to measure."""
    photo = _rg_photo(OFF_CENTRE, 30.0)
    photo[..., 3] = 0.0
    with pytest.raises(BuildError, match=r"^images\[0\] \(red\): no pixel has alpha ≥ 0.5"):
        build_photo_rg([photo], PhotoRGParams())


def test_build_photo_pair_wants_two_images_of_one_size() -> None:
    """One photograph, or two of different sizes, are refused naming images / images[1]."""
    left, top = _pair(OFF_CENTRE, 30.0)
    with pytest.raises(BuildError, match=r"^images: expected exactly 2 image\(s\), got 1$"):
        build_photo_pair([left], PhotoPairParams())
    with pytest.raises(BuildError, match=r"^images\[1\]: is 55×40 px; images\[0\] is 56×40 px$"):
        build_photo_pair([left, top[:, :55].copy()], PhotoPairParams())


def test_build_photometric_wants_three_images() -> None:
    """Two photographs are too few for photometric stereo."""
    photos = [_photo(OFF_CENTRE, light, WHITE) for light in FOUR_LIGHTS[:2]]
    with pytest.raises(BuildError, match=r"^images: expected at least 3 image\(s\), got 2$"):
        build_photometric(photos, PhotometricParams(light_dirs=THREE_LIGHTS))


def test_build_photometric_wants_one_direction_per_image() -> None:
    """Three directions for four photographs are refused, naming params.light_dirs."""
    photos = [_photo(OFF_CENTRE, light, WHITE) for light in FOUR_LIGHTS]
    with pytest.raises(BuildError, match=r"^params\.light_dirs: 3 directions for 4 images"):
        build_photometric(photos, PhotometricParams(light_dirs=THREE_LIGHTS))


def test_build_photometric_wants_images_of_one_size() -> None:
    """A third photograph of another size is refused, naming images[2]."""
    photos = [_photo(OFF_CENTRE, light, WHITE) for light in THREE_LIGHTS]
    photos[2] = photos[2][:39]
    with pytest.raises(BuildError, match=r"^images\[2\]: is 56×39 px; images\[0\] is 56×40 px$"):
        build_photometric(photos, PhotometricParams(light_dirs=THREE_LIGHTS))


@pytest.mark.parametrize(
    ("dirs", "match"),
    [
        ([(1.0, 0.0, 1.0), (-1.0, 0.0, 1.0), (0.0, 0.0, 1.0)], "coplanar with the origin"),
        ([(1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (1.0, 1.0, 1.0)], "coplanar with the origin"),
        ([(0.0, 0.0, 1.0), (0.001, 0.0, 1.0), (0.0, 0.001, 1.0)], "condition number"),
        (
            [(1.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, -1.0, 1.0)],
            r"light_dirs\[1\] must point toward the camera",
        ),
        (
            [(1.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, -1.0, 1.0)],
            r"light_dirs\[1\] is the zero vector",
        ),
        ([(1.0, 0.0, 1.0), (0.0, 1.0, 1.0)], "at least 3 items"),
        ([(1.0, 0.0, 1.0), (0.0, math.inf, 1.0), (0.0, -1.0, 1.0)], "finite number"),
    ],
    ids=["coplanar", "collinear", "nearly parallel", "z = 0", "zero", "two", "infinite"],
)
def test_photometric_params_refuse_bad_directions(
    dirs: list[tuple[float, float, float]], match: str
) -> None:
    """Degenerate, backward, too few and non-finite directions are validation errors of light_dirs."""
    with pytest.raises(ValidationError, match=match) as error:
        PhotometricParams(light_dirs=dirs)
    assert "light_dirs" in str(error.value)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"elevation_deg": 0.0}, "elevation_deg"),
        ({"white_percentile": 101.0}, "white_percentile"),
        ({"gain": 2.0}, "Extra inputs are not permitted"),
    ],
)
def test_two_light_params_refuse_bad_values(fields: dict[str, object], match: str) -> None:
    """Out-of-range and unknown parameters are validation errors naming the field."""
    with pytest.raises(ValidationError, match=match):
        PhotoRGParams(**fields)
