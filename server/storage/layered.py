"""Layered files from paint programs: PSD (psd-tools) and OpenRaster (zip + stack.xml + PNG).

:func:`read_layered` decodes one into its canvas size and its visible pixel layers, back to
front, each with its offset on the canvas, its name, its opacity and its pixels (8-bit
RGBA). Like every other upload (DESIGN.md §10) the format is sniffed from the bytes and
sizes are checked before pixels are decoded: the canvas and each layer from their headers
(PSD header and layer records, PNG IHDR), the sum over the layers as they are decoded.

What a layer keeps: a PSD layer's user mask (and vector mask, as psd-tools combines them)
multiplies its alpha; blend modes, clipping, fill opacity and layer effects are not read.
Group visibility hides every layer inside; an OpenRaster stack's offset moves its layers
and its opacity multiplies theirs.
"""

from __future__ import annotations

import io
import re
import struct
import xml.etree.ElementTree as ElementTree
import zipfile
import zlib
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from server.scene.artwork import ArtworkLayer
from server.scene.model import MAX_CANVAS_PX
from server.storage._png import read_png_header
from server.storage.codecs import MAX_PIXELS, ImageDecodeError, decode_png

LayeredKind = Literal["psd", "ora"]
ORA_MIMETYPE = b"image/openraster"
MAX_STACK_BYTES = 1 << 20
MAX_ORA_MEMBERS = 4096
_PSD_HEADER = struct.Struct(">4sH6xHIIHH")


class LayeredFileError(ValueError):
    """A PSD or OpenRaster file that cannot be read; the message names what is wrong."""


class LayeredTooLargeError(LayeredFileError):
    """A canvas or layer of more pixels than allowed (refused before decoding it)."""


@dataclass(frozen=True)
class LayeredFile:
    """A decoded layered file: ``kind``, the canvas ``width × height`` and its visible
    pixel layers, back to front."""

    kind: LayeredKind
    width: int
    height: int
    layers: list[ArtworkLayer]


def sniff_layered(data: bytes) -> LayeredKind | None:
    """``"psd"`` for bytes starting ``8BPS``, ``"ora"`` for a zip whose first member is
    ``mimetype`` holding ``image/openraster``; else None."""
    if data[:4] == b"8BPS":
        return "psd"
    if data[:4] != b"PK\x03\x04":
        return None
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            first = archive.infolist()[0]
            if first.filename != "mimetype" or first.file_size > 64:
                return None
            return "ora" if archive.read(first).strip() == ORA_MIMETYPE else None
    except (zipfile.BadZipFile, IndexError, OSError, ValueError, EOFError, RuntimeError):
        return None


def read_layered(
    data: bytes,
    *,
    max_pixels: int = MAX_PIXELS,
    max_layer_pixels: int | None = None,
    max_total_pixels: int = MAX_PIXELS,
) -> LayeredFile:
    """Decode a PSD or OpenRaster file (sniffed from ``data``).

    Parameters
    ----------
    data : bytes
        The file.
    max_pixels : int, optional
        Largest ``rows * cols`` of the canvas (and of each layer, unless given below).
    max_layer_pixels : int, optional
        Largest ``rows * cols`` of each layer (a tighter bound, for layers to be built on).
    max_total_pixels : int, optional
        Largest sum of the layers' pixels.

    Returns
    -------
    LayeredFile
        Layers with ``x, y`` the canvas pixel of their top-left pixel.

    Raises
    ------
    LayeredTooLargeError
        If the canvas, a layer or all layers together exceed the limits.
    LayeredFileError
        If ``data`` is neither format, is corrupt, has no visible pixel layer (the message
        says whether it has none at all), an OpenRaster file lacks ``stack.xml`` or names a
        missing or non-PNG image, or a layer lies wholly outside the canvas.
    """
    kind = sniff_layered(data)
    if kind is None:
        raise LayeredFileError("not a PSD (8BPS) or OpenRaster (zip with mimetype) file")
    budget = _Budget(max_pixels, max_layer_pixels or max_pixels, max_total_pixels)
    width, height, layers = _read_psd(data, budget) if kind == "psd" else _read_ora(data, budget)
    for layer in layers:
        rows, cols = layer.pixels.shape[:2]
        if layer.x >= width or layer.y >= height or layer.x + cols <= 0 or layer.y + rows <= 0:
            raise LayeredFileError(
                f"layer {layer.name!r} ({cols}×{rows} at x={layer.x}, y={layer.y}) lies "
                f"outside the {width}×{height} canvas"
            )
    return LayeredFile(kind, width, height, layers)


