"""Tests for server/render/mesh.py: meshes rendered through GL into shape maps.

Bounds: a sphere gives the disk field N = (p − o)/R within 3° (measured on llvmpipe with a
subdivision-4 icosphere at 128²: median 0.05°, max 0.29° inside the disk away from the 2-px
rim) and its chord as thickness within 0.5 px (measured: max 0.44 px); coverage centroids
sit within 0.5 px of where the projection puts the mesh (measured: below 0.004 px).
"""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
import trimesh

import server.render.mesh as render_mesh_module
from server.render.mesh import SAMPLES, build_mesh_shape, render_mesh
from server.scene.builders.base import BuildError, Built
from server.scene.builders.mesh import MeshParams, TriangleMesh, fit_view
from server.scene.shapemap import shading_normals
from server.storage.meshes import decode_mesh

pytestmark = pytest.mark.gl

# apex over the inside of the base: the silhouette seen down −z is the base triangle
TETRA_OBJ = b"v 0 0 0\nv 3 0 0\nv 0 2 0\nv 0.5 0.5 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n"


def _glb(mesh: trimesh.Trimesh) -> bytes:
    data = mesh.export(file_type="glb")
    assert isinstance(data, bytes)
    return data


@pytest.fixture(scope="module")
def sphere() -> TriangleMesh:
    """A unit icosphere (5120 faces) decoded from GLB."""
    return decode_mesh(_glb(trimesh.creation.icosphere(subdivisions=4)))


@pytest.fixture(scope="module")
def sphere_built(gl_ctx: moderngl.Context, sphere: TriangleMesh) -> Built:
    """The sphere's shape map at 128², 1 px of thickness per T/128."""
    return build_mesh_shape(
        sphere, MeshParams(width_px=128, height_px=128, thickness_px=128.0), gl_ctx
    )


