"""Tests for server/storage/images.py: upload decoding and channel checks."""

from __future__ import annotations

import numpy as np
import pytest

from server.storage.codecs import ImageTooLargeError, encode_png
from server.storage.images import (
    ChannelMismatchError,
    UploadTooLargeError,
    check_channel,
    ingest_image,
    same_aspect,
)


@pytest.mark.parametrize(
    ("a", "b", "same"),
    [
        ((64, 64), (64, 64), True),
        ((64, 64), (128, 127), True),
        ((64, 64), (64, 66), False),
        ((10, 20), (20, 40), True),
        ((10, 20), (20, 20), False),
        ((1, 1), (3, 3), True),
    ],
)
def test_same_aspect(a, b, same):
    """Aspect ratios agree within one pixel at the larger size."""
    assert same_aspect(a, b) is same and same_aspect(b, a) is same


def test_ingest_keeps_16_bit():
    """A 16-bit PNG upload stays 16-bit, and its canonical PNG decodes to the same array."""
    array = np.arange(2 * 3 * 4, dtype=np.uint16).reshape(2, 3, 4) * 1000
    upload = ingest_image(encode_png(array))
    assert upload.array.dtype == np.uint16
    np.testing.assert_array_equal(upload.array, array)
    assert upload.size == (2, 3) and len(upload.key) == 64


def test_ingest_limits():
    """Too many bytes and too many pixels are refused with their own errors."""
    data = encode_png(np.zeros((20, 20, 3), np.uint8))
    with pytest.raises(UploadTooLargeError):
        ingest_image(data, max_bytes=10)
    with pytest.raises(ImageTooLargeError):
        ingest_image(data, max_pixels=399)


def test_check_channel():
    """A grey shape map and a painting of another aspect ratio are refused."""
    with pytest.raises(ChannelMismatchError, match="RGB or RGBA"):
        check_channel("shape", np.zeros((4, 4), np.uint8), None)
    with pytest.raises(ChannelMismatchError, match="aspect"):
        check_channel("dark", np.zeros((4, 8, 3), np.uint8), (4, 4))
    check_channel("dark", np.zeros((8, 8, 3), np.uint8), (4, 4))
