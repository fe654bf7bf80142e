"""Channel extraction (issue 6, item 5): a photo de-lit into light and dark paintings."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydantic import ValidationError

from server.scene.builders.base import BuildError, Built
from server.scene.builders.extract import (
    DARK_KEY,
    LIGHT_KEY,
    SHAPE_KEY,
    ExtractParams,
    extract_channels,
    extraction_document,
)
from server.scene.fields import dome_shape
from server.scene.model import DirectionalLight, Material, PointLight
from server.scene.render import render_document

SIZE = 64
SHAPE = dome_shape(SIZE, SIZE, 0.4 * SIZE)
ORIGINAL = PointLight(position=(0.1 * SIZE, 0.15 * SIZE, 0.3 * SIZE))
OTHER = DirectionalLight(direction=(0.7, 0.3, 0.6))
#: Inside the domain away from its anti-aliased edge.
INNER = SHAPE[..., 3] >= 1.0


def _rgba(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.ones(rgb.shape[:2] + (1,))], axis=-1)


def _texture() -> np.ndarray:
    """A light painting with colour varying across the dome."""
    x, y = np.meshgrid((np.arange(SIZE) + 0.5) / SIZE, (np.arange(SIZE) + 0.5) / SIZE)
    return _rgba(
        np.stack(
            [
                0.55 + 0.35 * np.sin(9 * x),
                0.45 + 0.3 * np.cos(7 * y),
                0.35 + 0.25 * np.sin(5 * (x + y)),
            ],
            axis=-1,
        )
    )


def _relit(
    params: ExtractParams, dark: np.ndarray, light: np.ndarray, lamp: PointLight | DirectionalLight
) -> np.ndarray:
    """The extraction document with these paintings rendered under ``lamp`` (straight RGBA)."""
    document = extraction_document(params, SIZE, SIZE)
    table = {SHAPE_KEY: SHAPE, DARK_KEY: dark, LIGHT_KEY: light}
    return render_document(document, table, lights=[lamp], method="walk").rgba


def _photo(params: ExtractParams, dark: np.ndarray, light: np.ndarray) -> np.ndarray:
    """The true paintings rendered under the original light and stored in 8 bits, like a PNG."""
    return np.rint(_relit(params, dark, light, params.light) * 255.0) / 255.0


def _error_255(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    return float(255.0 * np.abs(a[..., :3] - b[..., :3])[mask].mean())


@pytest.fixture(scope="module", params=[0.25, 0.5], ids=["k0.25", "k0.5"])
def photo_case(request: pytest.FixtureRequest) -> tuple[ExtractParams, np.ndarray, Built]:
    """A photo whose shadows keep k of the albedo (dark = k·light), and what it extracts to."""
    params = ExtractParams(light=ORIGINAL, dark_factor=request.param)
    light = _texture()
    photo = _photo(params, _rgba(request.param * light[..., :3]), light)
    return params, photo, extract_channels([photo, SHAPE], params)


def test_extract_channels_relit_under_the_original_light_reproduces_the_photo(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """Relit under the light the photo was taken under, the channels reproduce it (mean < 8/255; here < 0.01/255)."""
    _, _, built = photo_case
    assert built.report["mean_error_255"] < 8.0
    assert built.report["mean_error_255"] < 0.01
    assert built.report["clipped_px"] == 0.0


def test_extract_channels_report_matches_a_full_render(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """The reported error is what render_document shows for the extracted channels (walk, not the scan used inside)."""
    params, photo, built = photo_case
    relit = _relit(params, built.channels["dark"], built.channels["light"], params.light)
    covered = SHAPE[..., 3] > 0.0
    assert built.report["covered_px"] == np.count_nonzero(covered)
    assert _error_255(relit, photo, covered) == pytest.approx(
        built.report["mean_error_255"], abs=0.05
    )


def test_extract_channels_recovers_the_light_painting(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """Where the photo's model holds, the de-lit light painting is the true one up to the photo's 8-bit rounding (mean < 1.5/255)."""
    _, _, built = photo_case
    assert _error_255(built.channels["light"], _texture(), INNER) < 1.5


def test_extract_channels_relit_under_another_light_matches_the_truth(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """Under a light from elsewhere the channels look like the true paintings relit (mean < 1.5/255)."""
    params, _, built = photo_case
    light = _texture()
    truth = _relit(params, _rgba(params.dark_factor * light[..., :3]), light, OTHER)
    ours = _relit(params, built.channels["dark"], built.channels["light"], OTHER)
    assert _error_255(ours, truth, SHAPE[..., 3] > 0.0) < 1.5


def test_extract_channels_dark_is_the_factor_times_light(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """dark = k·light in colour, and both channels share the alpha."""
    params, _, built = photo_case
    light, dark = built.channels["light"], built.channels["dark"]
    assert_allclose(dark[..., :3], params.dark_factor * light[..., :3], rtol=0, atol=1e-15)
    assert_array_equal(dark[..., 3], light[..., 3])


def test_extract_channels_keeps_size_and_transparency(
    photo_case: tuple[ExtractParams, np.ndarray, Built],
) -> None:
    """Outputs have the input's size; alpha is 0 exactly where the shape's is, and values lie in [0, 1]."""
    _, _, built = photo_case
    assert built.shape.shape == (SIZE, SIZE)
    assert_array_equal(built.shape.alpha, SHAPE[..., 3])
    for channel in built.channels.values():
        assert channel.shape == (SIZE, SIZE, 4)
        assert channel.dtype == np.float64
        assert channel.min() >= 0.0 and channel.max() <= 1.0
        assert_array_equal(channel[..., 3] == 0.0, SHAPE[..., 3] == 0.0)


def test_extract_channels_clips_a_painted_dark_it_cannot_model() -> None:
    """Blue painted shadows (not k·light) are out of the model: pixels clip and are counted, the photo is still reproduced within 8/255."""
    params = ExtractParams(light=ORIGINAL)
    painted_dark = _rgba(np.broadcast_to(np.array([0.18, 0.12, 0.3]), (SIZE, SIZE, 3)))
    photo = _photo(params, painted_dark, _texture())
    built = extract_channels([photo, SHAPE], params)
    assert built.report["clipped_px"] > 100
    assert 0.1 < built.report["mean_error_255"] < 8.0


def test_extract_channels_subtracts_the_highlights() -> None:
    """With the photo's specular material given, highlights leave the light painting; ignored, they stay in it."""
    shiny = ExtractParams(light=ORIGINAL, material=Material(specular=0.6, shininess=20.0))
    light = _texture()
    photo = _photo(shiny, _rgba(0.25 * light[..., :3]), light)
    known = extract_channels([photo, SHAPE], shiny).channels["light"]
    unknown = extract_channels([photo, SHAPE], ExtractParams(light=ORIGINAL)).channels["light"]
    assert _error_255(known, light, INNER) < 1.5
    assert _error_255(unknown, light, INNER) > 3.0 * _error_255(known, light, INNER)