def _centres(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Scene x and y of pixel centres."""
    y, x = np.mgrid[0:rows, 0:cols] + 0.5
    return x, y


def _disk(built: Built) -> tuple[np.ndarray, np.ndarray, float]:
    """Radius from the centre (64, 64) of each pixel, the inner mask and R (60 px)."""
    x, y = _centres(128, 128)
    radius = np.hypot(x - 64.0, y - 64.0)
    assert built.report["scale_px"] == 60.0  # (128 − 2·4) / 2: the unit sphere's radius
    return radius, radius < 58.0, 60.0


def _centroid(alpha: np.ndarray) -> np.ndarray:
    x, y = _centres(*alpha.shape)
    return np.array([np.sum(alpha * x), np.sum(alpha * y)]) / np.sum(alpha)


def test_sphere_gives_the_disk_field(sphere_built):
    """The normal rebuilt from the field is the sphere's within 3° (median within 0.5°)."""
    radius, inner, big_r = _disk(sphere_built)
    x, y = _centres(128, 128)
    expected = np.stack(
        [(x - 64.0) / big_r, (y - 64.0) / big_r, np.sqrt(np.clip(1 - (radius / big_r) ** 2, 0, 1))],
        axis=-1,
    )
    rebuilt = shading_normals(sphere_built.shape.field)
    cosine = np.clip(np.sum(rebuilt * expected, axis=-1), -1.0, 1.0)
    angle_deg = np.degrees(np.arccos(cosine))[inner]
    assert np.median(angle_deg) < 0.5 and angle_deg.max() < 3.0


def test_sphere_thickness_is_the_chord(sphere_built):
    """T·thickness_px is the chord 2·sqrt(R² − r²) within 0.5 px inside the disk."""
    radius, inner, big_r = _disk(sphere_built)
    chord = 2.0 * np.sqrt(np.clip(big_r**2 - radius**2, 0.0, None))
    thickness_px = sphere_built.shape.thickness * sphere_built.report["thickness_px"]
    assert np.abs(thickness_px - chord)[inner].max() < 0.5


def test_sphere_alpha_is_the_disk(sphere_built):
    """Coverage is 1 inside, 0 beyond the rim, steps of 1/SAMPLES between; area ≈ πR²."""
    radius, inner, big_r = _disk(sphere_built)
    alpha = sphere_built.shape.alpha
    assert np.all(alpha[inner] == 1.0) and np.all(alpha[radius > big_r + 1.0] == 0.0)
    np.testing.assert_array_equal(np.unique(alpha), np.arange(SAMPLES + 1) / SAMPLES)
    assert alpha.sum() == pytest.approx(np.pi * big_r**2, rel=0.002)
    np.testing.assert_allclose(_centroid(alpha), [64.0, 64.0], atol=0.01)


def test_transparent_stays_transparent(sphere_built):
    """Outside the coverage, alpha, thickness and field are all exactly 0."""
    shape = sphere_built.shape
    outside = shape.alpha == 0.0
    assert outside[:4].all() and outside[:, :4].all() and outside[-4:].all()
    assert np.all(shape.thickness[outside] == 0.0) and np.all(shape.field[outside] == 0.0)


def test_asymmetric_mesh_appears_where_projected(gl_ctx):
    """A tetrahedron's coverage centroid is its projected base triangle's within 0.5 px, and
    the covered area is the triangle's (here off-centre in a 90×50 output)."""
    mesh = decode_mesh(TETRA_OBJ)
    params = MeshParams(width_px=90, height_px=50, margin_px=3.0)
    built = build_mesh_shape(mesh, params, gl_ctx)
    base = fit_view(mesh.vertices, params).to_scene(np.array([[0, 0, 0], [3, 0, 0], [0, 2, 0]]))
    assert built.shape.shape == (50, 90)
    np.testing.assert_allclose(_centroid(built.shape.alpha), base[:, :2].mean(axis=0), atol=0.5)
    (ax, ay), (bx, by), (cx, cy) = base[:, :2]
    area = abs((bx - ax) * (cy - ay) - (cx - ax) * (by - ay)) / 2.0
    assert built.shape.alpha.sum() == pytest.approx(area, rel=0.01)


def test_translated_mesh_is_fitted_the_same(gl_ctx, sphere):
    """Moving the mesh in its own frame moves the camera with it: the same shape map."""
    moved = TriangleMesh(sphere.vertices + [5.0, -3.0, 2.0], sphere.faces, sphere.normals, True)
    params = MeshParams(width_px=40, height_px=40)
    first = build_mesh_shape(sphere, params, gl_ctx).shape
    second = build_mesh_shape(moved, params, gl_ctx).shape
    np.testing.assert_array_equal(first.alpha, second.alpha)
    np.testing.assert_allclose(first.field, second.field, atol=1e-5)


@pytest.fixture(scope="module")
def cone() -> TriangleMesh:
    """A cone of radius 1 and height 4, its apex toward +z: side normals (4·radial, 1)/√17."""
    return decode_mesh(_glb(trimesh.creation.cone(radius=1.0, height=4.0, sections=64)))


def test_default_view_sees_the_apex(gl_ctx, cone):
    """Looking down −z the cone's slopes point outward: |N| = 4/√17 inside, radial."""
    built = build_mesh_shape(cone, MeshParams(width_px=64, height_px=64), gl_ctx)
    x, y = _centres(64, 64)
    radius = np.hypot(x - 32.0, y - 32.0)
    ring = (radius > 4.0) & (radius < 24.0)
    field = built.shape.field[ring]
    np.testing.assert_allclose(np.linalg.norm(field, axis=-1), 4.0 / np.sqrt(17.0), atol=0.01)
    outward = np.stack([x - 32.0, y - 32.0], axis=-1)[ring] / radius[ring, None]
    assert np.min(np.sum(field * outward, axis=-1)) > 0.85


def test_view_from_below_sees_the_base(gl_ctx, cone):
    """Looking up +z the flat base faces the viewer: N = 0 over the disk."""
    built = build_mesh_shape(cone, MeshParams(view_dir=(0.0, 0.0, 1.0), width_px=64), gl_ctx)
    inside = built.shape.alpha == 1.0
    assert inside.sum() > 2000 and np.abs(built.shape.field[inside]).max() < 1e-4


def test_side_view_puts_the_apex_on_the_left(gl_ctx, cone):
    """Looking down −x (image right = mesh −z) the cone is a triangle pointing left, its
    slopes tilted toward the apex (N.x = −1/√17) and its lower half down (N.y > 0)."""
    built = build_mesh_shape(cone, MeshParams(view_dir=(-1.0, 0.0, 0.0), width_px=96), gl_ctx)
    alpha, field = built.shape.alpha, built.shape.field
    assert built.shape.shape == (52, 96)  # 4 : 2 inside the 4-px margins
    height = alpha.sum(axis=0)
    assert height[20] < height[48] < height[76]
    inside = alpha == 1.0
    assert np.mean(field[inside, 0]) == pytest.approx(-1.0 / np.sqrt(17.0), abs=0.02)
    assert np.mean(field[30:][inside[30:], 1]) > 0.3


def test_open_surface_front_only(gl_ctx, sphere):
    """An open bowl (allowed) gives the disk field with thickness 0; refused by default."""
    icosphere = trimesh.creation.icosphere(subdivisions=4)
    bowl = icosphere.submesh([icosphere.triangles_center[:, 2] > 0.0], append=True)
    mesh = decode_mesh(_glb(bowl), allow_open=True)
    with pytest.raises(BuildError, match="^mesh: not a closed surface"):
        build_mesh_shape(mesh, MeshParams(width_px=64), gl_ctx)
    built = build_mesh_shape(mesh, MeshParams(width_px=64, open_surfaces="front_only"), gl_ctx)
    assert np.all(built.shape.thickness == 0.0)
    closed = build_mesh_shape(sphere, MeshParams(width_px=64), gl_ctx)
    inner = closed.shape.alpha == 1.0
    np.testing.assert_allclose(built.shape.field[inner], closed.shape.field[inner], atol=0.02)


def test_glb_and_obj_round_trips_agree(gl_ctx):
    """The same sphere exported as GLB and as OBJ renders to the same shape map."""
    sphere = trimesh.creation.icosphere(subdivisions=3)
    text = sphere.export(file_type="obj")
    assert isinstance(text, str)
    params = MeshParams(width_px=48, height_px=48)
    from_glb = build_mesh_shape(decode_mesh(_glb(sphere)), params, gl_ctx).shape
    from_obj = build_mesh_shape(decode_mesh(text.encode()), params, gl_ctx).shape
    np.testing.assert_array_equal(from_glb.alpha, from_obj.alpha)
    np.testing.assert_allclose(from_glb.field, from_obj.field, atol=1e-5)
    np.testing.assert_allclose(from_glb.thickness, from_obj.thickness, atol=1e-5)


def test_tiles_stitch_without_seams(gl_ctx, sphere, monkeypatch):
    """Rendered in 16-px tiles, a 70×45 output equals the one-tile render."""
    view = fit_view(sphere.vertices, MeshParams(width_px=70, height_px=45))
    whole = render_mesh(gl_ctx, sphere, view)
    monkeypatch.setattr(render_mesh_module, "TILE_PX", 16)
    tiled = render_mesh(gl_ctx, sphere, view)
    np.testing.assert_array_equal(tiled.coverage, whole.coverage)
    # a sample on an edge shared by two triangles may go to the other one when the tile's
    # coordinates round differently: a few pixels take a neighbouring face's normal and depth
    np.testing.assert_allclose(tiled.normals, whole.normals, atol=0.005)
    np.testing.assert_allclose(tiled.back_depth, whole.back_depth, atol=0.05)


def test_progress_runs_from_zero_to_one(gl_ctx, sphere):
    """Progress fractions never go back and end at 1."""
    seen: list[float] = []
    build_mesh_shape(sphere, MeshParams(width_px=16), gl_ctx, lambda done, _: seen.append(done))
    assert seen == sorted(seen) and seen[-1] == 1.0


def test_render_refuses_bad_faces(gl_ctx, sphere):
    """Face indices past the vertices are a BuildError, not a GL crash."""
    broken = TriangleMesh(sphere.vertices, sphere.faces + 10_000, sphere.normals, True)
    view = fit_view(sphere.vertices, MeshParams(width_px=16))
    with pytest.raises(BuildError, match="^mesh: face indices out of range"):
        render_mesh(gl_ctx, broken, view)


def test_inside_out_mesh_renders_the_same(gl_ctx, sphere):
    """Reversed winding and inward normals give the same field: the seen side is outside."""
    inverted = TriangleMesh(sphere.vertices, sphere.faces[:, ::-1], -sphere.normals, True)
    params = MeshParams(width_px=40)
    first = build_mesh_shape(sphere, params, gl_ctx).shape
    second = build_mesh_shape(inverted, params, gl_ctx).shape
    np.testing.assert_array_equal(first.alpha, second.alpha)
    np.testing.assert_allclose(first.field, second.field, atol=1e-5)
