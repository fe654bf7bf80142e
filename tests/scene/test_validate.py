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


def test_rgb_plane_for_render_is_float32_for_integer_images() -> None:
    """An 8-bit RGBA painting becomes RGB (alpha dropped): float64, or float32 for a
    render; a float64 painting stays float64 either way; grey is repeated into RGB."""
    rgba = np.array([[[255, 0, 51, 7]]], dtype=np.uint8)
    wide, narrow = rgb_plane(rgba, "p"), rgb_plane(rgba, "p", for_render=True)
    assert wide.dtype == np.float64 and narrow.dtype == np.float32
    assert wide.shape == narrow.shape == (1, 1, 3)
    assert_array_equal(wide, [[[1.0, 0.0, 0.2]]])
    assert_array_equal(narrow, np.array([[[1.0, 0.0, 0.2]]], np.float32))
    assert rgb_plane(rgba / 255.0, "p", for_render=True).dtype == np.float64
    grey = rgb_plane(np.array([[51]], np.uint8), "p", for_render=True)
    assert_array_equal(grey, np.full((1, 1, 3), 0.2, np.float32))
