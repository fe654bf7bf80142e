"""Shape-map decode/encode conventions and shading normals (DESIGN.md §1)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from server.scene.shapemap import decode_shape_map, encode_shape_map, shading_normals


def _random_shape(rows: int = 5, cols: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    field = rng.uniform(-1.0, 1.0, (rows, cols, 2))
    thickness = rng.uniform(0.0, 1.0, (rows, cols))
    alpha = rng.uniform(0.0, 1.0, (rows, cols))
    return field, thickness, alpha


def test_decode_gl_flips_green_into_scene_frame() -> None:
    """Red is N0 toward +x; green is N1 toward up, so the scene y component is −N1."""
    img = np.array([[[255, 0, 51, 255], [0, 255, 255, 0]]], dtype=np.uint8)
    shape = decode_shape_map(img)
    assert_allclose(shape.field, [[[1.0, 1.0], [-1.0, -1.0]]])
    assert_allclose(shape.thickness, [[0.2, 1.0]])
    assert_allclose(shape.alpha, [[1.0, 0.0]])


def test_decode_middle_codes_are_exactly_zero() -> None:
    """8-bit 127 and 128 both decode to no tilt (0.5 is not representable)."""
    img = np.array([[[127, 128, 0, 255], [128, 127, 0, 255]]], dtype=np.uint8)
    assert_array_equal(decode_shape_map(img).field, np.zeros((1, 2, 2)))


@pytest.mark.parametrize(
    ("bits", "dtype", "tol"), [(8, np.uint8, 1 / 255), (16, np.uint16, 1 / 65535)]
)
def test_encode_decode_round_trip(bits: int, dtype: type, tol: float) -> None:
    """decode(encode(x)) is within one code of x, in the encoded [0, 1] units."""
    field, thickness, alpha = _random_shape()
    before = field.copy()
    img = encode_shape_map(field, thickness, alpha, bits=bits)  # type: ignore[arg-type]
    assert img.dtype == dtype and img.shape == (5, 7, 4)
    shape = decode_shape_map(img)
    assert np.max(np.abs(shape.field - field)) / 2.0 <= tol
    assert np.max(np.abs(shape.thickness - thickness)) <= tol
    assert np.max(np.abs(shape.alpha - alpha)) <= tol
    assert_array_equal(field, before)


def test_decode_dx_is_gl_with_green_flipped() -> None:
    """Reading an image as normal_dx equals reading its green-inverted copy as normal_gl."""
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (4, 6, 4), dtype=np.uint8)
    flipped = img.copy()
    flipped[..., 1] = 255 - flipped[..., 1]
    dx = decode_shape_map(img, convention="normal_dx")
    gl = decode_shape_map(flipped, convention="normal_gl")
    assert_allclose(dx.field, gl.field, atol=1e-12)


def test_decode_painted_lit_left_flips_red() -> None:
    """Red = light from the left: a bright red pixel faces left (N0 = −1)."""
    img = np.array([[[255, 128, 0, 255]]], dtype=np.uint8)
    assert_allclose(decode_shape_map(img, convention="painted_lit_left").field, [[[-1.0, 0.0]]])


@pytest.mark.parametrize("convention", ["normal_gl", "normal_dx", "painted_lit_left"])
def test_encode_inverts_decode_per_convention(convention: str) -> None:
    """Each convention's encoder is the inverse of its decoder."""
    field, thickness, alpha = _random_shape()
    img = encode_shape_map(field, thickness, alpha, convention=convention, bits=16)  # type: ignore[arg-type]
    back = decode_shape_map(img, convention=convention)  # type: ignore[arg-type]
    assert_allclose(back.field, field, atol=2 / 65535)


def test_decode_blue_modes() -> None:
    """nz_signed reads b as (nz+1)/2, nz_unsigned as nz; thickness = clip(nz, 0, 1)."""
    img = np.array([[[128, 128, 0, 255], [128, 128, 255, 255]]], dtype=np.uint8)
    assert_allclose(decode_shape_map(img, blue="nz_signed").thickness, [[0.0, 1.0]])
    assert_allclose(decode_shape_map(img, blue="nz_unsigned").thickness, [[0.0, 1.0]])
    img[0, 0, 2] = 64
    assert_allclose(decode_shape_map(img, blue="nz_signed").thickness[0, 0], 0.0)
    assert_allclose(decode_shape_map(img, blue="nz_unsigned").thickness[0, 0], 64 / 255)


def test_decode_rgb_without_alpha_is_all_domain() -> None:
    """A 3-channel image has its whole rectangle as the domain."""
    img = np.full((2, 3, 3), 128, dtype=np.uint8)
    assert_array_equal(decode_shape_map(img).alpha, np.ones((2, 3)))


def test_decode_accepts_float_images() -> None:
    """Float images in [0, 1] decode like the integer codes they stand for."""
    img = np.array([[[1.0, 0.5, 0.25, 1.0]]], dtype=np.float32)
    assert_allclose(decode_shape_map(img).field, [[[1.0, 0.0]]])


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((4, 4), dtype=np.uint8), "rgba: expected \\(rows, cols, ch\\)"),
        (np.zeros((4, 4, 2), dtype=np.uint8), "rgba: expected 3 or 4 channels"),
        (np.zeros((4, 4, 4), dtype=np.int32), "rgba: dtype int32"),
        (np.full((2, 2, 4), np.nan), "rgba: contains NaN"),
        (np.full((2, 2, 4), 1.5), "rgba: float values"),
        (np.zeros((0, 3, 4), dtype=np.uint8), "rgba: image is empty"),
        ([[0, 0, 0, 0]], "rgba: expected a numpy array"),
    ],
)
def test_decode_rejects_bad_arrays(image: object, message: str) -> None:
    """Bad shape, dtype, values or emptiness raise ValueError naming the argument."""
    with pytest.raises(ValueError, match=message):
        decode_shape_map(image)  # type: ignore[arg-type]


