"""The demo document, built in code: an impossible ring over a painted floor, behind glass.

* ``floor``: a flat ground with a painted tile pattern (dark and light paintings);
* ``ring``: a non-conservative field (a tube that climbs around itself, like Escher's
  endless staircase) raised above the floor, so it casts a volumetric shadow and each
  light sees its own solid;
* ``lens``: a glass dome with thickness that refracts (magnifies) what is behind it
  and reflects a sky environment;
* two lights: a warm point light at the top left, a cool low directional light from
  the right.
"""

from __future__ import annotations

import numpy as np

from server.scene.fields import constant_shape, dome_shape, ring_shape
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Environment,
    Layer,
    Material,
    Placement,
    PointLight,
    RenderSettings,
)


def _bytes(image: np.ndarray, bits: int = 8) -> np.ndarray:
    top = 255 if bits == 8 else 65535
    dtype = np.uint8 if bits == 8 else np.uint16
    return np.rint(np.clip(image, 0.0, 1.0) * top).astype(dtype)


def _floor_paintings(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Soft tiles: warm cream in the light, blue-violet in the dark."""
    x, y = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size)
    tiles = 0.5 + 0.5 * np.sign(np.sin(8 * np.pi * x) * np.sin(8 * np.pi * y))
    light = np.stack([0.95 - 0.12 * tiles, 0.88 - 0.14 * tiles, 0.72 - 0.18 * tiles], axis=-1)
    dark = np.stack([0.22 - 0.05 * tiles, 0.2 - 0.05 * tiles, 0.36 - 0.06 * tiles], axis=-1)
    return dark, light


def _ring_paintings(size: int, steps: int = 14) -> tuple[np.ndarray, np.ndarray]:
    """Bands by angle, like the treads of a staircase."""
    x, y = np.meshgrid(np.arange(size) + 0.5 - size / 2, np.arange(size) + 0.5 - size / 2)
    band = (np.floor((np.arctan2(y, x) + np.pi) / (2 * np.pi) * steps) % 2)[..., None]
    light = np.array([0.98, 0.62, 0.3]) * (1 - 0.15 * band) + np.array([0.0, 0.05, 0.1]) * band
    dark = np.array([0.35, 0.12, 0.25]) * (1 - 0.25 * band)
    return dark, light


def _sky(size: int) -> np.ndarray:
    """A sky gradient with a bright window, for the lens to reflect."""
    v = (np.arange(size) + 0.5) / size
    sky = np.stack([0.45 + 0.4 * v, 0.6 + 0.3 * v, 0.95 - 0.2 * v], axis=-1)
    sky = np.broadcast_to(sky[:, None, :], (size, size, 3)).copy()
    sky[size // 5 : size // 3, size // 4 : size // 2] = 1.0
    return sky


def build_demo(size: int = 128) -> tuple[Document, dict[str, np.ndarray]]:
    """The demo document on a ``size × size`` canvas and its image table.

    Images are uint8 paintings and uint16 shape maps, ready for a ``.mock3d`` bundle.
    """
    if not 32 <= size <= 4096:
        raise ValueError(f"size: expected 32 to 4096 pixels, got {size}")
    s = float(size)
    ring_px = int(round(0.62 * s))
    lens_px = int(round(0.42 * s))
    floor_dark, floor_light = _floor_paintings(size)
    ring_dark, ring_light = _ring_paintings(ring_px)
    images = {
        "floor/shape": _bytes(constant_shape(size, size, (0.0, 0.0), thickness=0.0), 16),
        "floor/dark": _bytes(floor_dark),
        "floor/light": _bytes(floor_light),
        "ring/shape": _bytes(ring_shape(ring_px, ring_px, 0.2 * ring_px, 0.46 * ring_px), 16),
        "ring/dark": _bytes(ring_dark),
        "ring/light": _bytes(ring_light),
        "lens/shape": _bytes(dome_shape(lens_px, lens_px, 0.47 * lens_px, thickness=0.6), 16),
        "sky": _bytes(_sky(64)),
    }
    layers = [
        Layer(
            id="floor",
            name="Floor",
            channels={"shape": "floor/shape", "dark": "floor/dark", "light": "floor/light"},
        ),
        Layer(
            id="ring",
            name="Endless ring",
            placement=Placement(x=0.06 * s, y=0.08 * s),
            z=0.12 * s,
            channels={"shape": "ring/shape", "dark": "ring/dark", "light": "ring/light"},
            material=Material(specular=0.35, shininess=40.0, s2=0.3),
        ),
        Layer(
            id="lens",
            name="Glass lens",
            placement=Placement(x=0.5 * s, y=0.48 * s),
            z=0.2 * s,
            channels={"shape": "lens/shape"},
            material=Material(
                color=(0.85, 0.95, 1.0),
                opacity=0.08,
                refraction_a=0.55,
                specular=0.8,
                shininess=120.0,
                fresnel="mock3d",
                s2=0.6,
                casts_shadows=False,
            ),
        ),
    ]
    document = Document(
        id="demo",
        title="Endless ring behind glass",
        canvas=Canvas(width=size, height=size),
        environment=Environment(image="sky"),
        lights=[
            PointLight(
                position=(0.12 * s, 0.1 * s, 0.7 * s),
                color=(1.0, 0.9, 0.75),
                intensity=1.0,
                radius_px=0.05 * s,
            ),
            DirectionalLight(direction=(0.9, 0.15, 0.35), color=(0.55, 0.65, 1.0), intensity=0.35),
        ],
        ambient=0.08,
        render=RenderSettings(layer_order="list"),
        layers=layers,
    )
    return document, images
