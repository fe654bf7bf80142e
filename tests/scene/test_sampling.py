"""Bilinear, alpha-weighted and mip-mapped sampling on tiny arrays."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from server.scene.sampling import bilinear, masked_bilinear, mip_pyramid, sample_lod, wrap_uv

IMAGE = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]])  # asymmetric 2×3


def test_bilinear_hits_pixel_centres_exactly() -> None:
    """Pixel (row, col) is sampled at (col + 0.5, row + 0.5)."""
    x, y = np.meshgrid(np.arange(3) + 0.5, np.arange(2) + 0.5)
    assert_allclose(bilinear(IMAGE, x, y), IMAGE)


def test_bilinear_interpolates_and_clamps() -> None:
    """Between centres it interpolates; beyond the edge it clamps (or reads zeros)."""
    assert_allclose(bilinear(IMAGE, np.array([1.0, 2.0]), np.array([1.0, 1.0])), [2.0, 3.0])
    assert_allclose(bilinear(IMAGE, np.array([-5.0]), np.array([0.5])), [0.0])
    assert_allclose(bilinear(IMAGE, np.array([3.0]), np.array([0.5]), zero_outside=True), [1.0])


def test_masked_bilinear_ignores_masked_texels() -> None:
    """Texels with zero weight never leak into the sample."""
    mask = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    garbage = IMAGE.copy()
    garbage[:, 2] = 1000.0
    assert_allclose(masked_bilinear(garbage, mask, np.array([2.0]), np.array([0.5])), [1.0])
    assert_allclose(
        masked_bilinear(garbage, np.zeros((2, 3)), np.array([1.0]), np.array([1.0])), [0.0]
    )


def test_mip_pyramid_box_filters_down_to_one_texel() -> None:
    """Each level averages 2×2 blocks; odd sizes repeat their last row or column."""
    levels = mip_pyramid(np.arange(16.0).reshape(4, 4))
    assert [level.shape for level in levels] == [(4, 4), (2, 2), (1, 1)]
    assert_allclose(levels[1], [[2.5, 4.5], [10.5, 12.5]])
    assert_allclose(levels[2], [[7.5]])
    assert [level.shape for level in mip_pyramid(IMAGE)] == [(2, 3), (1, 2), (1, 1)]


def test_sample_lod_blends_levels() -> None:
    """LOD 0.5 is halfway between the full image and its first mip."""
    image = np.arange(16.0).reshape(4, 4)
    levels = mip_pyramid(image)
    u, v = np.array([0.125]), np.array([0.125])
    assert_allclose(sample_lod(levels, u, v, 0.0), [0.0])
    assert_allclose(sample_lod(levels, u, v, 1.0), [2.5])
    assert_allclose(sample_lod(levels, u, v, 0.5), [1.25])


def test_wrap_uv_mirrors_and_clamps() -> None:
    """Mirrored repeat folds coordinates back; clamp pins them to [0, 1]."""
    uv = np.array([-0.25, 0.25, 1.25, 2.5])
    assert_allclose(wrap_uv(uv, "mirror"), [0.25, 0.25, 0.75, 0.5])
    assert_allclose(wrap_uv(uv, "clamp"), [0.0, 0.25, 1.0, 1.0])