class _Budget:
    """The pixel limits: the canvas, each layer, and the layers' sum."""

    def __init__(self, max_pixels: int, max_layer_pixels: int, max_total_pixels: int) -> None:
        self.max_pixels = max_pixels
        self.max_layer_pixels = max_layer_pixels
        self.max_total_pixels = max_total_pixels
        self.left = max_total_pixels

    def canvas(self, width: int, height: int) -> None:
        if width < 1 or height < 1:
            raise LayeredFileError(f"the canvas is {width}×{height}: it needs pixels")
        if max(width, height) > MAX_CANVAS_PX or width * height > self.max_pixels:
            raise LayeredTooLargeError(
                f"the canvas is {width}×{height}; the limit is {MAX_CANVAS_PX} px a side and "
                f"{self.max_pixels} pixels"
            )

    def layer(self, name: str, width: int, height: int) -> None:
        if width * height > self.max_layer_pixels:
            raise LayeredTooLargeError(
                f"layer {name!r} is {width}×{height} = {width * height} pixels; "
                f"the limit is {self.max_layer_pixels}"
            )
        self.left -= width * height
        if self.left < 0:
            raise LayeredTooLargeError(
                f"the layers have more than {self.max_total_pixels} pixels together"
            )


def _read_psd(data: bytes, budget: _Budget) -> tuple[int, int, list[ArtworkLayer]]:
    # imported here: psd-tools takes a while to import and only imports need it
    from psd_tools import PSDImage

    if len(data) < _PSD_HEADER.size:
        raise LayeredFileError("the PSD is truncated (no complete header)")
    _, version, _, height, width, _, _ = _PSD_HEADER.unpack_from(data)
    if version not in (1, 2):
        raise LayeredFileError(f"unknown PSD version {version} (1: PSD, 2: PSB)")
    budget.canvas(width, height)
    try:
        psd = PSDImage.open(io.BytesIO(data))
        pixel = [layer for layer in psd.descendants() if layer.kind == "pixel"]
        visible = [layer for layer in pixel if layer.is_visible() and layer.has_pixels()]
        layers = [_psd_layer(layer, budget) for layer in visible]
    except LayeredFileError:
        raise
    except Exception as error:  # psd-tools raises many kinds on a damaged file
        raise LayeredFileError(f"cannot read the PSD: {type(error).__name__}: {error}") from error
    if not pixel:
        raise LayeredFileError(
            "the PSD has no pixel layer (text, shape and smart object layers are not read)"
        )
    if not layers:
        raise LayeredFileError("every pixel layer of the PSD is hidden or empty")
    return width, height, layers


def _psd_layer(layer: Any, budget: _Budget) -> ArtworkLayer:
    """One PSD pixel layer (psd-tools' ``PixelLayer``): its pixels with the mask applied."""
    name = str(layer.name)
    budget.layer(name, int(layer.width), int(layer.height))
    image = layer.topil()
    if image is None:
        raise LayeredFileError(f"layer {name!r} has no pixel data")
    rgba = np.array(image.convert("RGBA"), dtype=np.uint8)
    if layer.has_mask() and not layer.mask.disabled:
        mask = layer.mask.topil(layer_sized=True)
        if mask is not None:
            coverage = np.asarray(mask.convert("L"), dtype=np.uint16)
            rgba[..., 3] = (rgba[..., 3] * coverage + 127) // 255
    return ArtworkLayer(name, int(layer.left), int(layer.top), rgba, int(layer.opacity) / 255.0)


def _read_ora(data: bytes, budget: _Budget) -> tuple[int, int, list[ArtworkLayer]]:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = _ora_members(archive)
            image = _stack_xml(archive, members)
            width, height = _int_attr(image, "w"), _int_attr(image, "h")
            budget.canvas(width, height)
            stack = image.find("stack")
            if stack is None:
                raise LayeredFileError("stack.xml has no <stack> in its <image>")
            found = list(_ora_walk(stack, 0, 0, 1.0))
            if not found:
                raise LayeredFileError("the OpenRaster file has no pixel layer")
            layers = [_ora_layer(archive, members, entry, budget) for entry in found if entry[4]]
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, RuntimeError) as error:
        raise LayeredFileError(f"cannot read the OpenRaster zip: {error}") from error
    if not layers:
        raise LayeredFileError("every layer of the OpenRaster file is hidden")
    return width, height, layers[::-1]  # stack.xml lists the top layer first


