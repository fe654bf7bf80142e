"""Image codecs: the only place image bytes become arrays and arrays become PNG bytes.

Arrays are row 0 = top (DESIGN.md §1), of dtype uint8 or uint16 and shape
``(rows, cols)`` (grey), ``(rows, cols, 3)`` (RGB) or ``(rows, cols, 4)`` (RGBA).
Formats are sniffed from the bytes, never from file names, and the pixel count
declared in a header is checked before any pixel data is decoded (DESIGN.md §10).
8-bit images go through Pillow; 16-bit PNGs go through pypng, because Pillow
cannot hold 16-bit RGB or RGBA.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
import tempfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import png
from PIL import Image

MAX_PIXELS = 40_000_000
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_COMPRESSION = 6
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
# Signatures recognised only to name them in the error message.
_OTHER_SIGNATURES = (
    (b"GIF87a", "GIF"),
    (b"GIF89a", "GIF"),
    (b"BM", "BMP"),
    (b"II*\x00", "TIFF"),
    (b"MM\x00*", "TIFF"),
    (b"\x00\x00\x01\x00", "ICO"),
    (b"8BPS", "PSD"),
    (b"%PDF", "PDF"),
    (b"<svg", "SVG"),
    (b"<?xml", "XML"),
)
# Pillow mode -> the mode the array is taken in (a tRNS chunk turns L and RGB into RGBA).
_PILLOW_MODES = {
    "1": "L",
    "L": "L",
    "P": "RGB",
    "RGB": "RGB",
    "RGBX": "RGB",
    "CMYK": "RGB",
    "YCbCr": "RGB",
    "LA": "RGBA",
    "La": "RGBA",
    "PA": "RGBA",
    "RGBA": "RGBA",
    "RGBa": "RGBA",
}
_PILLOW_FAILURES = (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error)


class ImageDecodeError(ValueError):
    """Bytes that cannot be decoded into an image (not an image, truncated, corrupt)."""


class ImageTooLargeError(ImageDecodeError):
    """An image whose header declares more pixels than allowed."""


class UnsupportedFormatError(ImageDecodeError):
    """Bytes whose signature is not PNG, JPEG or WebP."""


class ImageEncodeError(ValueError):
    """An array that cannot be written as PNG; ``argument`` names the offending parameter."""

    def __init__(self, argument: str, message: str) -> None:
        super().__init__(f"{argument}: {message}")
        self.argument = argument


class _PngHeader(NamedTuple):
    width: int
    height: int
    bit_depth: int
    color_type: int
    interlaced: bool


def decode_image(data: bytes, *, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Decode PNG, JPEG or WebP bytes, sniffing the format from the bytes.

    Parameters
    ----------
    data : bytes
        The encoded image.
    max_pixels : int, optional
        Largest ``rows * cols`` accepted; checked against the header before decoding.

    Returns
    -------
    ndarray of shape (rows, cols), (rows, cols, 3) or (rows, cols, 4)
        uint8, or uint16 for 16-bit PNGs; row 0 = top.

    Raises
    ------
    UnsupportedFormatError
        If the signature is not PNG, JPEG or WebP (the message names what it is).
    ImageTooLargeError
        If the header declares more than ``max_pixels`` pixels.
    ImageDecodeError
        If the data is empty, truncated or corrupt.
    ValueError
        If ``max_pixels`` is not a positive integer.
    """
    _check_max_pixels(max_pixels)
    kind = sniff_format(data)
    if kind == "PNG":
        return decode_png(data, max_pixels=max_pixels)
    return _decode_with_pillow(data, kind, max_pixels)


def sniff_format(data: bytes) -> str:
    """Return ``"PNG"``, ``"JPEG"`` or ``"WEBP"`` from the magic numbers of ``data``.

    Raises
    ------
    ImageDecodeError
        If ``data`` is empty.
    UnsupportedFormatError
        For any other signature; the message names it.
    """
    if not data:
        raise ImageDecodeError("data is empty: no image to decode")
    head = bytes(data[:16])
    if head.startswith(PNG_SIGNATURE):
        return "PNG"
    if head.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "WEBP"
    name = next((label for magic, label in _OTHER_SIGNATURES if head.startswith(magic)), None)
    shown = f"{name} (signature {head[:8]!r})" if name else f"unknown signature {head[:8]!r}"
    raise UnsupportedFormatError(f"unsupported image format: {shown}; expected PNG, JPEG or WebP")