def test_extract_channels_opaque_photo_takes_the_shape_alpha() -> None:
    """A photo with no transparency (a real photograph): channel alpha is the shape's, the photo is reproduced, inputs are untouched."""
    params = ExtractParams(light=OTHER, ambient=0.1)
    photo = _rgba(np.random.default_rng(0).uniform(0.0, 0.2, (SIZE, SIZE, 3)))
    before = (photo.copy(), SHAPE.copy())
    built = extract_channels([photo, SHAPE], params)
    assert_array_equal(built.channels["light"][..., 3], SHAPE[..., 3])
    assert built.report["mean_error_255"] < 1e-6
    assert_array_equal(photo, before[0])
    assert_array_equal(SHAPE, before[1])


def test_extract_channels_reports_progress_to_the_end() -> None:
    """Progress fractions never go back and end at 1."""
    calls: list[tuple[float, str]] = []
    photo = _rgba(np.full((SIZE, SIZE, 3), 0.3))
    extract_channels([photo, SHAPE], ExtractParams(light=OTHER), lambda f, w: calls.append((f, w)))
    fractions = [f for f, _ in calls]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_extract_params_reads_json_lights() -> None:
    """An API user's JSON picks the light type by its kind and normalises a direction."""
    point = ExtractParams.model_validate_json(
        '{"light": {"kind": "point", "position": [8, 8, 40]}}'
    )
    sun = ExtractParams.model_validate_json(
        '{"light": {"kind": "directional", "direction": [0, 0, 2]}}'
    )
    assert isinstance(point.light, PointLight) and point.dark_factor == 0.25
    assert isinstance(sun.light, DirectionalLight) and sun.light.direction == (0.0, 0.0, 1.0)


def test_extract_params_refuses_a_light_below_the_canvas() -> None:
    """A directional light pointing away from the viewer is refused, naming the field."""
    with pytest.raises(ValidationError, match=r"light\.directional\.direction\n.*z > 0"):
        ExtractParams.model_validate({"light": {"kind": "directional", "direction": [1, 0, -1]}})


def test_extract_params_refuses_an_unknown_light_kind() -> None:
    """A light kind the model does not know is refused, naming the field."""
    with pytest.raises(ValidationError, match=r"light\n.*'spot'.*'point', 'directional'"):
        ExtractParams.model_validate({"light": {"kind": "spot", "position": [1, 2, 3]}})


@pytest.mark.parametrize("factor", [-0.1, 1.0])
def test_extract_params_refuses_a_dark_factor_outside_0_1(factor: float) -> None:
    """dark_factor must lie in [0, 1)."""
    with pytest.raises(ValidationError, match=r"dark_factor"):
        ExtractParams(light=OTHER, dark_factor=factor)


def test_extract_params_refuses_unknown_fields() -> None:
    """A misspelt parameter is an error, not ignored."""
    with pytest.raises(ValidationError, match=r"dark_fator\n.*Extra inputs"):
        ExtractParams.model_validate({"light": OTHER.model_dump(), "dark_fator": 0.3})


def test_extract_channels_refuses_one_image() -> None:
    """The photo alone is not enough."""
    with pytest.raises(BuildError, match=r"^images: expected exactly 2 image\(s\), got 1$"):
        extract_channels([SHAPE], ExtractParams(light=OTHER))


def test_extract_channels_refuses_mismatched_sizes() -> None:
    """The shape map must have the photo's size."""
    with pytest.raises(BuildError, match=r"^images\[1\]: is 24×32 px; images\[0\] is 64×64 px$"):
        extract_channels([SHAPE, dome_shape(32, 24, 10.0)], ExtractParams(light=OTHER))


def test_extract_channels_refuses_an_empty_domain() -> None:
    """A shape map with no pixel inside its domain (alpha < 0.5 everywhere) is refused."""
    faint = SHAPE.copy()
    faint[..., 3] = 0.4
    with pytest.raises(BuildError, match=r"^images\[1\]: the shape map's domain is empty"):
        extract_channels([SHAPE, faint], ExtractParams(light=OTHER))


def test_extract_channels_refuses_a_transparent_photo() -> None:
    """A photo with alpha 0 over the whole domain has nothing to de-light."""
    photo = np.zeros((SIZE, SIZE, 4))
    with pytest.raises(BuildError, match=r"^images\[0\]: the photo is transparent"):
        extract_channels([photo, SHAPE], ExtractParams(light=OTHER))
