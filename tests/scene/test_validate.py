"""The shared argument checks and unit conversions (server/scene/_validate.py)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from server.scene._validate import lookup, render_dtype, to_unit, unit_table
from server.scene.compose import rgb_plane


@pytest.mark.parametrize(("dtype", "top"), [(np.uint8, 255), (np.uint16, 65535)])
@pytest.mark.parametrize("out", [np.float64, np.float32])
def test_to_unit_divides_by_the_top_code(dtype, top, out) -> None:
    """Integer codes become ``code / top`` in the asked float type."""
    image = np.array([[0, 1, top]], dtype=dtype)
    unit = to_unit(image, out)
    assert unit.dtype == out
    assert_array_equal(unit, np.array([[0, 1, top]], dtype=out) / out(top))


def test_render_dtype_is_float32_but_for_float64() -> None:
    """Integer and float32 images are held in float32; a float64 image stays float64."""
    for dtype, expected in (
        (np.uint8, np.float32),
        (np.uint16, np.float32),
        (np.float32, np.float32),
        (np.float64, np.float64),
    ):
        assert render_dtype(np.zeros((1, 1), dtype)) is expected


def test_lookup_equals_indexing_across_strips() -> None:
    """A table looked up strip by strip equals ``table[codes]``, into ``out`` too."""
    rng = np.random.default_rng(0)
    codes = rng.integers(0, 256, (2100, 600), dtype=np.uint8)  # several strips
    table = unit_table(np.dtype(np.uint8), np.float32)
    assert_array_equal(lookup(table, codes), table[codes])
    out = np.empty((2100, 600, 2), np.float32)
    lookup(table, codes, out[..., 1])
    assert_array_equal(out[..., 1], to_unit(codes, np.float32))


def test_rgb_plane_converts_only_colour_in_float32() -> None:
    """An 8-bit RGBA painting becomes float32 RGB (alpha dropped); a float64 one stays
    float64; grey is repeated into RGB."""
    rgba = np.array([[[255, 0, 51, 7]]], dtype=np.uint8)
    plane = rgb_plane(rgba, "p")
    assert plane.dtype == np.float32 and plane.shape == (1, 1, 3)
    assert_array_equal(plane, np.array([[[1.0, 0.0, 0.2]]], np.float32))
    assert rgb_plane(rgba / 255.0, "p").dtype == np.float64
    assert_array_equal(
        rgb_plane(np.array([[51]], np.uint8), "p"), np.full((1, 1, 3), 0.2, np.float32)
    )
