"""Small documents built in code for the renderer tests."""

from __future__ import annotations

import numpy as np

from server.scene.fields import constant_shape, dome_shape
from server.scene.model import (
    Canvas,
    Document,
    Layer,
    Light,
    Material,
    Placement,
    RenderSettings,
)

GROUND_COLOR = (0.9, 0.8, 0.6)
DARK = np.array([0.1, 0.2, 0.4])


def flat_images(size: int) -> dict[str, np.ndarray]:
    """A flat full-canvas shape plus constant dark and light paintings."""
    return {
        "flat": constant_shape(size, size, (0.0, 0.0), thickness=0.0),
        "dark": np.broadcast_to(DARK, (4, 4, 3)).copy(),
        "light": np.broadcast_to(np.array(GROUND_COLOR), (4, 4, 3)).copy(),
    }


def ground_layer(**material: object) -> Layer:
    return Layer(
        id="ground",
        channels={"shape": "flat", "dark": "dark", "light": "light"},
        material=Material(**material),  # type: ignore[arg-type]
    )


def billboard_document(
    size: int, lights: list[Light], *, z: float, thickness: float = 0.2, **settings: object
) -> tuple[Document, dict[str, np.ndarray]]:
    """A flat ground and a raised 20×20 flat billboard centred at (size/2, size/2)."""
    images = flat_images(size)
    images["board"] = constant_shape(20, 20, (0.0, 0.0), thickness=thickness)
    board = Layer(
        id="board",
        channels={"shape": "board"},
        placement=Placement(x=size / 2 - 10, y=size / 2 - 10),
        z=z,
    )
    document = Document(
        id="billboard",
        canvas=Canvas(width=size, height=size),
        lights=lights,
        render=RenderSettings(**{"ao": "off", **settings}),  # type: ignore[arg-type]
        layers=[ground_layer(), board],
    )
    return document, images


def dome_document(
    size: int, lights: list[Light], radius: float, **settings: object
) -> tuple[Document, dict[str, np.ndarray]]:
    """A dome of ``radius`` centred on a flat ground."""
    images = flat_images(size)
    images["dome"] = dome_shape(size, size, radius)
    document = Document(
        id="dome",
        canvas=Canvas(width=size, height=size),
        lights=lights,
        render=RenderSettings(**settings),  # type: ignore[arg-type]
        layers=[ground_layer(), Layer(id="dome", channels={"shape": "dome"})],
    )
    return document, images


def shrink(mask: np.ndarray, radius: int) -> np.ndarray:
    """Pixels whose whole (2r+1)² neighbourhood is in ``mask`` (edges count as outside)."""
    padded = np.pad(mask, radius, constant_values=False)
    out = np.ones_like(mask)
    rows, cols = mask.shape
    for di in range(-radius, radius + 1):
        for dj in range(-radius, radius + 1):
            out &= padded[radius + di : radius + di + rows, radius + dj : radius + dj + cols]
    return out