def decode_png(data: bytes, *, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Decode PNG bytes, keeping 16-bit samples as uint16.

    Palette images become RGB (RGBA with a tRNS chunk), grey+alpha becomes RGBA with
    the grey replicated, a tRNS colour key adds an alpha channel, and bit depths
    below 8 are scaled to 0..255.

    Parameters
    ----------
    data : bytes
        The PNG file.
    max_pixels : int, optional
        Largest ``rows * cols`` accepted, checked against IHDR before decoding.

    Returns
    -------
    ndarray of shape (rows, cols), (rows, cols, 3) or (rows, cols, 4)
        uint16 if the PNG has bit depth 16, else uint8; row 0 = top.

    Raises
    ------
    ImageTooLargeError
        If IHDR declares more than ``max_pixels`` pixels.
    ImageDecodeError
        If ``data`` is not a PNG, is truncated (no IEND) or corrupt (a CRC mismatch, or
        image data that inflates to more than IHDR implies).
    ValueError
        If ``max_pixels`` is not a positive integer.
    """
    _check_max_pixels(max_pixels)
    header = _read_png_header(data)
    _check_pixels(header.width, header.height, max_pixels)
    _check_png_body(data, header)
    if header.bit_depth == 16:
        return _decode_png16(data, header)
    return _decode_with_pillow(data, "PNG", max_pixels)


def encode_png(array: np.ndarray) -> bytes:
    """Encode an array as PNG bytes, deterministically and without metadata chunks.

    Parameters
    ----------
    array : ndarray of shape (rows, cols) or (rows, cols, ch) with ch in {1, 3, 4}
        uint8 (8-bit PNG) or uint16 (16-bit PNG); row 0 = top. A single channel is
        written as grey and reads back as shape (rows, cols).

    Returns
    -------
    bytes
        The PNG file: only IHDR, IDAT and IEND chunks, so equal arrays give equal bytes.

    Raises
    ------
    ImageEncodeError
        If ``array`` is not an ndarray, has another dtype (floats included: quantise
        first), or has another shape.
    """
    pixels = _check_encodable(array)
    if pixels.dtype.itemsize == 2:
        return _encode_png16(pixels)
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG", compress_level=_PNG_COMPRESSION)
    return buffer.getvalue()


def read_image_file(path: str | os.PathLike[str], *, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Read and decode an image file; the format comes from its bytes, not its name.

    See Also
    --------
    decode_image : the decoding, its return value and its errors.
    """
    return decode_image(Path(path).read_bytes(), max_pixels=max_pixels)


def write_png_file(path: str | os.PathLike[str], array: np.ndarray) -> None:
    """Write ``array`` as a PNG file atomically: the file is old or new, never partial.

    See Also
    --------
    encode_png : the encoding and its errors (raised before the file is touched).
    """
    data = encode_png(array)
    with atomic_output(path) as handle:
        handle.write(data)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """Yield a binary file that replaces ``path`` only once the block succeeds.

    The data goes to a temporary file in the same folder, which is fsynced and then
    renamed over ``path`` with ``os.replace``; on any error it is removed. The new
    file gets the mode a plain ``open`` would give it (0666 less the umask), not the
    temporary file's private 0600.
    """
    target = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(target))
    descriptor, temp = tempfile.mkstemp(
        dir=folder, prefix=f".{os.path.basename(target)}.", suffix=".tmp"
    )
    try:
        os.fchmod(descriptor, 0o666 & ~_umask())
        with os.fdopen(descriptor, "wb") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)
        raise
    _fsync_folder(folder)


def _umask() -> int:
    # os.umask can only be read by setting it; put it straight back.
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_folder(folder: str) -> None:
    # Makes the rename itself durable; some platforms cannot open folders, which is harmless.
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def _check_max_pixels(max_pixels: int) -> None:
    if isinstance(max_pixels, bool) or not isinstance(max_pixels, int) or max_pixels < 1:
        raise ValueError(f"max_pixels: must be a positive integer, got {max_pixels!r}")


def _check_pixels(width: int, height: int, max_pixels: int) -> None:
    if width * height > max_pixels:
        raise ImageTooLargeError(
            f"image is {width}x{height} = {width * height} pixels; the limit is {max_pixels}"
        )


