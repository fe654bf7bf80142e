"""Tests for server/scene/builders/mesh.py: the camera fit and the buffers-to-map step."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pydantic import ValidationError

from server.scene.builders.base import BuildError
from server.scene.builders.mesh import (
    DEFAULT_SIZE_PX,
    MeshParams,
    build_from_render,
    camera_basis,
    fit_view,
)

BOX = np.array([[x, y, z] for x in (-2.0, 2.0) for y in (-1.0, 1.0) for z in (0.0, 3.0)])


def _buffers() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 2×3 render: normals (GL frame), front and back depths, coverage (0 in one pixel)."""
    normals = np.zeros((2, 3, 3))
    normals[..., 0] = [[0.6, 0.0, 0.0], [0.0, 0.3, 0.2]]
    normals[..., 1] = [[0.0, 0.8, 0.0], [0.5, 0.0, 0.2]]
    normals[..., 2] = np.sqrt(1.0 - normals[..., 0] ** 2 - normals[..., 1] ** 2)
    front = np.array([[1.0, 2.0, 3.0], [1.0, 1.0, 1.0]])
    back = np.array([[5.0, 4.0, 3.0], [9.0, 3.0, 7.0]])
    coverage = np.array([[1.0, 0.5, 0.0], [1.0, 0.25, 1.0]])
    return normals, front, back, coverage


def test_camera_basis_default_is_the_mesh_frame():
    """Looking down −z, right/up/toward are the mesh's x, y, z."""
    np.testing.assert_array_equal(camera_basis((0.0, 0.0, -1.0)), np.eye(3))