def test_decode_rejects_unknown_convention() -> None:
    """Conventions are explicit; an unknown one is an error, not a guess."""
    with pytest.raises(ValueError, match="convention"):
        decode_shape_map(np.zeros((1, 1, 4), dtype=np.uint8), convention="normal_xyz")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="blue"):
        decode_shape_map(np.zeros((1, 1, 4), dtype=np.uint8), blue="depth")  # type: ignore[arg-type]


def test_encode_rejects_mismatched_planes() -> None:
    """thickness and alpha must match the field's (rows, cols)."""
    field, thickness, alpha = _random_shape()
    with pytest.raises(ValueError, match="thickness: expected shape"):
        encode_shape_map(field, thickness[:, :3], alpha)
    with pytest.raises(ValueError, match="field: contains NaN"):
        encode_shape_map(np.full_like(field, np.nan), thickness, alpha)


def test_shading_normals_closed_form() -> None:
    """n = (sN0, sN1, sqrt(1 − s²|N|²)) for |sN| ≤ 1."""
    field = np.array([[0.6, 0.0], [0.0, -0.8], [0.0, 0.0]])
    assert_allclose(shading_normals(field), [[0.6, 0.0, 0.8], [0.0, -0.8, 0.6], [0.0, 0.0, 1.0]])
    assert_allclose(shading_normals(field, 0.5)[0], [0.3, 0.0, np.sqrt(1 - 0.09)])


def test_shading_normals_clamp_and_normalise_long_vectors() -> None:
    """Where s²|N|² > 1 the root is 0 and the vector is normalised."""
    n = shading_normals(np.array([[1.0, 1.0]]))
    assert_allclose(n, [[np.sqrt(0.5), np.sqrt(0.5), 0.0]])


def test_shading_normals_reject_bad_s() -> None:
    """s must lie in (0, 1]."""
    with pytest.raises(ValueError, match="s: expected"):
        shading_normals(np.zeros((1, 2)), 0.0)


def _every_code(dtype: type) -> np.ndarray:
    """A (1, n, 4) image holding every code of ``dtype`` in each channel (reversed in
    green and alpha, so the channels differ)."""
    codes = np.arange(np.iinfo(dtype).max + 1, dtype=dtype)
    return np.stack([codes, codes[::-1], codes, codes[::-1]], axis=-1)[None]


def _elementwise(raw: np.ndarray) -> np.ndarray:
    """``2c − 1`` per sample, the middle codes 0: decode_shape_map's rule, written out."""
    top = np.iinfo(raw.dtype).max
    value = 2.0 * (raw.astype(np.float64) / top) - 1.0
    return np.where(np.abs(2 * raw.astype(np.int64) - top) <= 1, 0.0, value)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("convention", ["normal_gl", "normal_dx", "painted_lit_left"])
@pytest.mark.parametrize("blue", ["thickness", "nz_signed", "nz_unsigned"])
def test_decode_integer_codes_equal_the_elementwise_rule(dtype, convention, blue) -> None:
    """Every integer code decodes (through per-code tables) to exactly the value the
    per-sample rule gives, in every convention and blue mode; the input is unchanged."""
    img = _every_code(dtype)
    before = img.copy()
    shape = decode_shape_map(img, convention, blue)
    n0, n1 = _elementwise(img[..., 0]), _elementwise(img[..., 1])
    n0 = -n0 if convention == "painted_lit_left" else n0
    n1 = -n1 if convention == "normal_dx" else n1
    unit = img.astype(np.float64) / np.iinfo(dtype).max
    thickness = np.clip(_elementwise(img[..., 2]), 0, 1) if blue == "nz_signed" else unit[..., 2]
    assert shape.field.dtype == np.float64
    assert_array_equal(shape.field, np.stack([n0, -n1], axis=-1))
    assert_array_equal(shape.thickness, thickness)
    assert_array_equal(shape.alpha, unit[..., 3])
    assert_array_equal(img, before)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_decode_float32_is_the_float64_decode_rounded(dtype) -> None:
    """``dtype=float32`` (the renderers' form: half the bytes) gives the float64 decode
    to within float32's rounding (about 1e-7: ``2c − 1`` is computed in float32)."""
    img = _every_code(dtype)
    wide, narrow = decode_shape_map(img), decode_shape_map(img, dtype=np.float32)
    for name in ("field", "thickness", "alpha"):
        got = getattr(narrow, name)
        assert got.dtype == np.float32
        assert_allclose(got, getattr(wide, name), rtol=2**-24, atol=2**-23)


def test_decode_without_alpha_is_all_inside() -> None:
    """An RGB map's alpha is 1 everywhere, in the asked dtype."""
    img = np.zeros((2, 3, 3), np.uint8)
    shape = decode_shape_map(img, dtype=np.float32)
    assert shape.alpha.dtype == np.float32
    assert_array_equal(shape.alpha, np.ones((2, 3)))
