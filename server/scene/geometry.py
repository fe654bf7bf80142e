"""A layer as the renderer sees it: channels sampled in canvas coordinates.

The layer's placement (DESIGN.md §5) maps local image points to the canvas; the field
is a vector, so it is rotated and flipped with the layer (and not scaled: slopes are
scale-free, heights scale with the layer because they are integrated in canvas pixels).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from server.scene._validate import check_image, render_dtype, to_unit
from server.scene.model import Layer, Placement
from server.scene.sampling import bilinear, masked_bilinear
from server.scene.shapemap import ShapeField, decode_shape_map


def placement_matrices(placement: Placement, rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Affine maps local → canvas and canvas → local, each of shape (2, 3).

    ``P = (x, y) + c + R·scale·F·(u − c)`` with ``c = (cols/2, rows/2)``.
    """
    linear = placement.scale * vector_matrix(placement)
    centre = np.array([cols / 2.0, rows / 2.0])
    offset = np.array([placement.x, placement.y]) + centre - linear @ centre
    inverse = np.linalg.inv(linear)
    forward = np.hstack([linear, offset[:, None]])
    backward = np.hstack([inverse, (-inverse @ offset)[:, None]])
    return forward, backward


def vector_matrix(placement: Placement) -> np.ndarray:
    """The (2, 2) map of field vectors local → canvas: rotation times flips."""
    theta = math.radians(placement.rotation_deg)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    flip = np.diag([-1.0 if placement.flip_x else 1.0, -1.0 if placement.flip_y else 1.0])
    return rot @ flip


def _plane(image: np.ndarray, name: str, dtype: type[np.floating]) -> np.ndarray:
    """First channel of a grey or colour image in [0, 1] as ``dtype`` (only that channel
    is converted)."""
    check_image(image, name=name, channels=(1, 2, 3, 4), allow_gray=True)
    return to_unit(image if image.ndim == 2 else image[..., 0], dtype)


