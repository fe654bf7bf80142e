"""Silhouette inflation (DESIGN.md §6): domes from masks, aligned with their input."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from pydantic import ValidationError

from server.scene.builders.base import BuildError, Built
from server.scene.builders.inflate import InflateParams, build_inflate
from server.scene.fields import disk_alpha
from server.scene.geometry import layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.model import Layer, Light, PointLight
from server.scene.shapemap import encode_shape_map

GREY = (0.6, 0.6, 0.6)


def _rgba(alpha: np.ndarray, rgb: tuple[float, float, float] = GREY) -> np.ndarray:
    image = np.empty(alpha.shape + (4,))
    image[..., :3] = rgb
    image[..., 3] = alpha
    return image


def _supersampled(
    rows: int, cols: int, inside: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> np.ndarray:
    """Anti-aliased coverage of ``inside(x, y)`` (scene coordinates), 8×8 samples a pixel."""
    factor = 8
    x, y = canvas_grid(cols * factor, rows * factor)
    hits = inside(x / factor, y / factor).astype(np.float64)
    return np.asarray(hits.reshape(rows, factor, cols, factor).mean(axis=(1, 3)))


def _heights(built: Built, light: Light) -> np.ndarray:
    """Exact front heights of the built shape map as one layer on a canvas of its size."""
    shape = built.shape
    layer = Layer(id="a", channels={"shape": "s"})
    encoded = encode_shape_map(shape.field, shape.thickness, shape.alpha, bits=16)
    geometry = layer_geometry(layer, {"s": encoded})
    rows, cols = shape.shape
    return layer_heights(geometry, layer.material, light, cols, rows).f0


def _plus(rows: int, cols: int) -> np.ndarray:
    """A plus sign: a shape that is neither convex nor a disk."""
    x, y = canvas_grid(cols, rows)
    bar = (np.abs(x - cols / 2) < 5) & (np.abs(y - rows / 2) < 18)
    return (bar | ((np.abs(y - rows / 2) < 5) & (np.abs(x - cols / 2) < 18))).astype(float)


@pytest.mark.parametrize("smoothing_px", [0.0, 1.5])
def test_inflate_disk_is_a_symmetric_dome(smoothing_px: float) -> None:
    """A disk inflates to the paraboloid dome: heights (exact walk, light over the centre)
    match their left-right, up-down and transposed mirrors within 1 px, peak at the centre
    (unsmoothed rim normals leave a top flat within 0.1 px) and follow (R² − ρ²)/(2R)
    within 1 px."""
    size, radius = 64, 24.0
    image = _rgba(disk_alpha(size, size, (32.0, 32.0), radius))
    built = build_inflate([image], InflateParams(smoothing_px=smoothing_px))
    f0 = _heights(built, PointLight(position=(32.0, 32.0, 200.0)))
    for mirror in (f0[:, ::-1], f0[::-1, :], f0.T):
        assert np.abs(f0 - mirror).max() <= 1.0
    assert f0[31:33, 31:33].max() >= f0.max() - (0.0 if smoothing_px else 0.1)
    x, y = canvas_grid(size, size)
    rho2 = (x - 32.0) ** 2 + (y - 32.0) ** 2
    inside = built.shape.alpha >= 0.5
    assert np.abs(f0 - (radius**2 - rho2) / (2 * radius))[inside].max() <= 1.0


@pytest.mark.parametrize("outline", ["ellipse", "L"])
def test_inflate_keeps_size_alignment_and_transparency(outline: str) -> None:
    """Off-centre outlines: same size, alpha equal to the input's, transparent pixels exactly
    transparent with no field or thickness, and the thickness peak inside the mask."""
    rows, cols = 40, 72
    if outline == "ellipse":
        alpha = _supersampled(
            rows, cols, lambda x, y: ((x - 50.3) / 17.0) ** 2 + ((y - 20.7) / 9.0) ** 2 <= 1.0
        )
    else:
        alpha = np.zeros((rows, cols))
        alpha[5:35, 8:18] = 1.0
        alpha[25:35, 8:40] = 1.0
    image = _rgba(alpha)
    before = image.copy()
    shape = build_inflate([image], InflateParams()).shape
    assert shape.shape == (rows, cols)
    assert_array_equal(shape.alpha, alpha)
    clear = alpha == 0.0
    assert np.all(shape.field[clear] == 0.0) and np.all(shape.thickness[clear] == 0.0)
    peak = np.unravel_index(np.argmax(shape.thickness), alpha.shape)
    assert alpha[peak] >= 0.5
    assert_array_equal(image, before)


def test_inflate_ellipse_is_centred_where_its_mask_is() -> None:
    """No pixel shift: the thickness-weighted centroid and the flattest point of the field
    of an off-centre ellipse lie within 0.5 px of the mask's centroid (50.3, 20.7); at the
    rim the field points outward."""
    rows, cols = 40, 72
    alpha = _supersampled(
        rows, cols, lambda x, y: ((x - 50.3) / 17.0) ** 2 + ((y - 20.7) / 9.0) ** 2 <= 1.0
    )
    shape = build_inflate([_rgba(alpha)], InflateParams()).shape
    x, y = canvas_grid(cols, rows)
    for weight in (alpha, shape.thickness):
        centroid = np.array([np.sum(weight * x), np.sum(weight * y)]) / np.sum(weight)
        assert np.abs(centroid - [50.3, 20.7]).max() <= 0.5
    inside = alpha >= 0.5
    flattest = np.argmin(np.where(inside, np.linalg.norm(shape.field, axis=-1), np.inf))
    assert np.hypot(x.flat[flattest] - 50.3, y.flat[flattest] - 20.7) <= 1.0
    outward = np.stack([(x - 50.3) / 17.0**2, (y - 20.7) / 9.0**2], axis=-1)
    outward /= np.linalg.norm(outward, axis=-1, keepdims=True)
    rim = inside & (alpha < 1.0)
    assert np.min(np.sum(shape.field * outward, axis=-1)[rim]) >= 0.8


def test_inflate_whole_image_slopes_off_its_edges() -> None:
    """An image without transparency is one rectangle: the image edge is its rim."""
    shape = build_inflate([_rgba(np.ones((16, 24)))], InflateParams()).shape
    assert shape.field[8, 0, 0] <= -0.5 and shape.field[8, -1, 0] >= 0.5
    assert shape.field[0, 12, 1] <= -0.5 and shape.field[-1, 12, 1] >= 0.5
    assert np.abs(shape.field[7:9, 11:13]).max() <= 0.1


def test_inflate_hairline_needs_no_solve() -> None:
    """A one-pixel line has no interior pixel: its field is the rim normal, no solve runs."""
    alpha = np.zeros((8, 12))
    alpha[4, 2:10] = 1.0
    built = build_inflate([_rgba(alpha)], InflateParams())
    assert built.report["solve_iterations"] == 0.0 and built.report["inside_px"] == 8.0
    assert_array_equal(built.shape.alpha, alpha)
    assert built.shape.field[4, 2, 0] < -0.5 and built.shape.field[4, 9, 0] > 0.5


def test_inflate_key_colour_becomes_transparent() -> None:
    """A red disk on flat green, keyed on green: background alpha 0, shape alpha 1."""
    disk = disk_alpha(32, 32, (16.0, 16.0), 10.0) >= 0.5
    image = _rgba(np.ones((32, 32)), (0.0, 1.0, 0.0))
    image[disk, :3] = (1.0, 0.0, 0.0)
    params = InflateParams(background="key", key_color=(0.0, 1.0, 0.0))
    alpha = build_inflate([image], params).shape.alpha
    assert_array_equal(alpha, disk.astype(float))


def test_inflate_key_ramp_and_input_alpha() -> None:
    """Keyed alpha ramps from tolerance over softness, times the input's alpha: key 0, a
    50 % red/green blend (distance √2/√3 · 0.5) (d − 0.1)/0.4, red 1, transparent red 0."""
    row = np.array([[0, 1, 0, 1], [0.5, 0.5, 0, 1], [1, 0, 0, 1], [1, 0, 0, 0]], float)
    params = InflateParams(background="key", key_color=(0, 1, 0), tolerance=0.1, softness=0.4)
    alpha = build_inflate([np.repeat(row[None], 4, axis=0)], params).shape.alpha
    blend = (0.5 * np.sqrt(2.0) / np.sqrt(3.0) - 0.1) / 0.4
    np.testing.assert_allclose(alpha, np.tile([0.0, blend, 1.0, 0.0], (4, 1)), atol=1e-12)


def test_inflate_detail_changes_only_the_inside() -> None:
    """detail > 0 changes the field only where alpha ≥ 0.5 (thickness and alpha untouched);
    detail = 0 ignores the colours; a bright spot bulges (the added field points away from
    it)."""
    size = 48
    alpha = disk_alpha(size, size, (24.0, 24.0), 20.0)
    x, y = canvas_grid(size, size)
    spot = np.exp(-((x - 24.0) ** 2 + (y - 24.0) ** 2) / 18.0)
    image = _rgba(alpha)
    image[..., :3] = (0.2 + 0.6 * spot)[..., None]
    plain = build_inflate([image], InflateParams()).shape
    assert_array_equal(plain.field, build_inflate([_rgba(alpha)], InflateParams()).shape.field)
    textured = build_inflate([image], InflateParams(detail=4.0)).shape
    inside = alpha >= 0.5
    assert_array_equal(textured.field[~inside], plain.field[~inside])
    assert_array_equal(textured.thickness, plain.thickness)
    assert_array_equal(textured.alpha, plain.alpha)
    added = textured.field - plain.field
    assert np.abs(added[inside]).max() >= 0.05
    assert added[24, 28, 0] > 0.0 and added[24, 20, 0] < 0.0 and added[28, 24, 1] > 0.0


def test_inflate_conservative_field_gives_one_solid_for_every_light() -> None:
    """With conservative=True the heights of a plus sign barely depend on the light
    (within 1 px), and its arms do not sink below the canvas; the plain Lumo field's
    heights change with the light."""
    alpha = _plus(48, 48)
    lights = [PointLight(position=(24.0, 24.0, 200.0)), PointLight(position=(-40.0, 10.0, 80.0))]
    spread = {}
    for conservative in (False, True):
        built = build_inflate([_rgba(alpha)], InflateParams(conservative=conservative))
        first, second = (_heights(built, light) for light in lights)
        spread[conservative] = float(np.abs(first - second).max())
        if conservative:
            assert min(first.min(), second.min()) >= -0.5
    assert spread[True] <= 1.0 < spread[False]


def test_inflate_conservative_disk_keeps_its_field() -> None:
    """A disk's harmonic field is already conservative: its conservative part is the same
    within 0.05 on average and 0.3 at the rim, where the height's data (−slope × distance)
    makes the height 0 on the silhouette itself."""
    alpha = disk_alpha(48, 48, (24.0, 24.0), 18.0)
    plain, conservative = (
        build_inflate([_rgba(alpha)], InflateParams(conservative=c)).shape.field
        for c in (False, True)
    )
    change = np.linalg.norm(plain - conservative, axis=-1)[alpha >= 0.5]
    assert change.mean() <= 0.05 and change.max() <= 0.3


def test_inflate_flatness_lowers_the_middle_not_the_rim() -> None:
    """flatness = 1 keeps |N| at the rim and shrinks it halfway in."""
    alpha = disk_alpha(48, 48, (24.0, 24.0), 20.0)
    round_, flat = (
        build_inflate([_rgba(alpha)], InflateParams(flatness=f)).shape.field for f in (0.0, 1.0)
    )
    magnitude = [np.linalg.norm(f, axis=-1) for f in (round_, flat)]
    assert abs(magnitude[1][24, 4] - magnitude[0][24, 4]) <= 1e-9
    assert magnitude[1][24, 14] <= 0.25 * magnitude[0][24, 14]


def test_inflate_reports_the_solve_and_progress() -> None:
    """The report names inside pixels, iterations and a small residual; progress rises
    from 0 to 1."""
    alpha = disk_alpha(40, 40, (20.0, 20.0), 15.0)
    calls: list[tuple[float, str]] = []
    built = build_inflate([_rgba(alpha)], InflateParams(), lambda f, what: calls.append((f, what)))
    assert built.report["inside_px"] == np.count_nonzero(alpha >= 0.5)
    assert built.report["solve_iterations"] >= 0 and built.report["residual"] <= 1e-5
    fractions = [f for f, _ in calls]
    assert fractions == sorted(fractions) and fractions[0] == 0.0 and fractions[-1] == 1.0


def test_inflate_large_disk_needs_few_iterations() -> None:
    """A 256² disk (≈ 31 000 unknowns, several multigrid levels) converges in ≤ 20
    iterations to the paraboloid field (p − o)/R within 0.02 away from the rim."""
    size, radius = 256, 100.0
    alpha = disk_alpha(size, size, (128.0, 128.0), radius)
    built = build_inflate([_rgba(alpha)], InflateParams())
    assert built.report["solve_iterations"] <= 20 and built.report["residual"] <= 1e-5
    x, y = canvas_grid(size, size)
    ideal = np.stack([(x - 128.0) / radius, (y - 128.0) / radius], axis=-1)
    deep = np.hypot(x - 128.0, y - 128.0) <= radius - 4.0
    assert np.abs(built.shape.field - ideal)[deep].max() <= 0.02


def test_inflate_ragged_mask_converges() -> None:
    """A 128² random mask (isolated pixels, one-pixel necks: coarse levels full of
    degenerate aggregates) still gives a finite field with |N| ≤ 1 and a small residual."""
    alpha = (np.random.default_rng(0).random((128, 128)) > 0.5).astype(float)
    built = build_inflate([_rgba(alpha)], InflateParams())
    assert built.report["residual"] <= 1e-5 and built.report["solve_iterations"] <= 20
    assert np.linalg.norm(built.shape.field, axis=-1).max() <= 1.0 + 1e-12
    assert_array_equal(built.shape.alpha, alpha)


def test_inflate_empty_mask_is_refused() -> None:
    """No pixel with alpha ≥ 0.5: a BuildError naming images[0]."""
    with pytest.raises(BuildError, match=r"^images\[0\]: no opaque pixel"):
        build_inflate([_rgba(np.full((8, 8), 0.4))], InflateParams())


def test_inflate_everything_keyed_out_is_refused() -> None:
    """A key that removes every pixel says so."""
    params = InflateParams(background="key", key_color=GREY)
    with pytest.raises(BuildError, match=r"no opaque pixel .*left after removing the key"):
        build_inflate([_rgba(np.ones((8, 8)))], params)


@pytest.mark.parametrize("count", [0, 2])
def test_inflate_wants_exactly_one_image(count: int) -> None:
    """Zero or two images: a BuildError naming images."""
    with pytest.raises(BuildError, match=r"^images: expected exactly 1 image\(s\), got"):
        build_inflate([_rgba(np.ones((4, 4)))] * count, InflateParams())


def test_inflate_malformed_image_is_refused() -> None:
    """An RGB array without alpha is refused by the shared input check."""
    with pytest.raises(BuildError, match=r"^images\[0\]: expected a \(rows, cols, 4\)"):
        build_inflate([np.ones((4, 4, 3))], InflateParams())


def test_inflate_key_without_colour_is_refused() -> None:
    """background='key' needs key_color."""
    with pytest.raises(ValidationError, match="key_color is required when background is 'key'"):
        InflateParams(background="key")


def test_inflate_colour_without_key_is_refused() -> None:
    """A key_color with background='alpha' is most likely a forgotten background='key'."""
    with pytest.raises(ValidationError, match="key_color is only used when background is 'key'"):
        InflateParams(key_color=(0.0, 1.0, 0.0))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("slope", 0.0, "greater than 0"),
        ("tolerance", 1.5, "less than or equal to 1"),
        ("key_color", (0.0, 2.0, 0.0), "less than or equal to 1"),
        ("detail_blur_px", 0.0, "greater than or equal to 0.5"),
        ("radius", 3.0, "Extra inputs are not permitted"),
    ],
)
def test_inflate_params_out_of_range_are_refused(field: str, value: object, message: str) -> None:
    """Out-of-range and unknown parameters are validation errors naming the problem."""
    with pytest.raises(ValidationError, match=message):
        InflateParams.model_validate({field: value})