def _png_chunks(data: bytes) -> Iterator[tuple[bytes, bytes]]:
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


def _read_png_header(data: bytes) -> _PngHeader:
    if not bytes(data[:8]).startswith(PNG_SIGNATURE):
        raise ImageDecodeError("data is not a PNG (missing PNG signature)")
    kind, body = next(_png_chunks(data))
    if kind != b"IHDR" or len(body) != 13:
        raise ImageDecodeError("PNG does not start with a 13-byte IHDR chunk")
    width, height, depth, color, compression, filtering, interlace = struct.unpack(">IIBBBBB", body)
    if not (0 < width < 2**31 and 0 < height < 2**31):
        raise ImageDecodeError(f"PNG declares an invalid size {width}x{height}")
    if color not in _PNG_COLOR_TYPES or depth not in _PNG_COLOR_TYPES[color][1]:
        raise ImageDecodeError(f"PNG declares bit depth {depth} with colour type {color}")
    if compression != 0 or filtering != 0 or interlace not in (0, 1):
        raise ImageDecodeError("PNG declares an unknown compression, filter or interlace method")
    return _PngHeader(width, height, depth, color, interlace == 1)


def _png_raw_size(header: _PngHeader) -> int:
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


def _check_png_body(data: bytes, header: _PngHeader) -> None:
    """Refuse a PNG whose chunks are truncated or corrupt, or whose IDAT inflates too far.

    pypng would inflate a whole IDAT chunk at once, so a tiny image with a huge
    IDAT stream would be a decompression bomb; the inflation here is bounded.
    """
    limit = _png_raw_size(header)
    stream = b"".join(body for kind, body in _png_chunks(data) if kind == b"IDAT")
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


def _decode_png16(data: bytes, header: _PngHeader) -> np.ndarray:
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


def _decode_with_pillow(data: bytes, kind: str, max_pixels: int) -> np.ndarray:
    try:
        with Image.open(io.BytesIO(data), formats=[kind]) as image:
            _check_pixels(image.width, image.height, max_pixels)
            image.load()
            return _pillow_array(image)
    except ImageDecodeError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        # Pillow's own bomb check runs inside Image.open; its warning is an exception
        # only where warnings are errors, which is exactly when it must be mapped here.
        raise ImageTooLargeError(f"image is too large: {exc}") from exc
    except _PILLOW_FAILURES as exc:
        raise ImageDecodeError(f"cannot decode {kind} image: {exc}") from exc


def _pillow_array(image: Image.Image) -> np.ndarray:
    mode = _PILLOW_MODES.get(image.mode)
    if mode is None:
        raise ImageDecodeError(f"unsupported pixel mode {image.mode!r}")
    if "transparency" in image.info and mode in ("L", "RGB"):
        mode = "RGBA"
    converted = image if image.mode == mode else image.convert(mode)
    return np.array(converted, dtype=np.uint8)


def _check_encodable(array: np.ndarray) -> np.ndarray:
    if not isinstance(array, np.ndarray):
        raise ImageEncodeError("array", f"must be a numpy.ndarray, got {type(array).__name__}")
    if array.dtype.kind != "u" or array.dtype.itemsize not in (1, 2):
        raise ImageEncodeError(
            "array", f"must have dtype uint8 or uint16 (quantise first), got {array.dtype}"
        )
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[..., 0]
    if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] not in (3, 4)):
        raise ImageEncodeError(
            "array", f"must have shape (rows, cols) or (rows, cols, 1|3|4), got {array.shape}"
        )
    if array.shape[0] < 1 or array.shape[1] < 1 or max(array.shape[:2]) >= 2**31:
        raise ImageEncodeError("array", f"must have 1 to 2**31-1 rows and cols, got {array.shape}")
    return np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("="))


def _encode_png16(pixels: np.ndarray) -> bytes:
    rows, cols = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    writer = png.Writer(
        width=cols,
        height=rows,
        greyscale=channels == 1,
        alpha=channels == 4,
        bitdepth=16,
        compression=_PNG_COMPRESSION,
    )
    big_endian = pixels.astype(">u2").reshape(rows, cols * channels)
    buffer = io.BytesIO()
    writer.write_packed(buffer, (row.tobytes() for row in big_endian))
    return buffer.getvalue()
