"""An artwork as a layer (server/scene/artwork.py): inflated shape, albedo, placement."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.artwork import ArtworkError, ArtworkLayer, inflated_shape, layered_document
from server.scene.builders.base import BuildError
from server.scene.builders.inflate import InflateParams, build_inflate
from server.scene.geometry import placement_matrices
from server.scene.model import MAX_LAYERS, Canvas
from server.scene.shapemap import encode_shape_map


def _disk(rows: int, cols: int) -> np.ndarray:
    r, c = np.mgrid[0:rows, 0:cols]
    image = np.zeros((rows, cols, 4), np.uint8)
    image[..., :3] = 128
    inside = (r + 0.5 - rows / 2) ** 2 + (c + 0.5 - cols / 2) ** 2 <= (0.45 * min(rows, cols)) ** 2
    image[..., 3] = np.where(inside, 255, 0)
    return image


def test_inflated_shape_is_the_inflate_builder_at_its_defaults():
    """The shape map equals inflate(defaults) encoded as 16-bit RGBA; the input is unchanged."""
    art = _disk(12, 16)
    before = art.copy()
    built = build_inflate([art / 255.0], InflateParams())
    expected = encode_shape_map(
        built.shape.field, built.shape.thickness, built.shape.alpha, bits=16
    )
    np.testing.assert_array_equal(inflated_shape(art), expected)
    np.testing.assert_array_equal(art, before)


def test_inflated_shape_refuses_an_artwork_with_no_opaque_pixel():
    """Nothing to inflate is a BuildError naming the image."""
    with pytest.raises(BuildError, match="no opaque pixel"):
        inflated_shape(np.zeros((8, 8, 4), np.uint8))


def test_layered_document_places_each_layer_at_its_offset():
    """Layer i is layer-{i+1}, named, placed so image pixel (0, 0) lands on canvas (x, y)."""
    layers = [
        ArtworkLayer("back", 3, 5, _disk(10, 12)),
        ArtworkLayer("front", 20, 1, _disk(8, 8), opacity=0.25),
    ]
    document, images = layered_document("doc", Canvas(width=40, height=30), layers, title="t")
    assert [layer.id for layer in document.layers] == ["layer-1", "layer-2"]
    assert [layer.name for layer in document.layers] == ["back", "front"]
    assert document.layers[1].material.opacity == 0.25
    for layer, source in zip(document.layers, layers, strict=True):
        rows, cols = source.pixels.shape[:2]
        forward, _ = placement_matrices(layer.placement, rows, cols)
        np.testing.assert_allclose(forward @ [0.0, 0.0, 1.0], [source.x, source.y])
        np.testing.assert_array_equal(images[layer.channels["albedo"]], source.pixels)
        np.testing.assert_array_equal(
            images[layer.channels["shape"]], inflated_shape(source.pixels)
        )
    assert document.lights and document.image_keys() == set(images)


def test_layered_document_pads_tiny_layers_below_and_right():
    """A 2×3 layer gets transparent pixels up to 4×4; its offset is kept."""
    tiny = np.full((2, 3, 4), 255, np.uint8)
    document, images = layered_document(
        "doc", Canvas(width=10, height=10), [ArtworkLayer("dot", 4, 6, tiny)]
    )
    (layer,) = document.layers
    albedo = images[layer.channels["albedo"]]
    assert albedo.shape == (4, 4, 4) and (layer.placement.x, layer.placement.y) == (4.0, 6.0)
    np.testing.assert_array_equal(albedo[:2, :3], tiny)
    assert not albedo[2:].any() and not albedo[:, 3:].any()


@pytest.mark.parametrize(
    ("layers", "message"),
    [
        ([], "no visible pixel layer"),
        ([ArtworkLayer("x", 0, 0, _disk(6, 6))] * (MAX_LAYERS + 1), "at most 64"),
        (
            [
                ArtworkLayer("ok", 0, 0, _disk(6, 6)),
                ArtworkLayer("Glow", 0, 0, np.zeros((6, 6, 4), np.uint8)),
            ],
            r"layer 1 \('Glow'\): no opaque pixel",
        ),
    ],
    ids=["none", "too-many", "faint"],
)
def test_layered_document_refuses_what_cannot_be_layers(layers, message):
    """Errors name the layer (its index and name) or the count."""
    with pytest.raises(ArtworkError, match=message):
        layered_document("doc", Canvas(width=10, height=10), layers)
