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
from typing import BinaryIO

import numpy as np
from PIL import Image

from server.storage._png import (
    PNG_COMPRESSION,
    PNG_SIGNATURE,
    check_png_body,
    decode_png16,
    encode_png16,
    read_png_header,
)
from server.storage.errors import (
    ImageDecodeError,
    ImageEncodeError,
    ImageTooLargeError,
    UnsupportedFormatError,
)

__all__ = [
    "MAX_PIXELS",
    "PNG_SIGNATURE",
    "ImageDecodeError",
    "ImageEncodeError",
    "ImageTooLargeError",
    "UnsupportedFormatError",
    "atomic_output",
    "decode_bytes",
    "decode_image",
    "decode_png",
    "encode_png",
    "read_image_file",
    "sniff_format",
    "write_png_file",
]

MAX_PIXELS = 40_000_000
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
_STRIP_BYTES = 4 << 20
_PILLOW_FAILURES = (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error)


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


def decode_bytes(data: bytes, *, max_pixels: int = MAX_PIXELS) -> int:
    """Bytes that decoding ``data`` (and re-encoding it, as an upload is) holds at its
    peak, from the header alone: nothing is decoded.

    Pillow's own pixels (4 bytes a pixel but for grey), the array and a copy while it is
    encoded again; 16-bit PNGs through pypng: rows, their stack and the big-endian copy.
    Bytes that are no image, or an image of more than ``max_pixels``, give ``len(data)``:
    decoding them fails at once.
    """
    try:
        kind = sniff_format(data)
        if kind == "PNG":
            header = read_png_header(data)
            pixels, wide = header.width * header.height, header.bit_depth == 16
            grey = header.color_type == 0
        else:
            with Image.open(io.BytesIO(data), formats=[kind]) as image:
                pixels, wide, grey = image.width * image.height, False, image.mode == "L"
    except (ImageDecodeError, UnsupportedFormatError, Image.DecompressionBombError, Warning):
        return len(data)
    except _PILLOW_FAILURES:
        return len(data)
    if pixels > max_pixels:
        return len(data)
    samples = 1 if grey else 4  # a tRNS chunk or a palette can add alpha: count it
    if wide:
        return len(data) + pixels * samples * 2 * 4
    return len(data) + pixels * ((1 if grey else 4) + samples * 2)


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
    header = read_png_header(data)
    _check_pixels(header.width, header.height, max_pixels)
    check_png_body(data, header)
    if header.bit_depth == 16:
        return decode_png16(data, header)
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
        return encode_png16(pixels)
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG", compress_level=PNG_COMPRESSION)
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
    return _copied_in_strips(converted, 1 if mode == "L" else len(mode))


def _copied_in_strips(image: Image.Image, channels: int) -> np.ndarray:
    # np.array(image) goes through image.tobytes(): a whole bytes copy beside Pillow's
    # pixels and the array (3x the image at peak; a 6300x6300 RGBA upload took 481 MB of
    # RSS). Copying strips of about 4 MiB into the array keeps the peak near 2x.
    rows, cols = image.height, image.width
    out = np.empty((rows, cols, channels) if channels > 1 else (rows, cols), np.uint8)
    step = max(1, _STRIP_BYTES // (cols * channels))
    for top in range(0, rows, step):
        bottom = min(rows, top + step)
        out[top:bottom] = np.asarray(image.crop((0, top, cols, bottom)), dtype=np.uint8)
    return out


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