@dataclass(frozen=True)
class LayerGeometry:
    """Samplers for one layer's shape channels, in canvas coordinates."""

    shape: ShapeField
    depth: np.ndarray | None
    to_canvas: np.ndarray
    to_local: np.ndarray
    vectors: np.ndarray
    size_px: float
    z: float
    tilt: tuple[float, float]

    @property
    def centre(self) -> np.ndarray:
        """The layer centre on the canvas."""
        rows, cols = self.shape.shape
        return self.to_canvas @ np.array([cols / 2.0, rows / 2.0, 1.0])

    def local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canvas points → local shape-map points."""
        m = self.to_local
        return m[0, 0] * x + m[0, 1] * y + m[0, 2], m[1, 0] * x + m[1, 1] * y + m[1, 2]

    def alpha(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear domain channel; 0 beyond the layer's rectangle."""
        u, v = self.local(x, y)
        return bilinear(self.alpha_padded, u + 1.0, v + 1.0)

    @property
    def alpha_padded(self) -> np.ndarray:
        """The alpha channel inside a ring of zeros (computed once)."""
        cached: np.ndarray | None = self.__dict__.get("_alpha_padded")
        if cached is None:
            cached = np.pad(self.shape.alpha, 1)
            object.__setattr__(self, "_alpha_padded", cached)
        return cached

    def alpha_and_field(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Alpha and canvas-frame field in one bilinear lookup.

        Bilinear of the premultiplied ``(α·N, α)`` divided by its alpha is exactly
        :meth:`field`'s alpha-weighted sample (the zero ring outside the image cancels
        out of the ratio), so the ray march pays for one texture fetch, not two.
        """
        u, v = self.local(x, y)
        sample = bilinear(self.premultiplied_padded, u + 1.0, v + 1.0)
        alpha = sample[..., 2]
        safe = np.where(alpha > 0.0, alpha, 1.0)[..., None]
        local = np.where((alpha > 0.0)[..., None], sample[..., :2] / safe, 0.0)
        return alpha, local @ self.vectors.T

    @property
    def premultiplied_padded(self) -> np.ndarray:
        """``(α·N0, α·N1, α)`` inside a ring of zeros (computed once)."""
        cached: np.ndarray | None = self.__dict__.get("_premultiplied_padded")
        if cached is None:
            # filled in place: no temporaries of the shape map's size
            alpha = self.shape.alpha
            rows, cols = alpha.shape
            cached = np.zeros(
                (rows + 2, cols + 2, 3), dtype=np.result_type(alpha, self.shape.field)
            )
            np.multiply(self.shape.field, alpha[..., None], out=cached[1:-1, 1:-1, :2])
            cached[1:-1, 1:-1, 2] = alpha
            object.__setattr__(self, "_premultiplied_padded", cached)
        return cached

    def field(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Canvas-frame field at canvas points, shape ``x.shape + (2,)``."""
        u, v = self.local(x, y)
        local = masked_bilinear(self.shape.field, self.shape.alpha, u, v)
        return local @ self.vectors.T

    def thickness_px(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``T · D_layer`` at canvas points."""
        u, v = self.local(x, y)
        return masked_bilinear(self.shape.thickness, self.shape.alpha, u, v) * self.size_px

    def depth_px(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """Depth channel Z in canvas pixels, or None when the layer has none."""
        if self.depth is None:
            return None
        u, v = self.local(x, y)
        rows, cols = self.shape.shape
        d_rows, d_cols = self.depth.shape
        return (
            masked_bilinear(
                self.depth,
                _resampled_mask(self, d_rows, d_cols),
                u * d_cols / cols,
                v * d_rows / rows,
            )
            * self.size_px
        )

    def base_z(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Base depth ``z + tilt · (P − centre)`` of the layer plane at canvas points."""
        cx, cy = self.centre
        return self.z + self.tilt[0] * (np.asarray(x) - cx) + self.tilt[1] * (np.asarray(y) - cy)


def _resampled_mask(geometry: LayerGeometry, rows: int, cols: int) -> np.ndarray:
    """The shape's alpha at the pixel centres of a channel of another size."""
    s_rows, s_cols = geometry.shape.shape
    if (rows, cols) == (s_rows, s_cols):
        return geometry.shape.alpha
    jj, ii = np.meshgrid(
        (np.arange(cols) + 0.5) * s_cols / cols, (np.arange(rows) + 0.5) * s_rows / rows
    )
    return bilinear(geometry.shape.alpha, jj, ii, zero_outside=True)


def layer_geometry(
    layer: Layer, images: Mapping[str, np.ndarray], *, for_render: bool = False
) -> LayerGeometry:
    """Decode a layer's shape (and depth) channels and its placement: float64 arrays, or
    with ``for_render`` float32 for integer images (``render_dtype``: the renderers sample
    them in float64; a 40 MP shape map is then 0.6 GB, not 1.3 GB).

    Raises
    ------
    ValueError
        If a referenced image is missing or malformed (the message names the channel).
    """
    shape_key = layer.channels["shape"]
    if shape_key not in images:
        raise ValueError(f"layer {layer.id!r}: shape image {shape_key!r} is missing")
    try:
        shape = decode_shape_map(
            images[shape_key],
            layer.shape_import.convention,
            layer.shape_import.blue,
            dtype=render_dtype(images[shape_key]) if for_render else np.float64,
        )
    except ValueError as error:
        raise ValueError(f"layer {layer.id!r} channel 'shape': {error}") from error
    rows, cols = shape.shape
    depth = None
    if "depth" in layer.channels:
        key = layer.channels["depth"]
        if key not in images:
            raise ValueError(f"layer {layer.id!r}: depth image {key!r} is missing")
        dtype = render_dtype(images[key]) if for_render else np.float64
        depth = _plane(images[key], f"layer {layer.id!r} channel 'depth'", dtype)
    forward, backward = placement_matrices(layer.placement, rows, cols)
    return LayerGeometry(
        shape=shape,
        depth=depth,
        to_canvas=forward,
        to_local=backward,
        vectors=vector_matrix(layer.placement),
        size_px=max(rows, cols) * layer.placement.scale,
        z=layer.z,
        tilt=layer.tilt,
    )