@pytest.mark.parametrize(
    ("view", "right", "up"),
    [
        ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
        ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        ((-1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
        ((0.0, 0.0, 2.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ],
)
def test_camera_basis_axes(view, right, up):
    """Up stays the mesh's +y where it can; looking down −y it is −z, looking up +y it is +z."""
    basis = camera_basis(view)
    np.testing.assert_allclose(basis[0], right, atol=1e-12)
    np.testing.assert_allclose(basis[1], up, atol=1e-12)
    np.testing.assert_allclose(basis[2], -np.asarray(view) / np.linalg.norm(view), atol=1e-12)


def test_camera_basis_is_a_rotation():
    """For any direction the basis is orthonormal with determinant +1 (no mirror)."""
    for view in np.random.default_rng(0).normal(size=(20, 3)):
        basis = camera_basis(tuple(view))
        np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(basis) == pytest.approx(1.0)


def test_fit_view_fills_the_limiting_side_and_centres():
    """A 4×2 box in 100×100 px with margin 10: 20 px per unit, centred, inside the margin."""
    view = fit_view(BOX, MeshParams(width_px=100, height_px=100, margin_px=10.0))
    assert (view.rows, view.cols, view.scale_px) == (100, 100, 20.0)
    scene = view.to_scene(BOX)
    np.testing.assert_allclose(scene[:, 0].min(), 10.0)
    np.testing.assert_allclose(scene[:, 0].max(), 90.0)
    np.testing.assert_allclose([scene[:, 1].min(), scene[:, 1].max()], [30.0, 70.0])
    # scene y is down: the box's top (mesh +y) is the smaller row
    assert view.to_scene(np.array([[0.0, 1.0, 0.0]]))[0, 1] == pytest.approx(30.0)


@pytest.mark.parametrize(
    ("width", "height", "size"),
    [
        (None, None, (DEFAULT_SIZE_PX // 2, DEFAULT_SIZE_PX)),
        (100, None, (50, 100)),
        (None, 30, (30, 60)),
    ],
)
def test_fit_view_size_keeps_aspect(width, height, size):
    """A missing side follows the mesh's projected aspect (4:2 here, margin 0)."""
    view = fit_view(BOX, MeshParams(width_px=width, height_px=height, margin_px=0.0))
    assert (view.rows, view.cols) == size


def test_fit_view_refuses_a_margin_without_room():
    """A margin eating the whole output is a BuildError naming params.margin_px."""
    with pytest.raises(BuildError, match=r"^params\.margin_px: "):
        fit_view(BOX, MeshParams(width_px=16, height_px=16, margin_px=8.0))


@pytest.mark.parametrize("points", [[[0, 0, 0], [0, 0, 1]], [[0, 0, 0], [1, 0, 0], [0, 0, 1]]])
def test_fit_view_refuses_a_mesh_seen_edge_on(points):
    """A segment seen end-on, or a sheet edge-on, has no area: BuildError naming the mesh."""
    with pytest.raises(BuildError, match="^mesh: projects to a line or a point"):
        fit_view(np.array(points, dtype=np.float64), MeshParams(width_px=16, height_px=16))


def test_build_from_render_exact_values():
    """Field (x, −y) of the normal, thickness (back − front)/max, alpha = coverage, 0 outside."""
    normals, front, back, coverage = _buffers()
    copies = [array.copy() for array in (normals, front, back, coverage)]
    built = build_from_render(normals, front, back, coverage, MeshParams())
    np.testing.assert_allclose(
        built.shape.field[..., 0], [[0.6, 0.0, 0.0], [0.0, 0.3, 0.2]], atol=1e-15
    )
    np.testing.assert_allclose(
        built.shape.field[..., 1], [[0.0, -0.8, 0.0], [-0.5, 0.0, -0.2]], atol=1e-15
    )
    np.testing.assert_allclose(built.shape.thickness, [[0.5, 0.25, 0.0], [1.0, 0.25, 0.75]])
    np.testing.assert_array_equal(built.shape.alpha, coverage)
    assert built.report["thickness_px"] == 8.0 and built.report["coverage_px"] == 3.75
    for before, after in zip(copies, (normals, front, back, coverage), strict=True):
        np.testing.assert_array_equal(before, after)


def test_build_from_render_transparent_stays_transparent():
    """Where coverage is 0 the field, thickness and alpha are 0 whatever the buffers hold."""
    normals, front, back, coverage = _buffers()
    normals[0, 2] = (0.7, 0.7, 0.1)
    back[0, 2] = 100.0
    shape = build_from_render(normals, front, back, coverage, MeshParams()).shape
    assert shape.alpha[0, 2] == 0.0 and shape.thickness[0, 2] == 0.0
    np.testing.assert_array_equal(shape.field[0, 2], [0.0, 0.0])


def test_build_from_render_thickness_px_clips():
    """With thickness_px = 4, T = (back − front)/4 clipped to 1, clipped pixels reported."""
    normals, front, back, coverage = _buffers()
    built = build_from_render(normals, front, back, coverage, MeshParams(thickness_px=4.0))
    np.testing.assert_allclose(built.shape.thickness, [[1.0, 0.5, 0.0], [1.0, 0.5, 1.0]])
    assert built.report["clipped_px"] == 2.0 and built.report["max_thickness_px"] == 8.0


def test_build_from_render_front_only_has_no_thickness():
    """Without a back depth (an open surface) the thickness is 0 and the field is kept."""
    normals, front, _, coverage = _buffers()
    built = build_from_render(normals, front, None, coverage, MeshParams())
    np.testing.assert_array_equal(built.shape.thickness, np.zeros((2, 3)))
    assert built.shape.field[0, 0, 0] == pytest.approx(0.6)


def test_build_from_render_clamps_long_normals():
    """Averaged or bad normals longer than 1 are scaled back to |N| = 1."""
    normals, front, back, coverage = _buffers()
    normals[0, 0] = (3.0, 4.0, 0.0)
    field = build_from_render(normals, front, back, coverage, MeshParams()).shape.field
    np.testing.assert_allclose(field[0, 0], [0.6, -0.8])


def test_build_from_render_refuses_a_wrong_shape():
    """Buffers of another size are a BuildError naming the buffer."""
    normals, front, back, coverage = _buffers()
    with pytest.raises(BuildError, match=r"^render\.front_depth: expected shape \(2, 3\)"):
        build_from_render(normals, front[:, :2], back, coverage, MeshParams())


def test_build_from_render_refuses_nan():
    """Non-finite buffer values are a BuildError naming the buffer."""
    normals, front, back, coverage = _buffers()
    normals[1, 1, 0] = np.nan
    with pytest.raises(BuildError, match=r"^render\.normals: expected finite floats"):
        build_from_render(normals, front, back, coverage, MeshParams())


def test_build_from_render_refuses_no_coverage():
    """A render covering nothing (a flat mesh seen edge-on) is a BuildError naming the mesh."""
    normals, front, back, coverage = _buffers()
    with pytest.raises(BuildError, match="^mesh: covers no pixel"):
        build_from_render(normals, front, back, np.zeros_like(coverage), MeshParams())


def test_mesh_params_refuse_a_zero_view_dir():
    """view_dir (0, 0, 0) has no direction."""
    with pytest.raises(ValidationError, match="must not be the zero vector"):
        MeshParams(view_dir=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    "bad",
    [{"view_dir": (0.0, float("inf"), -1.0)}, {"width_px": 0}, {"margin_px": -1.0}, {"size": 3}],
)
def test_mesh_params_refuse_bad_values(bad):
    """Non-finite directions, sizes below 1, negative margins and unknown fields fail."""
    with pytest.raises(ValidationError):
        MeshParams(**bad)


def test_build_error_pickles_as_itself():
    """A BuildError survives pickling with its field and message (the mesh builder runs in
    the render process, which sends its errors back pickled)."""
    error = pickle.loads(pickle.dumps(BuildError("mesh", "has no faces")))
    assert type(error) is BuildError and error.where == "mesh"
    assert str(error) == "mesh: has no faces"
