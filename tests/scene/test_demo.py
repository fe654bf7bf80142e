"""The demo document: built in code, valid, complete, and it renders something."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.demo import build_demo
from server.scene.render import render_document
from server.scene.shapemap import decode_shape_map


def test_demo_references_exactly_its_images() -> None:
    """Every image key the demo uses is in its table, with an integer dtype for PNG."""
    document, images = build_demo(64)
    assert document.image_keys() == set(images)
    assert all(image.dtype in (np.uint8, np.uint16) for image in images.values())


def test_demo_ring_field_is_not_conservative() -> None:
    """The ring's field has curl: its circulation around the ring is far from zero."""
    _, images = build_demo(128)
    field = decode_shape_map(images["ring/shape"]).field
    rows, cols = field.shape[:2]
    radius = 0.33 * cols
    angles = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    x = cols / 2 + radius * np.cos(angles)
    y = rows / 2 + radius * np.sin(angles)
    tangent = np.stack([-np.sin(angles), np.cos(angles)], axis=-1)
    samples = field[y.astype(int), x.astype(int)]
    circulation = np.sum(samples * tangent, axis=1).mean() * 2 * np.pi * radius
    assert abs(circulation) > 50.0


@pytest.mark.slow
def test_demo_renders_shadows_glass_and_colour() -> None:
    """At 64² the demo shows cast shadows on the floor, full coverage, and a lens that shows what is behind it."""
    document, images = build_demo(64)
    result = render_document(document, images)
    floor_lit = result.visibility[0][0]
    assert 0.05 < (floor_lit < 0.5).mean() < 0.8
    assert result.rgba[..., 3].min() > 1.0 - 1e-9  # an opaque floor covers the canvas
    assert result.rgba[..., :3].std() > 0.1
    lens = result.layers[2].alpha >= 1.0
    assert result.rgba[..., :3][lens].std() > 0.05  # the refracted floor and ring, not a flat disc


def test_demo_refuses_silly_sizes() -> None:
    """size is bounded and named in the error."""
    with pytest.raises(ValueError, match="size"):
        build_demo(8)
