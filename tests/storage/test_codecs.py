"""Tests for server/storage/codecs.py: PNG/JPEG/WebP decoding, PNG encoding, files."""

import io
import os
import re
import struct
import time
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import png
import pytest
from numpy.testing import assert_array_equal
from PIL import Image

from server.storage.codecs import (
    ImageDecodeError,
    ImageEncodeError,
    ImageTooLargeError,
    UnsupportedFormatError,
    atomic_output,
    decode_bytes,
    decode_image,
    decode_png,
    encode_png,
    read_image_file,
    write_png_file,
)

DTYPES = [np.uint8, np.uint16]
SHAPES = [(2, 3), (2, 3, 3), (2, 3, 4)]


def _random(shape, dtype):
    return np.random.default_rng(0).integers(0, np.iinfo(dtype).max, shape, dtype, endpoint=True)


def _chunk(kind, body):
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _png(width, height, depth, color, idat):
    header = struct.pack(">IIBBBBB", width, height, depth, color, 0, 0, 0)
    ihdr, body, end = _chunk(b"IHDR", header), _chunk(b"IDAT", idat), _chunk(b"IEND", b"")
    return b"\x89PNG\r\n\x1a\n" + ihdr + body + end


def _chunk_types(data):
    types, position = [], 8
    while position < len(data):
        length, kind = struct.unpack_from(">I4s", data, position)
        types.append(kind)
        position += 12 + length
    return types


def _pypng(rows, **options):
    buffer = io.BytesIO()
    png.Writer(width=len(rows[0]) // options.pop("planes", 1), height=len(rows), **options).write(
        buffer, rows
    )
    return buffer.getvalue()


def _pillow(image, kind, **options):
    buffer = io.BytesIO()
    image.save(buffer, kind, **options)
    return buffer.getvalue()


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_encode_png_round_trips_exactly(dtype, shape):
    """decode_png(encode_png(a)) equals a in value, dtype and shape; a is unchanged."""
    array = _random(shape, dtype)
    before = array.copy()
    decoded = decode_png(encode_png(array))
    assert decoded.dtype == dtype and decoded.shape == shape
    assert_array_equal(decoded, array)
    assert_array_equal(array, before)


@pytest.mark.parametrize("dtype", DTYPES)
def test_encode_png_single_channel_reads_back_as_grey(dtype):
    """A (rows, cols, 1) array is written as grey and reads back as (rows, cols)."""
    array = _random((2, 3, 1), dtype)
    assert_array_equal(decode_png(encode_png(array)), array[..., 0])


@pytest.mark.parametrize("dtype", DTYPES)
def test_encode_png_is_deterministic(dtype):
    """Equal arrays give equal bytes, whatever their memory layout or byte order."""
    array = _random((4, 5, 4), dtype)
    same = [encode_png(array), encode_png(np.asfortranarray(array))]
    same.append(encode_png(array.astype(array.dtype.newbyteorder(">"))))
    assert same[0] == same[1] == same[2]


@pytest.mark.parametrize(("dtype", "depth"), [(np.uint8, 8), (np.uint16, 16)])
def test_encode_png_writes_only_image_chunks(dtype, depth):
    """The PNG holds IHDR, IDAT and IEND only (no time or text), at the dtype's bit depth."""
    data = encode_png(_random((2, 3, 4), dtype))
    assert set(_chunk_types(data)) == {b"IHDR", b"IDAT", b"IEND"}
    assert data[24] == depth


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int16, np.int32, np.bool_])
def test_encode_png_refuses_other_dtypes(dtype):
    """Floats, signed integers and booleans are refused, naming ``array``."""
    with pytest.raises(ImageEncodeError, match="^array: must have dtype uint8 or uint16") as info:
        encode_png(np.zeros((2, 3), dtype))
    assert info.value.argument == "array" and isinstance(info.value, ValueError)


