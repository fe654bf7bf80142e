"""An artwork as a layer (DESIGN.md §5–6): its shape map by inflation, the artwork its colour.

DESIGN §6 makes silhouette inflation the default shape map of an uploaded artwork that
comes with nothing else. The artwork itself becomes the layer's ``albedo`` channel: one
painting, which DESIGN §4 shades as ``light = albedo`` and ``dark = albedo · shadow_tint``
(``dark`` and ``light`` are a pair of paintings, in light and in shadow, which one artwork
is not). A layered file (PSD, OpenRaster) is a list of such artworks at their offsets:
:func:`layered_document` makes one document of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from server.scene.builders.base import MIN_SIDE_PX, BuildError, as_rgba, output_image
from server.scene.builders.registry import BUILDERS
from server.scene.model import MAX_LAYERS, Canvas, Document, Layer, Material, Placement, PointLight

#: the channel an artwork is stored as, and the builder of its shape map
ARTWORK_CHANNEL = "albedo"
ARTWORK_BUILDER = "inflate"


class ArtworkError(ValueError):
    """A layer of a layered file that cannot become a layer; the message names it."""


def inflated_shape(artwork: np.ndarray) -> np.ndarray:
    """The shape map of an artwork: ``inflate`` with its default parameters.

    Parameters
    ----------
    artwork : ndarray of shape (rows, cols[, ch])
        Grey, grey + alpha, RGB or RGBA; uint8, uint16 or float in [0, 1]. The domain is
        its alpha (no alpha: the whole rectangle).

    Returns
    -------
    ndarray of shape (rows, cols, 4), uint16
        The shape map in the builders' encoding (normal_gl, thickness in blue).

    Raises
    ------
    BuildError
        If the artwork is under 4 px a side or has no pixel with alpha ≥ 0.5.
    """
    builder = BUILDERS[ARTWORK_BUILDER]
    built = builder.build([as_rgba(artwork)], builder.params())
    return output_image(built, "shape")


@dataclass(frozen=True)
class ArtworkLayer:
    """One pixel layer of a layered file.

    name : str
        The layer's name in the file.
    x, y : int
        Canvas pixel of the layer's top-left pixel (its column and row offsets).
    pixels : ndarray of shape (rows, cols, 4), uint8
        RGBA, straight alpha, row 0 = top.
    opacity : float
        The layer's opacity in [0, 1].
    """

    name: str
    x: int
    y: int
    pixels: np.ndarray
    opacity: float = 1.0


def _padded(pixels: np.ndarray) -> np.ndarray:
    """Transparent rows and columns added below and right up to the builders' least side:
    the top-left pixel, so the placement, stays where it was."""
    rows, cols = pixels.shape[:2]
    extra = ((0, max(0, MIN_SIDE_PX - rows)), (0, max(0, MIN_SIDE_PX - cols)), (0, 0))
    return np.pad(pixels, extra) if any(after for _, after in extra) else pixels


def _layer(index: int, layer: ArtworkLayer, images: dict[str, np.ndarray]) -> Layer:
    pixels = _padded(layer.pixels)
    try:
        shape = inflated_shape(pixels)
    except BuildError as error:
        reason = str(error).removeprefix("images[0]: ")
        raise ArtworkError(f"layer {index} ({layer.name!r}): {reason}") from error
    layer_id = f"layer-{index + 1}"
    images[f"{layer_id}-shape"], images[f"{layer_id}-{ARTWORK_CHANNEL}"] = shape, pixels
    return Layer(
        id=layer_id,
        name=layer.name[:200],
        placement=Placement(x=float(layer.x), y=float(layer.y)),
        material=Material(opacity=min(max(layer.opacity, 0.0), 1.0)),
        channels={"shape": f"{layer_id}-shape", ARTWORK_CHANNEL: f"{layer_id}-{ARTWORK_CHANNEL}"},
    )


def layered_document(
    document_id: str, canvas: Canvas, layers: Sequence[ArtworkLayer], *, title: str = ""
) -> tuple[Document, dict[str, np.ndarray]]:
    """One document of a layered file's pixel layers, each inflated.

    Layer ``i`` (back to front, as given) gets id ``layer-{i+1}``, the file's name, the
    placement ``x, y`` (the identity placement puts image pixel ``(row, col)`` on canvas
    pixel ``(row, col)``, so ``(x, y)`` is the top-left pixel's position), the file's
    opacity, its inflated shape map and the pixels as ``albedo``. Layers under 4 px a side
    are padded with transparent pixels below and right. The document has one point light
    above the top left and a little ambient, so that the import shows lit.

    Returns
    -------
    document : Document
    images : dict of str to ndarray
        The shape maps (uint16 RGBA) and paintings (uint8 RGBA) by the keys the document
        names.

    Raises
    ------
    ArtworkError
        If there is no layer, more than the document's maximum, or a layer has no pixel with
        alpha ≥ 0.5 (it would show nothing); the message names the layer by index and name.
    """
    if not layers:
        raise ArtworkError("the file has no visible pixel layer")
    if len(layers) > MAX_LAYERS:
        raise ArtworkError(f"the file has {len(layers)} visible pixel layers; at most {MAX_LAYERS}")
    images: dict[str, np.ndarray] = {}
    made = [_layer(index, layer, images) for index, layer in enumerate(layers)]
    side = max(canvas.width, canvas.height)
    light = PointLight(position=(0.25 * canvas.width, 0.2 * canvas.height, 0.7 * side))
    document = Document(
        id=document_id, title=title[:500], canvas=canvas, lights=[light], ambient=0.1, layers=made
    )
    return document, images
