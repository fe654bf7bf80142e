"""Layered files (server/storage/layered.py): PSD and OpenRaster decoded into placed layers."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from psd_tools import PSDImage

from server.storage.bundle import write_bundle
from server.storage.codecs import encode_png
from server.storage.layered import (
    LayeredFileError,
    LayeredTooLargeError,
    read_layered,
    sniff_layered,
)
from tests.layered_files import CANVAS, Painted, blob, ora_bytes, paintings, psd_bytes


def _visible() -> list[Painted]:
    return [layer for layer in paintings() if layer.visible]


def _assert_layers_match(decoded, expected) -> None:
    assert [layer.name for layer in decoded] == [layer.name for layer in expected]
    assert [(layer.x, layer.y) for layer in decoded] == [(layer.x, layer.y) for layer in expected]
    for got, want in zip(decoded, expected, strict=True):
        np.testing.assert_array_equal(got.pixels, want.pixels)
        assert got.opacity == pytest.approx(want.opacity, abs=0.5 / 255)


@pytest.mark.parametrize("mode", ["RGBA", "RGB"])
def test_read_layered_psd_keeps_visible_pixel_layers_in_order_at_their_offsets(mode):
    """A PSD's visible pixel layers, back to front, with names, offsets, pixels and opacity
    (RGB mode stores alpha as a layer mask, which is applied)."""
    data = psd_bytes(paintings(), mode=mode)
    names = [layer.name for layer in PSDImage.open(io.BytesIO(data)).descendants()]
    assert "In hidden group" in names and "Hidden" in names  # the hidden ones are in the file
    decoded = read_layered(data)
    assert (decoded.kind, decoded.width, decoded.height) == ("psd", *CANVAS)
    _assert_layers_match(decoded.layers, _visible())


def test_read_layered_ora_keeps_visible_layers_back_to_front_at_their_offsets():
    """stack.xml lists the top layer first; the layers come back to front."""
    decoded = read_layered(ora_bytes(paintings()))
    assert (decoded.kind, decoded.width, decoded.height) == ("ora", *CANVAS)
    _assert_layers_match(decoded.layers, _visible())


def test_read_layered_ora_nested_stack_offsets_and_hides():
    """A nested stack's x, y move its layers, its opacity multiplies theirs, and a hidden
    stack hides them."""
    pixels = blob(8, 8, (10, 20, 30))
    xml = (
        '<image w="48" h="40"><stack>'
        '<stack x="5" y="6" opacity="0.5"><layer name="inner" src="a.png" x="1" y="2"/></stack>'
        '<stack visibility="hidden"><layer name="gone" src="a.png"/></stack>'
        '<layer name="bottom" src="a.png" x="0" y="0"/>'
        "</stack></image>"
    )
    decoded = read_layered(ora_bytes(stack_xml=xml, extra={"a.png": encode_png(pixels)}))
    assert [(layer.name, layer.x, layer.y, layer.opacity) for layer in decoded.layers] == [
        ("bottom", 0, 0, 1.0),
        ("inner", 6, 8, 0.5),
    ]


def test_read_layered_ora_widens_grey_and_16_bit_layers_to_8_bit_rgba():
    """A 16-bit grey layer becomes 8-bit RGBA (grey replicated, alpha 255)."""
    grey = np.full((6, 6), 65535 // 3, np.uint16)
    xml = '<image w="10" h="10"><stack><layer src="g.png"/></stack></image>'
    (layer,) = read_layered(ora_bytes(stack_xml=xml, extra={"g.png": encode_png(grey)})).layers
    assert layer.pixels.dtype == np.uint8 and layer.pixels.shape == (6, 6, 4)
    np.testing.assert_array_equal(layer.pixels[0, 0], [85, 85, 85, 255])


def test_sniff_layered_reads_bytes_not_names():
    """PSD by 8BPS, OpenRaster by its first member; a bundle or a PNG is neither."""
    bundle = io.BytesIO()
    from server.scene.model import Canvas, Document

    write_bundle(bundle, Document(id="d", canvas=Canvas(width=4, height=4)), {})
    assert sniff_layered(psd_bytes()) == "psd"
    assert sniff_layered(ora_bytes(paintings())) == "ora"
    assert sniff_layered(ora_bytes(paintings(), mimetype_first=False)) is None
    assert sniff_layered(bundle.getvalue()) is None
    assert sniff_layered(encode_png(blob(4, 4, (0, 0, 0)))) is None
    assert sniff_layered(b"PK\x03\x04 not a zip") is None


def _psd_with_canvas(width: int, height: int) -> bytes:
    data = bytearray(psd_bytes(hidden_group=False))
    struct.pack_into(">II", data, 14, height, width)
    return bytes(data)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (psd_bytes(hidden_group=False), "no pixel layer"),
        (psd_bytes([Painted("h", 0, 0, blob(6, 6, (1, 1, 1)), visible=False)]), "hidden"),
        (psd_bytes(paintings())[:300], "cannot read the PSD"),
        (b"8BPS\x00\x01", "truncated"),
        (ora_bytes(paintings(), stack_xml=""), "no stack.xml"),
        (ora_bytes(stack_xml="<image w='4' h='4'><stack/></image>"), "no pixel layer"),
        (ora_bytes(stack_xml="<image w='4'><stack/></image>"), "integer h"),
        (
            ora_bytes(stack_xml="<image w='4' h='4'><stack><layer src='x.png'/></stack></image>"),
            "not in the zip",
        ),
        (
            ora_bytes(
                stack_xml="<image w='4' h='4'><stack><layer src='x.png'/></stack></image>",
                extra={"x.png": b"GIF89a not a png"},
            ),
            "not a readable PNG",
        ),
        (ora_bytes(stack_xml='<!DOCTYPE x [<!ENTITY a "b">]><image w="4" h="4"/>'), "DOCTYPE"),
        (ora_bytes(stack_xml="<image w='4' h='4'><stack>"), "not XML"),
        (psd_bytes([Painted("far", 60, 5, blob(6, 6, (1, 1, 1)))]), "outside the 48×40 canvas"),
        (ora_bytes([Painted("above", 3, -6, blob(6, 6, (1, 1, 1)))]), "outside the 48×40 canvas"),
        (_psd_with_canvas(0, 10), "needs pixels"),
        (encode_png(blob(4, 4, (0, 0, 0))), "not a PSD"),
    ],
    ids=[
        "psd-no-pixel-layer",
        "psd-all-hidden",
        "psd-truncated",
        "psd-no-header",
        "ora-no-stack",
        "ora-empty-stack",
        "ora-no-height",
        "ora-missing-src",
        "ora-not-png",
        "ora-doctype",
        "ora-bad-xml",
        "psd-layer-outside",
        "ora-layer-outside",
        "psd-empty-canvas",
        "png",
    ],
)
def test_read_layered_refuses_bad_files_naming_the_problem(data, message):
    """Each bad file is a LayeredFileError whose message says what is wrong."""
    with pytest.raises(LayeredFileError, match=message):
        read_layered(data)


def test_read_layered_checks_the_canvas_before_decoding():
    """A PSD header declaring a huge canvas is refused from the header alone."""
    with pytest.raises(LayeredTooLargeError, match="canvas is 9000×9000"):
        read_layered(_psd_with_canvas(9000, 9000))
    with pytest.raises(LayeredTooLargeError, match="the limit is"):
        read_layered(psd_bytes(paintings()), max_pixels=40 * 40)


def test_read_layered_bounds_each_layer_and_their_sum():
    """A layer over max_layer_pixels and layers over max_total_pixels together are refused."""
    for data in (psd_bytes(paintings()), ora_bytes(paintings())):
        with pytest.raises(LayeredTooLargeError, match="'Sky blob' is 30×20"):
            read_layered(data, max_layer_pixels=500)
        with pytest.raises(LayeredTooLargeError, match="together"):
            read_layered(data, max_total_pixels=700)