@pytest.mark.parametrize("shape", [(3,), (2, 3, 2), (2, 3, 5), (0, 3), (2, 0, 4), (1, 2, 3, 4)])
def test_encode_png_refuses_other_shapes(shape):
    """Shapes other than (rows, cols[, 1|3|4]) with rows, cols >= 1 are refused."""
    with pytest.raises(ImageEncodeError, match="^array: must have"):
        encode_png(np.zeros(shape, np.uint8))


def test_encode_png_refuses_non_arrays():
    """A nested list is not an image."""
    with pytest.raises(ImageEncodeError, match="^array: must be a numpy.ndarray, got list"):
        encode_png([[0, 1]])


@pytest.mark.parametrize("depth", [8, 16])
def test_decode_png_row_zero_is_top(depth):
    """The first row of the file, written by pypng, is row 0 of the array."""
    top = 2**depth - 1
    rows = [[top, 0, 0, top] + [0] * 8, [0] * 12]
    decoded = decode_png(_pypng(rows, planes=4, alpha=True, greyscale=False, bitdepth=depth))
    assert decoded.shape == (2, 3, 4)
    assert_array_equal(decoded[0, 0], [top, 0, 0, top])
    assert decoded.sum() == 2 * top


def test_decode_png_palette_becomes_rgb():
    """A palette image decodes to the palette's RGB colours."""
    image = Image.new("P", (3, 2))
    image.putpalette([255, 0, 0, 0, 255, 0])
    image.putpixel((2, 0), 1)
    decoded = decode_png(_pillow(image, "PNG"))
    assert decoded.shape == (2, 3, 3)
    assert_array_equal(decoded[0], [[255, 0, 0], [255, 0, 0], [0, 255, 0]])


def test_decode_png_palette_with_transparency_becomes_rgba():
    """A palette image with a tRNS chunk decodes to RGBA."""
    image = Image.new("P", (2, 1))
    image.putpalette([10, 20, 30, 40, 50, 60])
    image.putpixel((1, 0), 1)
    decoded = decode_png(_pillow(image, "PNG", transparency=0))
    assert_array_equal(decoded, [[[10, 20, 30, 0], [40, 50, 60, 255]]])


@pytest.mark.parametrize("depth", [8, 16])
def test_decode_png_grey_alpha_becomes_rgba(depth):
    """Grey+alpha decodes to RGBA with the grey replicated."""
    data = _pypng([[7, 9, 8, 0]], planes=2, greyscale=True, alpha=True, bitdepth=depth)
    assert_array_equal(decode_png(data), [[[7, 7, 7, 9], [8, 8, 8, 0]]])


@pytest.mark.parametrize("depth", [8, 16])
def test_decode_png_colour_key_adds_alpha(depth):
    """A tRNS colour key on RGB becomes an alpha channel (0 on the key, opaque elsewhere)."""
    data = _pypng(
        [[1, 2, 3, 4, 5, 6]], planes=3, greyscale=False, bitdepth=depth, transparent=(1, 2, 3)
    )
    assert_array_equal(decode_png(data), [[[1, 2, 3, 0], [4, 5, 6, 2**depth - 1]]])


@pytest.mark.parametrize("depth", [1, 2, 4])
def test_decode_png_scales_low_bit_depths(depth):
    """Grey of 1, 2 or 4 bits decodes to uint8 with its maximum at 255."""
    decoded = decode_png(_pypng([[0, 2**depth - 1]], greyscale=True, bitdepth=depth))
    assert decoded.dtype == np.uint8
    assert_array_equal(decoded, [[0, 255]])


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", [(1, 1, 4), (5, 7, 3), (9, 17, 4)])
def test_decode_png_reads_interlaced(dtype, shape):
    """Adam7-interlaced files decode exactly (their size check follows the passes)."""
    array = _random(shape, dtype)
    rows = array.reshape(shape[0], -1).tolist()
    data = _pypng(
        rows,
        planes=shape[2],
        greyscale=False,
        alpha=shape[2] == 4,
        interlace=True,
        bitdepth=8 * dtype().itemsize,
    )
    assert_array_equal(decode_png(data), array)


