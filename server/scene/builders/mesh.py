"""Shape maps from triangle meshes (DESIGN.md §6): the camera and the buffers-to-map step.

A mesh is rendered orthographically (server/render/mesh.py); this module holds the pure
parts on either side of that render:

- :func:`fit_view` places the camera: it looks along ``params.view_dir`` and scales the
  mesh so that its projected bounding box fits the output, inside the margin, keeping
  aspect and centred;
- :func:`build_from_render` turns what the render gives per pixel (the front surface's
  unit normal, the front and back depths, the coverage) into a :class:`ShapeField`.

The field is the ``(x, y)`` of the front surface's outward unit normal in the scene frame
(x right, y down): for a sphere of radius R centred at o it is the disk field
``N = (p − o)/R`` of :func:`server.scene.fields.dome_shape`, and the shading normal
``(N, sqrt(1 − |N|²))`` is the sphere's normal. Thickness is back depth minus front depth
in pixels (the whole extent of the mesh along the view, holes included), divided by
``params.thickness_px`` or by the largest thickness; alpha is the coverage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from server.scene.builders.base import BuildError, Built, Progress, report_progress
from server.scene.shapemap import ShapeField, gl_to_scene

MAX_SIZE_PX = 4096
DEFAULT_SIZE_PX = 512
#: |view direction · y| above which the mesh's y cannot be the image's up (see camera_basis).
_POLAR = 0.999

Finite = Annotated[float, Field(allow_inf_nan=False)]


class MeshParams(BaseModel):
    """Parameters of the mesh builder (server/render/mesh.py: ``build_mesh_shape``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    view_dir: tuple[Finite, Finite, Finite] = Field(
        (0.0, 0.0, -1.0),
        description="Direction the orthographic camera looks along, in mesh coordinates. The "
        "default (0, 0, -1) puts the mesh's +z toward the viewer and its +y up; otherwise the "
        "mesh's +y stays as upright as possible (looking straight down -y, its -z is up).",
    )
    width_px: int | None = Field(
        None,
        ge=1,
        le=MAX_SIZE_PX,
        description="Output width in pixels; without it, it follows height_px and the mesh's "
        f"projected aspect (both missing: the longer side is {DEFAULT_SIZE_PX}).",
    )
    height_px: int | None = Field(
        None,
        ge=1,
        le=MAX_SIZE_PX,
        description="Output height in pixels; without it, it follows width_px and the mesh's "
        "projected aspect.",
    )
    margin_px: float = Field(
        4.0,
        ge=0.0,
        le=1024.0,
        description="Empty border kept around the mesh's projected bounding box, in pixels.",
    )
    thickness_px: float | None = Field(
        None,
        gt=0.0,
        allow_inf_nan=False,
        description="Thickness in pixels that the blue channel's 1 stands for (thicker parts "
        "clip to 1); without it, the mesh's thickest point gives 1.",
    )
    crease_deg: float = Field(
        30.0,
        ge=0.0,
        le=180.0,
        description="Faces meeting at less than this angle are shaded smoothly (interpolated "
        "normals); sharper edges stay sharp.",
    )
    open_surfaces: Literal["refuse", "front_only"] = Field(
        "refuse",
        description="Meshes that are not closed have no back to measure a thickness against: "
        "'refuse' rejects them, 'front_only' builds the field with thickness 0.",
    )

    @field_validator("view_dir")
    @classmethod
    def _nonzero(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if float(np.linalg.norm(value)) < 1e-9:
            raise ValueError("must not be the zero vector")
        return value


@dataclass(frozen=True)
class TriangleMesh:
    """A decoded, indexed triangle mesh (made by server/storage/meshes.py).

    Attributes
    ----------
    vertices : ndarray of shape (V, 3), float64
        Finite positions in mesh units; every vertex is used by a face.
    faces : ndarray of shape (F, 3), int64
        Vertex indices, F ≥ 1, in any winding: the renderer turns every normal toward
        the viewer's side of its face, so an inside-out mesh renders the same.
    normals : ndarray of shape (V, 3), float64
        Unit vertex normals on the side of the faces' counter-clockwise winding; vertices
        are split along creases, so interpolation keeps edges sharp.
    closed : bool
        Whether the surface is watertight (every edge shared by exactly two faces), so
        that back minus front depth is a thickness.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    closed: bool


@dataclass(frozen=True)
class MeshView:
    """An orthographic camera fitted to a mesh.

    Attributes
    ----------
    basis : ndarray of shape (3, 3), float64
        Rows: the image's right, its up and the direction toward the viewer, as unit
        vectors in mesh coordinates (a rotation: right × up = toward the viewer).
    scale_px : float
        Pixels per mesh unit.
    offset_px : ndarray of shape (2,), float64
        Scene x and y of the mesh origin.
    rows, cols : int
        The output's size.
    """

    basis: np.ndarray
    scale_px: float
    offset_px: np.ndarray
    rows: int
    cols: int

    def to_scene(self, points: np.ndarray) -> np.ndarray:
        """Mesh points in the scene frame (x right, y down, z toward the viewer; pixels).

        Parameters
        ----------
        points : ndarray of shape (..., 3)

        Returns
        -------
        ndarray of shape (..., 3), float64
            z is measured from the plane through the mesh origin.
        """
        camera = np.asarray(points, dtype=np.float64) @ self.basis.T * self.scale_px
        x = camera[..., 0] + self.offset_px[0]
        y = self.offset_px[1] - camera[..., 1]
        return np.stack([x, y, camera[..., 2]], axis=-1)


def camera_basis(view_dir: tuple[float, float, float]) -> np.ndarray:
    """The right, up and toward-viewer axes of a camera looking along ``view_dir``.

    Up is the mesh's +y made perpendicular to the view. Looking (nearly) straight down -y
    it is the mesh's -z, and looking up +y its +z: where a camera tilted from the default
    view (looking down -z) would have it.

    Returns
    -------
    ndarray of shape (3, 3), float64
        Rows right, up, toward the viewer.

    Examples
    --------
    >>> camera_basis((0.0, 0.0, -1.0)).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    view = np.asarray(view_dir, dtype=np.float64)
    toward = -view / np.linalg.norm(view)
    if abs(toward[1]) < _POLAR:
        up_hint = np.array([0.0, 1.0, 0.0])
    else:
        up_hint = np.array([0.0, 0.0, -1.0 if toward[1] > 0.0 else 1.0])
    right = np.cross(up_hint, toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return np.stack([right, up, toward]) + 0.0  # + 0.0 turns -0.0 into 0.0


def _output_size(extent: np.ndarray, params: MeshParams) -> tuple[int, int]:
    """``(rows, cols)`` from the parameters and the projected extent ``(dx, dy) > 0``."""
    margin = 2.0 * params.margin_px
    width, height = params.width_px, params.height_px
    if width is None and height is None:
        if extent[0] >= extent[1]:
            width = DEFAULT_SIZE_PX
        else:
            height = DEFAULT_SIZE_PX
    if width is not None and height is None:
        height = round((width - margin) * extent[1] / extent[0] + margin)
    elif height is not None and width is None:
        width = round((height - margin) * extent[0] / extent[1] + margin)
    assert width is not None and height is not None
    return min(max(height, 1), MAX_SIZE_PX), min(max(width, 1), MAX_SIZE_PX)


def fit_view(vertices: np.ndarray, params: MeshParams) -> MeshView:
    """Fit an orthographic camera to ``vertices``.

    The projected bounding box is scaled uniformly to fill the output inside
    ``params.margin_px`` along its limiting side, and centred.

    Parameters
    ----------
    vertices : ndarray of shape (V, 3), float
        Finite mesh positions, V ≥ 1.
    params : MeshParams

    Returns
    -------
    MeshView

    Raises
    ------
    BuildError
        ``mesh`` when it projects to a line or a point; ``params.margin_px`` when the margin
        leaves no room in the output.
    """
    basis = camera_basis(params.view_dir)
    projected = np.asarray(vertices, dtype=np.float64) @ basis[:2].T
    low, high = projected.min(axis=0), projected.max(axis=0)
    extent = high - low
    if extent.min() <= 1e-12 * max(1.0, float(np.abs(projected).max())):
        raise BuildError("mesh", "projects to a line or a point along params.view_dir (edge-on)")
    rows, cols = _output_size(extent, params)
    room = np.array([cols, rows], dtype=np.float64) - 2.0 * params.margin_px
    if room.min() <= 0.0:
        raise BuildError(
            "params.margin_px",
            f"{params.margin_px:g} px on each side leaves no room in {cols}×{rows} px",
        )
    scale = float(np.min(room / extent))
    centre = (low + high) / 2.0
    offset = np.array([cols / 2.0 - scale * centre[0], rows / 2.0 + scale * centre[1]])
    return MeshView(basis=basis, scale_px=scale, offset_px=offset, rows=rows, cols=cols)


def _check_buffer(array: np.ndarray | None, name: str, shape: tuple[int, ...]) -> np.ndarray | None:
    if array is None:
        return None
    if not isinstance(array, np.ndarray) or array.shape != shape:
        raise BuildError(name, f"expected shape {shape}, got {getattr(array, 'shape', None)}")
    if array.dtype.kind != "f" or not np.all(np.isfinite(array)):
        raise BuildError(name, "expected finite floats")
    return array.astype(np.float64)


def build_from_render(
    normals: np.ndarray,
    front_depth: np.ndarray,
    back_depth: np.ndarray | None,
    coverage: np.ndarray,
    params: MeshParams,
    progress: Progress | None = None,
) -> Built:
    """Turn a mesh's rendered buffers into a shape map.

    Parameters
    ----------
    normals : ndarray of shape (rows, cols, 3), float
        The front surface's outward unit normal in the GL camera frame (x right, y *up*,
        z toward the viewer), row 0 = top; the average of the covered samples at edges.
    front_depth, back_depth : ndarray of shape (rows, cols), float
        Distance in pixels along the view from a plane before the mesh to its nearest and
        its farthest surface. ``back_depth`` is None for an open surface (thickness 0).
    coverage : ndarray of shape (rows, cols), float in [0, 1]
        Fraction of each pixel the mesh covers.
    params : MeshParams
    progress : Progress, optional

    Returns
    -------
    Built
        The field (|N| ≤ 1), thickness and alpha (= coverage), all 0 where coverage is 0.
        ``report``: ``thickness_px`` (what T = 1 stands for), ``max_thickness_px``,
        ``coverage_px`` (the covered area) and ``clipped_px`` (pixels whose thickness
        clipped to 1).

    Raises
    ------
    BuildError
        A buffer of the wrong shape or with non-finite values (``render.normals``, …);
        ``mesh`` when it covers no pixel.
    """
    rows, cols = coverage.shape[:2] if isinstance(coverage, np.ndarray) else (0, 0)
    cover = _check_buffer(coverage, "render.coverage", (rows, cols))
    normal = _check_buffer(normals, "render.normals", (rows, cols, 3))
    front = _check_buffer(front_depth, "render.front_depth", (rows, cols))
    back = _check_buffer(back_depth, "render.back_depth", (rows, cols))
    assert cover is not None and normal is not None and front is not None
    report_progress(progress, 0.0, "building the field")
    alpha = np.clip(cover, 0.0, 1.0)
    inside = alpha > 0.0
    if not inside.any():
        raise BuildError("mesh", "covers no pixel of the output (seen edge-on?)")
    field = np.where(inside[..., None], gl_to_scene(normal[..., 0], normal[..., 1]), 0.0)
    length = np.linalg.norm(field, axis=-1, keepdims=True)
    field = field / np.maximum(length, 1.0)
    depth = back - front if back is not None else np.zeros_like(front)
    thick_px = np.where(inside, np.maximum(depth, 0.0), 0.0)
    top = float(thick_px.max())
    scale = params.thickness_px or (top if top > 0.0 else 1.0)
    thickness = np.minimum(thick_px / scale, 1.0)
    report_progress(progress, 1.0, "built")
    report = {
        "thickness_px": float(scale),
        "max_thickness_px": top,
        "coverage_px": float(alpha.sum()),
        "clipped_px": float(np.count_nonzero(thick_px > scale)),
    }
    return Built(shape=ShapeField(field=field, thickness=thickness, alpha=alpha), report=report)
