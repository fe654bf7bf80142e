"""PNG structure checks and the 16-bit path (pypng), below :mod:`server.storage.codecs`.

Every PNG is checked chunk by chunk (CRCs, truncation, IDAT inflation bounded by what the
header declares) before any pixel is decoded, so a small file cannot inflate into a huge
image. Pillow cannot hold 16-bit RGB or RGBA, so 16-bit PNGs are read and written here.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import png

from server.storage.errors import ImageDecodeError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_COMPRESSION = 6


# Colour type -> (samples per pixel, allowed bit depths), PNG spec §11.2.2.
_PNG_COLOR_TYPES = {
    0: (1, (1, 2, 4, 8, 16)),
    2: (3, (8, 16)),
    3: (1, (1, 2, 4, 8)),
    4: (2, (8, 16)),
    6: (4, (8, 16)),
}
# Adam7 passes as (first col, first row, col step, row step), PNG spec §8.2.
_ADAM7 = (
    (0, 0, 8, 8),
    (4, 0, 8, 8),
    (0, 4, 4, 8),
    (2, 0, 4, 4),
    (0, 2, 2, 4),
    (1, 0, 2, 2),
    (0, 1, 1, 2),
)


class PngHeader(NamedTuple):
    width: int
    height: int
    bit_depth: int
    color_type: int
    interlaced: bool


def png_chunks(data: bytes) -> Iterator[tuple[bytes, bytes]]:
    """Yield ``(type, body)`` for each chunk up to IEND, refusing truncation and bad CRCs."""
    view = memoryview(data)
    position = len(PNG_SIGNATURE)
    while True:
        if position + 12 > len(data):
            raise ImageDecodeError("PNG is truncated (it ends before its IEND chunk)")
        length, kind = struct.unpack_from(">I4s", data, position)
        body_end = position + 8 + length
        if body_end + 4 > len(data):
            raise ImageDecodeError(f"PNG is truncated inside its {kind!r} chunk")
        (crc,) = struct.unpack_from(">I", data, body_end)
        if zlib.crc32(view[position + 4 : body_end]) != crc:
            raise ImageDecodeError(f"PNG chunk {kind!r} is corrupt (CRC mismatch)")
        yield kind, data[position + 8 : body_end]
        if kind == b"IEND":
            return
        position = body_end + 4


def read_png_header(data: bytes) -> PngHeader:
    if not bytes(data[:8]).startswith(PNG_SIGNATURE):
        raise ImageDecodeError("data is not a PNG (missing PNG signature)")
    kind, body = next(png_chunks(data))
    if kind != b"IHDR" or len(body) != 13:
        raise ImageDecodeError("PNG does not start with a 13-byte IHDR chunk")
    width, height, depth, color, compression, filtering, interlace = struct.unpack(">IIBBBBB", body)
    if not (0 < width < 2**31 and 0 < height < 2**31):
        raise ImageDecodeError(f"PNG declares an invalid size {width}x{height}")
    if color not in _PNG_COLOR_TYPES or depth not in _PNG_COLOR_TYPES[color][1]:
        raise ImageDecodeError(f"PNG declares bit depth {depth} with colour type {color}")
    if compression != 0 or filtering != 0 or interlace not in (0, 1):
        raise ImageDecodeError("PNG declares an unknown compression, filter or interlace method")
    return PngHeader(width, height, depth, color, interlace == 1)


def png_raw_size(header: PngHeader) -> int:
    """Bytes of filtered scanlines the header implies (one filter byte per row)."""
    samples = _PNG_COLOR_TYPES[header.color_type][0]
    passes = _ADAM7 if header.interlaced else ((0, 0, 1, 1),)
    total = 0
    for col0, row0, col_step, row_step in passes:
        cols = max(0, -(-(header.width - col0) // col_step))
        rows = max(0, -(-(header.height - row0) // row_step))
        if cols and rows:
            total += rows * (1 + -(-(cols * samples * header.bit_depth) // 8))
    return total


def check_png_body(data: bytes, header: PngHeader) -> None:
    """Refuse a PNG whose chunks are truncated or corrupt, or whose IDAT inflates too far.

    pypng would inflate a whole IDAT chunk at once, so a tiny image with a huge
    IDAT stream would be a decompression bomb; the inflation here is bounded.
    """
    limit = png_raw_size(header)
    stream = b"".join(body for kind, body in png_chunks(data) if kind == b"IDAT")
    if not stream:
        raise ImageDecodeError("PNG has no image data (no IDAT chunk)")
    inflater = zlib.decompressobj()
    total = 0
    try:
        while stream and total <= limit:
            total += len(inflater.decompress(stream, 1 << 20))
            stream = inflater.unconsumed_tail
        total += len(inflater.flush())
    except zlib.error as exc:
        raise ImageDecodeError(f"PNG image data is corrupt: {exc}") from exc
    if total > limit:
        raise ImageDecodeError("PNG image data inflates to more than its header declares")


def decode_png16(data: bytes, header: PngHeader) -> np.ndarray:
    try:
        width, height, rows, info = png.Reader(bytes=bytes(data)).read()
        flat = [np.asarray(row, dtype=np.uint16) for row in rows]
    except (png.Error, zlib.error, ValueError, EOFError, struct.error) as exc:
        raise ImageDecodeError(f"cannot decode 16-bit PNG: {exc}") from exc
    if len(flat) != height:
        raise ImageDecodeError(f"PNG holds {len(flat)} rows, its header declares {height}")
    pixels = np.stack(flat).reshape(height, width, info["planes"])
    transparent = info.get("transparent")
    if transparent is not None:
        opaque = np.any(pixels != np.asarray(transparent, dtype=np.uint16), axis=-1)
        alpha = np.where(opaque, np.uint16(65535), np.uint16(0))
        pixels = np.concatenate([pixels, alpha[..., np.newaxis]], axis=-1)
    if pixels.shape[-1] == 2:
        pixels = pixels[..., [0, 0, 0, 1]]
    if pixels.shape[-1] == 1:
        return pixels[..., 0].copy()
    return np.ascontiguousarray(pixels)


def encode_png16(pixels: np.ndarray) -> bytes:
    rows, cols = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    writer = png.Writer(
        width=cols,
        height=rows,
        greyscale=channels == 1,
        alpha=channels == 4,
        bitdepth=16,
        compression=PNG_COMPRESSION,
    )
    big_endian = pixels.astype(">u2").reshape(rows, cols * channels)
    buffer = io.BytesIO()
    writer.write_packed(buffer, (row.tobytes() for row in big_endian))
    return buffer.getvalue()