def test_decode_png_refuses_other_formats():
    """Bytes without the PNG signature are refused."""
    with pytest.raises(ImageDecodeError, match="not a PNG"):
        decode_png(b"hello, world")


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.99])
def test_decode_png_refuses_truncated_data(dtype, keep):
    """A PNG cut anywhere (even just its IEND) is refused."""
    data = encode_png(_random((8, 8, 4), dtype))
    with pytest.raises(ImageDecodeError, match="truncated"):
        decode_png(data[: int(len(data) * keep)])


@pytest.mark.parametrize("dtype", DTYPES)
def test_decode_png_refuses_corrupt_chunks(dtype):
    """A flipped bit in the image data fails its CRC."""
    data = bytearray(encode_png(_random((8, 8, 4), dtype)))
    data[45] ^= 0x01
    with pytest.raises(ImageDecodeError, match="IDAT.*CRC"):
        decode_png(bytes(data))


@pytest.mark.parametrize("depth", [8, 16])
def test_decode_png_refuses_inflation_bombs(depth):
    """A 1x1 image whose IDAT inflates to 10 MB is refused."""
    with pytest.raises(ImageDecodeError, match="inflates to more"):
        decode_png(_png(1, 1, depth, 0, zlib.compress(bytes(10_000_000), 9)))


@pytest.mark.parametrize("mode", ["L", "RGB"])
def test_decode_image_sniffs_jpeg(mode):
    """JPEG bytes decode through Pillow to uint8 close to the source colour."""
    color = 90 if mode == "L" else (200, 90, 30)
    decoded = decode_image(_pillow(Image.new(mode, (4, 2), color), "JPEG", quality=95))
    assert decoded.dtype == np.uint8 and decoded.shape == (2, 4) + (() if mode == "L" else (3,))
    np.testing.assert_allclose(decoded, np.broadcast_to(color, decoded.shape), atol=3)


def test_decode_image_sniffs_webp():
    """Lossless WebP bytes decode exactly to RGBA uint8."""
    array = _random((2, 3, 4), np.uint8)
    data = _pillow(Image.fromarray(array), "WEBP", lossless=True, exact=True)
    assert_array_equal(decode_image(data), array)


def test_read_image_file_ignores_file_name(tmp_path):
    """The format comes from the bytes: a PNG named .jpg still decodes as PNG."""
    array = _random((2, 3), np.uint16)
    (tmp_path / "photo.jpg").write_bytes(encode_png(array))
    assert_array_equal(read_image_file(tmp_path / "photo.jpg"), array)


@pytest.mark.parametrize(
    ("data", "named"),
    [
        (b"hello, world", "unknown signature b'hello, w'"),
        (b"GIF89a\x01\x00", "GIF (signature b'GIF89a"),
        (b"BM\0\0", "BMP (signature b'BM"),
    ],
)
def test_decode_image_refuses_unknown_formats(data, named):
    """Other signatures are refused, naming what was found."""
    with pytest.raises(UnsupportedFormatError, match=re.escape(f"image format: {named}")):
        decode_image(data)


def test_decode_image_refuses_empty_data():
    """Zero bytes are not an image."""
    with pytest.raises(ImageDecodeError, match="empty"):
        decode_image(b"")


