"""Layered files made in the tests: PSDs through psd-tools, OpenRaster zips by hand."""

from __future__ import annotations

import io
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from PIL import Image
from psd_tools import PSDImage
from psd_tools.api.layers import Group, PixelLayer

from server.storage.codecs import encode_png

CANVAS = (48, 40)  # width, height


@dataclass(frozen=True)
class Painted:
    """A layer to write: name, top-left canvas pixel, RGBA pixels, visibility, opacity."""

    name: str
    x: int
    y: int
    pixels: np.ndarray
    visible: bool = True
    opacity: float = 1.0


def blob(rows: int, cols: int, rgb: tuple[int, int, int], seed: int = 0) -> np.ndarray:
    """An RGBA ellipse filling most of its rectangle, its colour varied pixel by pixel."""
    r, c = np.mgrid[0:rows, 0:cols]
    inside = ((r + 0.5 - rows / 2) / (0.45 * rows)) ** 2 + (
        (c + 0.5 - cols / 2) / (0.45 * cols)
    ) ** 2
    noise = np.random.default_rng(seed).integers(0, 40, (rows, cols, 3))
    image = np.zeros((rows, cols, 4), np.uint8)
    image[..., :3] = np.clip(np.array(rgb) + noise - 20, 0, 255)
    image[..., 3] = np.where(inside <= 1.0, 255, 0)
    return image


def paintings() -> list[Painted]:
    """Three visible layers (back to front) at distinct offsets, one half opaque, and a hidden one."""
    return [
        Painted("Sky blob", 2, 3, blob(20, 30, (40, 90, 200), 1)),
        Painted("Hidden", 0, 0, blob(10, 10, (0, 0, 0), 2), visible=False),
        Painted("Red ball", 20, 12, blob(16, 16, (220, 40, 30), 3), opacity=128 / 255),
        Painted("Leaf", 30, 25, blob(12, 14, (40, 180, 60), 4)),
    ]


def psd_bytes(
    layers: Sequence[Painted] = (), mode: str = "RGBA", hidden_group: bool = True
) -> bytes:
    """A PSD of ``layers`` (back to front), plus, if asked, a hidden group holding a layer."""
    psd = PSDImage.new(mode, CANVAS)
    for layer in layers:
        image = Image.fromarray(layer.pixels, "RGBA")
        made = PixelLayer.frompil(image, psd, layer.name, layer.y, layer.x)  # top, then left
        made.visible = layer.visible
        made.opacity = round(layer.opacity * 255)
        psd.append(made)
    if hidden_group:
        group = Group.new(psd, "Hidden group")
        inner = Image.fromarray(blob(8, 8, (255, 255, 0)), "RGBA")
        group.append(PixelLayer.frompil(inner, psd, "In hidden group", 5, 5))
        group.visible = False
    buffer = io.BytesIO()
    psd.save(buffer)
    return buffer.getvalue()


def ora_bytes(
    layers: Sequence[Painted] = (),
    *,
    stack_xml: str | None = None,
    extra: dict[str, bytes] | None = None,
    mimetype_first: bool = True,
) -> bytes:
    """An OpenRaster zip of ``layers`` (back to front; stack.xml lists them top first)."""
    entries = "\n".join(
        f'    <layer name="{layer.name}" src="data/{index}.png" x="{layer.x}" y="{layer.y}" '
        f'opacity="{layer.opacity}" visibility="{"visible" if layer.visible else "hidden"}"/>'
        for index, layer in reversed(list(enumerate(layers)))
    )
    width, height = CANVAS
    xml = stack_xml or (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<image version="0.0.5" w="{width}" '
        f'h="{height}">\n  <stack>\n{entries}\n  </stack>\n</image>\n'
    )
    members = {"stack.xml": xml.encode("utf-8")} if stack_xml != "" else {}
    members.update({f"data/{i}.png": encode_png(layer.pixels) for i, layer in enumerate(layers)})
    members.update(extra or {})
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        if mimetype_first:
            archive.writestr("mimetype", b"image/openraster", zipfile.ZIP_STORED)
        for name, data in members.items():
            archive.writestr(name, data, zipfile.ZIP_DEFLATED)
        if not mimetype_first:
            archive.writestr("mimetype", b"image/openraster", zipfile.ZIP_STORED)
    return buffer.getvalue()
