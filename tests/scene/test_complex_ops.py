"""Operations on 2-complexes (server/scene/complex_ops.py): validity, quads, F and χ."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.complex import Complex, face_corners, from_json, to_json
from server.scene.complex_ops import (
    edge_faces,
    euler_characteristic,
    extrude,
    grid,
    insert_handle,
    insert_quad,
    move_points,
    polygon,
    remove_quad,
    split_edge,
    split_face,
    thicken,
    toroid,
    wrinkle,
)
from server.scene.complex_raster import rasterize


def _valid(c: Complex) -> Complex:
    """The result round-trips and every face is a quad whose four edges close."""
    assert from_json(to_json(c)) == c
    for f, face in enumerate(c.faces):
        assert len(face.edges) == 4
        corners, _ = face_corners(c, f)
        assert len(corners) == 4
    return c


@pytest.fixture
def g3() -> Complex:
    return grid(0.0, 0.0, 30.0, 30.0, 3, 3)


def test_grid_is_a_disk() -> None:
    """A c×r grid: c·r faces, a disk, χ = 1."""
    c = _valid(grid(1.0, 2.0, 40.0, 20.0, 4, 2))
    assert len(c.faces) == 8 and euler_characteristic(c) == 1


def test_polygon_is_a_disk_of_triangles() -> None:
    """sides triangles (quads with a zero-length edge at the centre): a disk, χ = 1."""
    c = _valid(polygon(10.0, 10.0, 8.0, 6))
    assert len(c.faces) == 6 and euler_characteristic(c) == 1
    assert sum(len(set(e.points)) == 1 for e in c.edges) == 6


def test_toroid_is_an_annulus() -> None:
    """A ring of quads: χ = 0."""
    c = _valid(toroid(0.0, 0.0, 10.0, 5.0, 8))
    assert len(c.faces) == 8 and euler_characteristic(c) == 0


def test_thicken_tree_is_a_disk() -> None:
    """A Y (3 segments, one joint of 3): 3 strips + 3 joint triangles, χ = 4 − 3 = 1."""
    c = _valid(thicken([(0, 0), (10, 0), (20, 5), (10, -10)], [(0, 1), (1, 2), (1, 3)], 2.0))
    assert len(c.faces) == 6 and euler_characteristic(c) == 1


def test_thicken_cycle_is_an_annulus() -> None:
    """A triangle graph (joints of 2 share end edges): 3 strips, χ = 3 − 3 = 0."""
    c = _valid(thicken([(0, 0), (10, 0), (5, 8)], [(0, 1), (1, 2), (2, 0)], 2.0))
    assert len(c.faces) == 3 and euler_characteristic(c) == 0


def test_thicken_rejects_a_missing_point() -> None:
    """A segment naming no point is refused, naming it."""
    with pytest.raises(ValueError, match=r"edges\[0\]: point 5 does not exist"):
        thicken([(0, 0), (1, 0)], [(0, 5)], 1.0)


def test_split_edge_runs_boundary_to_boundary(g3: Complex) -> None:
    """A top edge of a 3×3 grid: its column of 3 faces split, F + 3, χ unchanged (1)."""
    c = _valid(split_edge(g3, 0, 0.25))
    assert len(c.faces) == 12 and euler_characteristic(c) == 1
    assert g3 == grid(0.0, 0.0, 30.0, 30.0, 3, 3)  # the input is unchanged


def test_split_edge_closes_round_a_toroid() -> None:
    """A radial edge of a ring: every face split once, F doubles, χ stays 0."""
    c = _valid(split_edge(toroid(0.0, 0.0, 10.0, 5.0, 8), 0))
    assert len(c.faces) == 16 and euler_characteristic(c) == 0


def test_split_edge_point_lies_on_the_curve(g3: Complex) -> None:
    """de Casteljau: the split point of a straight edge at t is its point at t."""
    c = split_edge(g3, 0, 0.25)
    assert any(np.allclose(p, (2.5, 0.0, 0.0)) for p in c.points)


def test_split_edge_rejects_a_missing_edge(g3: Complex) -> None:
    """An edge that does not exist is named."""
    with pytest.raises(ValueError, match="edge 99 does not exist"):
        split_edge(g3, 99)


def test_split_face_adds_one_face(g3: Complex) -> None:
    """A diagonal split: F + 1, χ unchanged."""
    c = _valid(split_face(g3, 4, 1))
    assert len(c.faces) == 10 and euler_characteristic(c) == 1


def test_split_face_rejects_a_missing_face(g3: Complex) -> None:
    """A face that does not exist is named."""
    with pytest.raises(ValueError, match="face 9 does not exist"):
        split_face(g3, 9)


def test_insert_quad_on_the_boundary(g3: Complex) -> None:
    """V + 2, E + 3, F + 1: χ unchanged; the new quad lies outside (y < 0 above the top)."""
    c = _valid(insert_quad(g3, 0, 5.0))
    assert len(c.faces) == 10 and euler_characteristic(c) == 1
    assert min(p[1] for p in c.points) == pytest.approx(-5.0)


def test_insert_quad_rejects_an_inner_edge(g3: Complex) -> None:
    """An edge with two faces is not on the boundary."""
    inner = g3.faces[4].edges[0]
    with pytest.raises(ValueError, match=f"edge {inner} has 2 faces"):
        insert_quad(g3, inner, 5.0)


def test_insert_handle_gives_an_edge_three_faces(g3: Complex) -> None:
    """The true 2-complex: the edge has three faces, F + 1, χ unchanged."""
    inner = g3.faces[4].edges[0]
    c = _valid(insert_handle(g3, inner, (0.0, -5.0, 3.0)))
    assert len(edge_faces(c)[inner]) == 3
    assert len(c.faces) == 10 and euler_characteristic(c) == 1


def test_insert_handle_rejects_a_boundary_edge(g3: Complex) -> None:
    """A boundary edge (one face) is refused, naming it."""
    with pytest.raises(ValueError, match="edge 0 has 1 face: insert_handle"):
        insert_handle(g3, 0, (0.0, -5.0, 3.0))


def test_remove_quad_corner_keeps_a_disk(g3: Complex) -> None:
    """A corner face: F − 1, its 2 boundary edges and corner vertex go, χ unchanged."""
    c = _valid(remove_quad(g3, 0))
    assert len(c.faces) == 8 and euler_characteristic(c) == 1
    assert len(c.edges) == len(g3.edges) - 2


def test_remove_quad_inner_makes_a_hole(g3: Complex) -> None:
    """The centre face: F − 1, nothing else goes, χ = 0 (an annulus)."""
    c = _valid(remove_quad(g3, 4))
    assert len(c.faces) == 8 and euler_characteristic(c) == 0
    assert len(c.points) == len(g3.points)


def test_extrude_adds_a_quad_per_boundary_edge(g3: Complex) -> None:
    """One inner face: 4 side quads, F + 4, χ unchanged; the face moved by the offset."""
    c = _valid(extrude(g3, [4], (1.0, 0.0, 5.0)))
    assert len(c.faces) == 13 and euler_characteristic(c) == 1
    corners, _ = face_corners(c, 4)
    assert sorted(c.points[p] for p in corners)[0] == (11.0, 10.0, 5.0)


def test_extrude_rejects_a_face_named_twice(g3: Complex) -> None:
    """A group naming a face twice is refused."""
    with pytest.raises(ValueError, match="named twice"):
        extrude(g3, [1, 1], (0.0, 0.0, 1.0))


def test_wrinkle_moves_only_z_inside(g3: Complex) -> None:
    """F and χ unchanged, x, y of every old point unchanged, inner points off z = 0."""
    c = _valid(wrinkle(g3, list(range(9)), 3.0, 1.0, angle_deg=45.0))
    assert len(c.faces) == 9 and euler_characteristic(c) == 1
    assert [p[:2] for p in c.points[: len(g3.points)]] == [p[:2] for p in g3.points]
    assert any(p[2] != 0 for p in c.points)


def test_move_points_sets_coordinates(g3: Complex) -> None:
    """None keeps a coordinate; given ones are set."""
    c = move_points(g3, {0: (None, 4.0, 2.0)})
    assert c.points[0] == (0.0, 4.0, 2.0) and g3.points[0] == (0.0, 0.0, 0.0)


def test_move_points_rejects_a_missing_point(g3: Complex) -> None:
    """A point that does not exist is named."""
    with pytest.raises(ValueError, match="point 999 does not exist"):
        move_points(g3, {999: (None, None, 1.0)})


@pytest.mark.parametrize("edit", ["move_points", "wrinkle"])
def test_z_only_edit_keeps_the_silhouette(edit: str) -> None:
    """A z-only edit leaves the rasterised alpha unchanged (complex_raster.rasterize) while the
    depth changes."""
    c = grid(3.0, 3.0, 18.0, 18.0, 2, 2)
    if edit == "move_points":
        edited = move_points(c, dict.fromkeys(range(len(c.points)), (None, None, 7.0)))
    else:
        edited = wrinkle(c, [0, 1, 2, 3], 4.0, 1.5)
    shape, depth = rasterize(c, 24, 24, supersample=3)
    shape_z, depth_z = rasterize(edited, 24, 24, supersample=3)
    np.testing.assert_array_equal(shape_z[..., 3], shape[..., 3])
    assert not np.array_equal(depth_z, depth)