def _ora_members(archive: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    infos = archive.infolist()
    if len(infos) > MAX_ORA_MEMBERS:
        raise LayeredFileError(
            f"the OpenRaster zip has {len(infos)} members; at most {MAX_ORA_MEMBERS}"
        )
    return {info.filename: info for info in infos}


def _stack_xml(archive: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo]) -> Any:
    info = members.get("stack.xml")
    if info is None:
        raise LayeredFileError("the OpenRaster file has no stack.xml")
    if info.file_size > MAX_STACK_BYTES:
        raise LayeredFileError(f"stack.xml is {info.file_size} bytes; at most {MAX_STACK_BYTES}")
    text = archive.read(info)[: MAX_STACK_BYTES + 1]
    if re.search(rb"<!(DOCTYPE|ENTITY)", text):
        raise LayeredFileError("stack.xml must not declare a DOCTYPE or entities")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise LayeredFileError(f"stack.xml is not XML: {error}") from error
    if root.tag != "image":
        raise LayeredFileError(f"stack.xml's root is <{root.tag}>, not <image>")
    return root


def _int_attr(element: Any, name: str, default: int | None = None) -> int:
    raw = element.get(name)
    if raw is None and default is not None:
        return default
    try:
        return int(raw)
    except (TypeError, ValueError) as error:
        raise LayeredFileError(
            f"stack.xml: <{element.tag}> needs an integer {name}, got {raw!r}"
        ) from error


def _opacity(element: Any) -> float:
    raw = element.get("opacity", "1")
    try:
        value = float(raw)
    except ValueError as error:
        raise LayeredFileError(f"stack.xml: opacity {raw!r} is not a number") from error
    if not 0.0 <= value <= 1.0:
        raise LayeredFileError(f"stack.xml: opacity {raw!r} is not in [0, 1]")
    return value


_OraEntry = tuple[str, str, int, int, bool, float]


def _ora_walk(stack: Any, x: int, y: int, opacity: float, visible: bool = True) -> Any:
    """``(name, src, x, y, visible, opacity)`` of each layer under ``stack``, top first."""
    for child in stack:
        shown = visible and child.get("visibility", "visible") != "hidden"
        left, top = x + _int_attr(child, "x", 0), y + _int_attr(child, "y", 0)
        alpha = opacity * _opacity(child)
        if child.tag == "stack":
            yield from _ora_walk(child, left, top, alpha, shown)
        elif child.tag == "layer":
            src = child.get("src")
            if not src:
                raise LayeredFileError("stack.xml: a <layer> has no src")
            yield child.get("name", ""), src, left, top, shown, alpha


def _ora_layer(
    archive: zipfile.ZipFile,
    members: dict[str, zipfile.ZipInfo],
    entry: _OraEntry,
    budget: _Budget,
) -> ArtworkLayer:
    name, src, x, y, _, opacity = entry
    info = members.get(src)
    if info is None:
        raise LayeredFileError(f"layer {name!r}: stack.xml names {src!r}, which is not in the zip")
    if info.file_size > _png_bound(budget.max_layer_pixels):
        raise LayeredTooLargeError(
            f"layer {name!r} ({src}) is {info.file_size} bytes, more than a PNG of "
            f"{budget.max_layer_pixels} pixels can need"
        )
    data = archive.read(info)
    try:
        header = read_png_header(data)
        budget.layer(name, header.width, header.height)  # from IHDR, before decoding
        pixels = decode_png(data, max_pixels=budget.max_layer_pixels)
    except ImageDecodeError as error:
        raise LayeredFileError(f"layer {name!r} ({src}) is not a readable PNG: {error}") from error
    return ArtworkLayer(name, x, y, _rgba8(pixels), opacity)


def _png_bound(max_pixels: int) -> int:
    """The most bytes a PNG of ``max_pixels`` pixels needs: 16-bit RGBA stored without
    compression, a filter byte per row (at most one per pixel), deflate's stored blocks
    (5 bytes per 64 KiB) and room for the chunks."""
    raw = 9 * max_pixels
    return raw + raw // 8192 + (1 << 20)


def _rgba8(pixels: np.ndarray) -> np.ndarray:
    """A decoded PNG (grey, RGB or RGBA; 8 or 16 bits) as 8-bit RGBA."""
    if pixels.dtype == np.uint16:
        pixels = ((pixels.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[..., None], 3, axis=2)
    if pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.full(pixels.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(pixels, dtype=np.uint8)
