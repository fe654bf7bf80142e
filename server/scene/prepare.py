"""A visible layer sampled once on the canvas grid, for every pass of a render."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from server.scene.compose import rgb_plane
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.heights import Heights, canvas_grid
from server.scene.model import Layer
from server.scene.sampling import bilinear
from server.scene.shadows import Blocker


@dataclass(frozen=True)
class PreparedLayer:
    """A visible layer sampled on the canvas grid (arrays of shape (rows, cols[, k]))."""

    layer: Layer
    geometry: LayerGeometry
    alpha: np.ndarray
    field: np.ndarray
    base: np.ndarray
    uv: np.ndarray

    @property
    def support(self) -> np.ndarray:
        return self.alpha > 0.0

    def solid(self, heights: Heights) -> Blocker:
        """This layer's solid for one light's ``heights`` (for shadows and AO)."""
        cx, cy = self.geometry.centre
        return Blocker(
            heights, self.base, self.geometry.tilt, (float(cx), float(cy)), self.geometry.z
        )


def prepare_layer(
    layer: Layer, images: Mapping[str, np.ndarray], width: int, height: int
) -> PreparedLayer:
    """Decode a layer and sample its shape on the canvas grid."""
    geometry = layer_geometry(layer, images, for_render=True)
    x, y = canvas_grid(width, height)
    alpha = geometry.alpha(x, y)
    field = np.zeros((height, width, 2))
    support = alpha > 0.0
    field[support] = geometry.field(x[support], y[support])
    u, v = geometry.local(x, y)
    rows, cols = geometry.shape.shape
    uv = np.stack([u / cols, v / rows], axis=-1)
    return PreparedLayer(layer, geometry, alpha, field, geometry.base_z(x, y), uv)


def sample_channel(image: np.ndarray, uv: np.ndarray, name: str) -> np.ndarray:
    """A painted channel at layer coordinates ``uv`` (P, 2) → RGB (P, 3); any size."""
    rgb = rgb_plane(image, name, for_render=True)
    rows, cols = rgb.shape[:2]
    return bilinear(rgb, uv[:, 0] * cols, uv[:, 1] * rows)