@pytest.mark.parametrize("kind", ["JPEG", "WEBP"])
def test_decode_image_refuses_truncated_pillow_formats(kind):
    """A JPEG or WebP cut in half is refused."""
    data = _pillow(Image.fromarray(_random((16, 16, 3), np.uint8)), kind)
    with pytest.raises(ImageDecodeError, match=f"cannot decode {kind}"):
        decode_image(data[: len(data) // 2])


def test_decode_image_refuses_huge_png_before_decoding():
    """An IHDR of 100000x100000 over a tiny body is refused at once, without allocating."""
    data = _png(100_000, 100_000, 8, 6, zlib.compress(bytes(100)))
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ImageTooLargeError, match="100000x100000"):
        decode_image(data)
    elapsed, (_, peak) = time.perf_counter() - start, tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert elapsed < 0.5 and peak < 1_000_000


@pytest.mark.parametrize("side", [8_000, 10_000, 60_000])
def test_decode_image_refuses_huge_jpeg_header(side):
    """A JPEG whose SOF declares side x side is refused, below and above Pillow's limits."""
    data = bytearray(_pillow(Image.new("RGB", (8, 8)), "JPEG"))
    sof = data.index(b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", side, side)
    with pytest.raises(ImageTooLargeError):
        decode_image(bytes(data))


@pytest.mark.parametrize("kind", ["PNG8", "PNG16", "JPEG", "WEBP"])
def test_decode_image_max_pixels_is_inclusive(kind):
    """A 2x3 image passes max_pixels=6 and is refused with max_pixels=5."""
    if kind.startswith("PNG"):
        data = encode_png(np.zeros((2, 3), np.uint8 if kind == "PNG8" else np.uint16))
    else:
        data = _pillow(Image.new("RGB", (3, 2)), kind)
    assert decode_image(data, max_pixels=6).shape[:2] == (2, 3)
    with pytest.raises(ImageTooLargeError, match="2 = 6 pixels; the limit is 5"):
        decode_image(data, max_pixels=5)


@pytest.mark.parametrize("max_pixels", [0, -1, 1.5, True])
def test_decode_image_refuses_bad_max_pixels(max_pixels):
    """max_pixels must be a positive integer."""
    with pytest.raises(ValueError, match="^max_pixels: must be a positive integer"):
        decode_image(encode_png(np.zeros((1, 1), np.uint8)), max_pixels=max_pixels)


@pytest.mark.parametrize("dtype", DTYPES)
def test_write_png_file_round_trips(tmp_path, dtype):
    """A written file reads back equal, replacing any old file and leaving no temporary."""
    path = tmp_path / "image.png"
    path.write_bytes(b"old")
    array = _random((3, 2, 4), dtype)
    write_png_file(path, array)
    assert_array_equal(read_image_file(path), array)
    assert [p.name for p in tmp_path.iterdir()] == ["image.png"]


def test_write_png_file_keeps_old_file_on_error(tmp_path):
    """An array that cannot be encoded leaves the old file as it was."""
    path = tmp_path / "image.png"
    path.write_bytes(b"old")
    with pytest.raises(ImageEncodeError):
        write_png_file(path, np.zeros((2, 2), np.float32))
    assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


def test_atomic_output_removes_temporary_on_error(tmp_path):
    """An error inside the block leaves neither the target nor a temporary file."""
    with pytest.raises(RuntimeError), atomic_output(tmp_path / "out.bin") as handle:
        handle.write(b"partial")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_atomic_output_gives_an_ordinary_file_mode(tmp_path: Path) -> None:
    """Files written atomically are readable like any other (0666 less the umask), not 0600."""
    mask = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "a.bin") as handle:
            handle.write(b"x")
    finally:
        os.umask(mask)
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o644


def test_decode_bytes_comes_from_the_header():
    """The estimate is the header's pixels times Pillow's, the array's and the encode's
    bytes; beyond max_pixels, or for bytes that are no image, it is the data's length."""
    data = encode_png(np.zeros((3, 5, 4), np.uint8))
    assert decode_bytes(data) == len(data) + 15 * (4 + 4 * 2)
    grey16 = encode_png(np.zeros((3, 5), np.uint16))
    assert decode_bytes(grey16) == len(grey16) + 15 * 1 * 2 * 4
    assert decode_bytes(data, max_pixels=14) == len(data)
    assert decode_bytes(b"GIF89a....") == 10


def test_pillow_decode_peak_is_near_the_array():
    """An 8-bit 3072² RGBA decode holds the array and a few strips in Python-visible
    memory, no whole tobytes copy beside it (np.array(image) held 2× the array)."""
    buffer = io.BytesIO()
    Image.new("RGBA", (3072, 3072), (1, 2, 3, 4)).save(buffer, format="PNG")
    tracemalloc.start()
    array = decode_image(buffer.getvalue())
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert array[0, 0].tolist() == [1, 2, 3, 4] and array.flags.writeable
    assert peak < array.nbytes + (12 << 20)
