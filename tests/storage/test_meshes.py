"""Tests for server/storage/meshes.py: sniffing, decoding, limits and closure checks."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from trimesh.exchange.gltf import export_gltf

from server.storage.meshes import MeshError, decode_mesh, sniff_mesh_format

TRIANGLE_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _sphere(subdivisions: int = 2) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=subdivisions)


def _obj(mesh: trimesh.Trimesh) -> bytes:
    text = mesh.export(file_type="obj")
    assert isinstance(text, str)
    return text.encode()


def _glb(geometry: trimesh.Trimesh | trimesh.Scene) -> bytes:
    data = geometry.export(file_type="glb")
    assert isinstance(data, bytes)
    return data


@pytest.mark.parametrize(
    ("data", "kind"),
    [
        (b"glTF\x02\x00\x00\x00", "glb"),
        (b'\xef\xbb\xbf\n  {"asset": {}}', "gltf"),
        (b"# made by hand\n\no thing\nv 0 0 0\n", "obj"),
    ],
)
def test_sniff_mesh_format(data, kind):
    """GLB by its magic, glTF by its JSON object (after a BOM), OBJ by its first statement."""
    assert sniff_mesh_format(data) == kind


@pytest.mark.parametrize("data", [b"\x89PNG\r\n\x1a\n\0\0", b"hello world\n", b"solid x\nfacet"])
def test_decode_refuses_other_content(data):
    """PNG, prose and ASCII STL are none of the three formats."""
    with pytest.raises(MeshError, match="^mesh: not an OBJ, glTF or GLB file"):
        decode_mesh(data)


def test_decode_refuses_empty_bytes():
    """Zero bytes say so."""
    with pytest.raises(MeshError, match=r"^mesh: the file is empty \(0 bytes\)"):
        decode_mesh(b"")


def test_decode_refuses_too_many_bytes():
    """Bytes above max_bytes are refused before anything is parsed."""
    with pytest.raises(MeshError, match="^mesh: 32 bytes, more than the limit of 30"):
        decode_mesh(TRIANGLE_OBJ, max_bytes=30)


def test_decode_refuses_a_truncated_glb():
    """A GLB cut short cannot be decoded, and the message says which format failed."""
    with pytest.raises(MeshError, match="^mesh: cannot decode the GLB file: "):
        decode_mesh(_glb(_sphere())[:200])


def test_decode_refuses_broken_gltf_json():
    """A glTF that is not JSON is undecodable."""
    with pytest.raises(MeshError, match="^mesh: cannot decode the glTF file: not JSON"):
        decode_mesh(b'{"asset": ')


def test_decode_refuses_external_gltf_buffers():
    """A glTF whose buffers live in other files is refused: nothing but the bytes is read."""
    files = _sphere().export(file_type="gltf")
    with pytest.raises(MeshError, match="^mesh: the glTF file refers to an external file"):
        decode_mesh(files["model.gltf"])


def test_decode_refuses_a_mesh_without_faces():
    """An OBJ of vertices only has no faces."""
    with pytest.raises(MeshError, match=r"^mesh: the file has no faces"):
        decode_mesh(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n")


def test_decode_refuses_only_degenerate_faces():
    """Faces of zero area (collinear vertices) are dropped, which leaves nothing."""
    with pytest.raises(MeshError, match="^mesh: every face is degenerate"):
        decode_mesh(b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")


def test_decode_refuses_non_finite_vertices():
    """A NaN position is refused with its own message."""
    with pytest.raises(MeshError, match="^mesh: some vertex positions are not finite"):
        decode_mesh(TRIANGLE_OBJ.replace(b"v 1 0 0", b"v nan 0 0"), allow_open=True)


def test_decode_refuses_huge_coordinates():
    """Coordinates whose products would overflow are refused, not turned into NaN."""
    with pytest.raises(MeshError, match=r"^mesh: vertex coordinates beyond ±1e\+12"):
        decode_mesh(TRIANGLE_OBJ.replace(b"v 1 0 0", b"v 1e300 0 0"), allow_open=True)


def test_decode_refuses_out_of_range_indices():
    """An OBJ face naming a vertex that does not exist is undecodable."""
    with pytest.raises(MeshError, match="^mesh: cannot decode the OBJ file: "):
        decode_mesh(TRIANGLE_OBJ.replace(b"f 1 2 3", b"f 1 2 99"))


def test_decode_refuses_too_many_obj_faces_before_parsing():
    """An OBJ with more f lines than max_faces is refused by counting them."""
    with pytest.raises(MeshError, match="^mesh: at least 320 faces, more than the limit of 100"):
        decode_mesh(_obj(_sphere()), max_faces=100)


def test_decode_refuses_too_many_glb_faces():
    """A GLB above max_faces is refused."""
    with pytest.raises(MeshError, match=r"^mesh: 320 faces \(instances counted\), more than"):
        decode_mesh(_glb(_sphere()), max_faces=319)


def test_decode_counts_instances_against_the_limit():
    """Three nodes drawing one 320-face mesh count as 960 faces (no instancing bomb)."""
    scene = trimesh.Scene()
    for index in range(3):
        move = trimesh.transformations.translation_matrix([3.0 * index, 0.0, 0.0])
        scene.add_geometry(_sphere(), geom_name="ball", node_name=f"n{index}", transform=move)
    data = _glb(scene)
    with pytest.raises(MeshError, match=r"^mesh: 960 faces \(instances counted\)"):
        decode_mesh(data, max_faces=959)
    mesh = decode_mesh(data)
    assert len(mesh.faces) == 960 and mesh.closed
    np.testing.assert_allclose(mesh.vertices[:, 0].max(), 7.0)


def test_decode_refuses_a_single_triangle():
    """One triangle is an open surface: refused, naming its 3 boundary edges and the option."""
    with pytest.raises(MeshError, match=r"^mesh: not a closed surface \(3 edges on a boundary"):
        decode_mesh(TRIANGLE_OBJ)
    with pytest.raises(MeshError, match="open_surfaces='front_only'"):
        decode_mesh(TRIANGLE_OBJ)


def test_decode_refuses_an_open_sphere():
    """A sphere with its lower half removed (a bowl) is open."""
    sphere = _sphere()
    bowl = sphere.submesh([sphere.triangles_center[:, 2] > 0.0], append=True)
    with pytest.raises(MeshError, match="edges on a boundary"):
        decode_mesh(_glb(bowl))


def test_decode_refuses_a_non_manifold_edge():
    """A closed tetrahedron with a fin on one edge has an edge shared by three faces."""
    tetra = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 -1\n"
    faces = b"f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\nf 1 2 5\n"
    with pytest.raises(MeshError, match=r"1 non-manifold edges \(shared by more than two"):
        decode_mesh(tetra + faces)


def test_decode_allow_open_accepts_an_open_surface():
    """With allow_open the triangle decodes, marked not closed, its normal from its winding."""
    mesh = decode_mesh(TRIANGLE_OBJ, allow_open=True)
    assert not mesh.closed and mesh.faces.shape == (1, 3)
    np.testing.assert_allclose(mesh.normals, [[0.0, 0.0, 1.0]] * 3)


@pytest.mark.parametrize("kind", ["glb", "obj", "gltf"])
def test_decode_round_trip(kind):
    """A sphere exported as GLB, OBJ or embedded glTF decodes closed, with outward normals."""
    sphere = _sphere(3)
    if kind == "glb":
        data = _glb(sphere)
    elif kind == "obj":
        data = _obj(sphere)
    else:
        data = export_gltf(trimesh.Scene(sphere), embed_buffers=True)["model.gltf"]
    mesh = decode_mesh(data)
    assert mesh.closed and mesh.faces.shape == (1280, 3) and mesh.vertices.shape == (642, 3)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.sum(mesh.normals * mesh.vertices, axis=1), 1.0, atol=1e-3)
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64


def test_decode_keeps_creases_sharp():
    """A box's faces meet at 90° > crease_deg: 24 split vertices with axis normals."""
    mesh = decode_mesh(_glb(trimesh.creation.box()))
    assert mesh.closed and mesh.vertices.shape == (24, 3)
    np.testing.assert_allclose(np.abs(mesh.normals).max(axis=1), 1.0)


def test_decode_smooths_below_the_crease_angle():
    """With crease_deg = 180 the box shares 8 vertices whose normals point at the corners."""
    mesh = decode_mesh(_glb(trimesh.creation.box()), crease_deg=180.0)
    assert mesh.vertices.shape == (8, 3)
    expected = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    np.testing.assert_allclose(mesh.normals, expected, atol=1e-12)


def test_decode_merges_seams():
    """Vertices split by the file (texture seams, flat normals) are merged before the closure
    check, so a box exported with 24 vertices is still closed."""
    box = trimesh.creation.box()
    split = trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(36).reshape(-1, 3))
    assert decode_mesh(_obj(split)).closed
