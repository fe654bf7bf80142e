"""Uploaded images: decoded once, checked against their channel, kept as canonical PNG.

An upload is decoded by :func:`~server.storage.codecs.decode_image` (format sniffed from
the bytes, the pixel limit checked against the header before any pixel is decoded) and
re-encoded with :func:`~server.storage.codecs.encode_png`, so the stored blob is always
a PNG of the decoded pixels (16-bit PNGs stay 16-bit; JPEG and WebP become lossless
from then on) and equal pixels give equal blobs, stored once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.storage.blobs import blob_key
from server.storage.codecs import MAX_PIXELS, decode_image, encode_png

MAX_UPLOAD_BYTES = 32 << 20


class UploadTooLargeError(ValueError):
    """An upload of more bytes than allowed."""


class ChannelMismatchError(ValueError):
    """An image that does not fit its channel: wrong channel count or aspect ratio."""


@dataclass(frozen=True)
class Upload:
    """A decoded upload: its pixels (row 0 = top) and their canonical PNG."""

    array: np.ndarray
    png: bytes

    @property
    def key(self) -> str:
        """The blob key the PNG is stored under."""
        return blob_key(self.png)

    @property
    def size(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        rows, cols = self.array.shape[:2]
        return int(rows), int(cols)


def ingest_image(
    data: bytes, *, max_bytes: int = MAX_UPLOAD_BYTES, max_pixels: int = MAX_PIXELS
) -> Upload:
    """Decode uploaded bytes (PNG, JPEG or WebP) into an :class:`Upload`.

    Raises
    ------
    UploadTooLargeError
        If ``data`` has more than ``max_bytes`` bytes.
    ImageTooLargeError
        If the header declares more than ``max_pixels`` pixels (refused before decoding).
    UnsupportedFormatError
        If the bytes are not PNG, JPEG or WebP.
    ImageDecodeError
        If the bytes are empty, truncated or corrupt.
    """
    if len(data) > max_bytes:
        raise UploadTooLargeError(f"upload is {len(data)} bytes; the limit is {max_bytes} bytes")
    array = decode_image(data, max_pixels=max_pixels)
    array.flags.writeable = False
    return Upload(array, encode_png(array))


def image_channels(array: np.ndarray) -> int:
    """Channels of an image array: 1 for grey (rows, cols), else its last axis."""
    return 1 if array.ndim == 2 else int(array.shape[2])


def same_aspect(size: tuple[int, int], other: tuple[int, int]) -> bool:
    """Whether two ``(rows, cols)`` sizes have the same aspect ratio within one pixel.

    That is ``|c1/r1 − c2/r2| · max(r1, r2) ≤ 1``: resampling one to the other's grid
    stretches it by less than a pixel.
    """
    (r1, c1), (r2, c2) = size, other
    return abs(c1 * r2 - c2 * r1) <= min(r1, r2)


def check_channel(kind: str, array: np.ndarray, shape_size: tuple[int, int] | None) -> None:
    """Check that ``array`` can be the layer's ``kind`` channel.

    Channels are resampled to the shape map's grid (DESIGN.md §5), so their size may
    differ from it, but not their aspect ratio (that would stretch the image across
    the layer). A shape map needs RGB or RGBA pixels.

    Parameters
    ----------
    kind : str
        The channel kind.
    array : ndarray of shape (rows, cols) or (rows, cols, ch)
        The decoded image.
    shape_size : (rows, cols) or None
        The shape map's size to match, or None when there is nothing to match.

    Raises
    ------
    ChannelMismatchError
        Naming the sizes or channel counts involved.
    """
    channels = image_channels(array)
    if kind == "shape" and channels not in (3, 4):
        raise ChannelMismatchError(
            f"a shape map needs RGB or RGBA pixels (field in red and green, thickness in "
            f"blue, domain in alpha); this image has {channels} channel(s)"
        )
    if shape_size is not None:
        check_channel_size(kind, (int(array.shape[0]), int(array.shape[1])), shape_size)


def check_channel_size(kind: str, size: tuple[int, int], shape_size: tuple[int, int]) -> None:
    """Check that a ``kind`` channel of ``size = (rows, cols)`` fits a shape map of
    ``shape_size``: the same aspect ratio within a pixel (see :func:`check_channel`)."""
    if not same_aspect(size, shape_size):
        raise ChannelMismatchError(
            f"the {kind} image is {size[1]}×{size[0]} but the layer's shape map is "
            f"{shape_size[1]}×{shape_size[0]}: a channel may have another size (it is "
            "resampled to the shape map's) but must have the same aspect ratio"
        )
