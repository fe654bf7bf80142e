"""Rasterising 2-complexes (issue 14): Coons patches, the paper's Figures 10–12, defaults."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from server.scene.complex import Complex, from_json
from server.scene.complex_raster import coons, default_corners, face_patch, rasterize
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.lights import ray_directions
from server.scene.model import DirectionalLight, Layer, Light, Material, PointLight
from server.scene.shapemap import decode_shape_map

SIZE = 48
LO, HI = 8.0, 40.0
CENTRE = 24.0
KAPPA = 4.0 / 3.0 * math.tan(math.pi / 8.0)  # a quarter circle as one cubic
LIGHTS: list[Light] = [
    PointLight(position=(24.0, 24.0, 60.0)),
    PointLight(position=(13.3, 31.7, 30.0)),
    PointLight(position=(-50.0, 10.0, 40.0)),
    DirectionalLight(direction=(1.0, 0.3, 0.5)),
    DirectionalLight(direction=(-0.2, -1.0, 0.4)),
]


def _document(points: list[list[float]], edges: list[list[int]], faces: list[Any]) -> Complex:
    return from_json(
        {
            "format": "mock3d-complex",
            "version": 1,
            "points": points,
            "edges": [{"points": e} for e in edges],
            "faces": faces,
        }
    )


def _straight(points: list[list[float]], a: int, b: int) -> list[int]:
    """A straight cubic from point a to point b (inner points at thirds, appended)."""
    pa, pb = np.array(points[a]), np.array(points[b])
    for w in (1.0 / 3.0, 2.0 / 3.0):
        points.append(list(map(float, (1 - w) * pa + w * pb)))
    return [a, len(points) - 2, len(points) - 1, b]


def _square(
    corners: list[dict[str, Any]] | None = None, z: tuple[float, float, float, float] = (0,) * 4
) -> Complex:
    points = [[LO, LO, z[0]], [HI, LO, z[1]], [HI, HI, z[2]], [LO, HI, z[3]]]
    edges = [_straight(points, k, (k + 1) % 4) for k in range(4)]
    face: dict[str, Any] = {"edges": [0, 1, 2, 3]}
    if corners is not None:
        face["corners"] = corners
    return _document(points, edges, [face])


# h = A·dx² + B·dy² + C·dx·dy about the centre; the field is N = −∇h
A, B, C = -0.012, -0.009, 0.004


def _height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    dx, dy = x - CENTRE, y - CENTRE
    return np.asarray(A * dx * dx + B * dy * dy + C * dx * dy)


def _gradient_field(x: float, y: float) -> list[float]:
    dx, dy = x - CENTRE, y - CENTRE
    return [-(2 * A * dx + C * dy), -(2 * B * dy + C * dx)]


def _gradient_corners() -> list[dict[str, Any]]:
    return [
        {"vector": _gradient_field(x, y), "thickness": 0.5}
        for x, y in ((LO, LO), (HI, LO), (HI, HI), (LO, HI))
    ]


def _geometry(shape: np.ndarray, depth: np.ndarray | None = None) -> LayerGeometry:
    channels = {"shape": "s"} | ({"depth": "d"} if depth is not None else {})
    images = {"s": shape} | ({"d": depth} if depth is not None else {})
    return layer_geometry(Layer(id="a", channels=channels), images)


def _box_exit(x: np.ndarray, y: np.ndarray, light: Light) -> tuple[np.ndarray, np.ndarray]:
    """Where the walk from (x, y) toward the light leaves the square."""
    dx, dy = ray_directions(light, x, y, 90.0)
    reach = np.full(x.shape, np.inf)
    for p, d in ((x, dx), (y, dy)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d > 0, (p - LO) / d, np.where(d < 0, (p - HI) / d, np.inf))
        reach = np.minimum(reach, t)
    return x - reach * dx, y - reach * dy


# --- Coons interpolation ---------------------------------------------------------------


def _curves() -> tuple[Any, Any, Any, Any]:
    """Four non-linear boundary functions with values in R³ that meet at the corners."""
    p00, p10, p11, p01 = np.array([[0.0, 0, 0], [1, 0.2, 0], [1.1, 1, 0.5], [-0.1, 0.9, 1]])

    def side(a: np.ndarray, b: np.ndarray, bump: tuple[float, float, float]) -> Any:
        def f(t: np.ndarray) -> np.ndarray:
            tt = np.asarray(t)[..., None]
            wave = np.sin(np.pi * tt) * np.array(bump) + (tt * (1 - tt)) ** 2 * np.array([1, -2, 3])
            return (1 - tt) * a + tt * b + wave

        return f

    return (
        side(p00, p10, (0.0, -0.3, 0.2)),
        side(p01, p11, (0.1, 0.25, -0.4)),
        side(p00, p01, (-0.3, 0.0, 0.1)),
        side(p10, p11, (0.2, 0.1, 0.3)),
    )


def test_coons_reproduces_its_four_boundary_functions() -> None:
    bottom, top, left, right = _curves()
    t = np.linspace(0.0, 1.0, 101)
    zero, one = np.zeros_like(t), np.ones_like(t)
    assert_allclose(coons(bottom, top, left, right, t, zero), bottom(t), atol=1e-14)
    assert_allclose(coons(bottom, top, left, right, t, one), top(t), atol=1e-14)
    assert_allclose(coons(bottom, top, left, right, zero, t), left(t), atol=1e-14)
    assert_allclose(coons(bottom, top, left, right, one, t), right(t), atol=1e-14)
    # and is not simply the bilinear interpolant inside
    mid = coons(bottom, top, left, right, np.array([0.5]), np.array([0.5]))
    corners = (bottom(zero[:1]) + bottom(one[:1]) + top(zero[:1]) + top(one[:1])) / 4
    assert np.max(np.abs(mid - corners)) > 0.05


def test_coons_of_bilinear_data_is_bilinear() -> None:
    rng = np.random.default_rng(3)
    p00, p10, p11, p01 = rng.normal(size=(4, 3))

    def lerp(a: np.ndarray, b: np.ndarray) -> Any:
        return lambda t: (1 - t)[..., None] * a + t[..., None] * b

    u, v = rng.random((2, 200))
    got = coons(lerp(p00, p10), lerp(p01, p11), lerp(p00, p01), lerp(p10, p11), u, v)
    uu, vv = u[:, None], v[:, None]
    want = (1 - uu) * (1 - vv) * p00 + uu * (1 - vv) * p10 + uu * vv * p11 + (1 - uu) * vv * p01
    assert_allclose(got, want, atol=1e-14)


def test_patch_boundary_is_the_edge_vector_functions_and_the_net_is_the_coons_patch() -> None:
    complex_ = _disk()
    patch = face_patch(complex_, 1)
    t = np.linspace(0.0, 1.0, 41)
    zero, one = np.zeros_like(t), np.ones_like(t)
    assert_allclose(patch.field(t, zero), patch.edge_field(0)(t), atol=1e-12)
    assert_allclose(patch.field(one, t), patch.edge_field(1)(t), atol=1e-12)
    assert_allclose(patch.field(t, one), patch.edge_field(2)(1 - t), atol=1e-12)
    assert_allclose(patch.field(zero, t), patch.edge_field(3)(1 - t), atol=1e-12)
    u, v = np.meshgrid(t, t)
    assert_allclose(patch.position(u, v), patch.coons_position(u, v), atol=1e-10)


def test_straight_edges_interpolate_the_corner_vectors_linearly() -> None:
    corners = [
        {"vector": [0.5, 0.1]},
        {"vector": [-0.2, 0.4]},
        {"vector": [0.0, -0.6]},
        {"vector": [0.3, 0.3]},
    ]
    patch = face_patch(_square(corners), 0)
    t = np.linspace(0.0, 1.0, 11)
    want = (1 - t)[:, None] * np.array([0.5, 0.1]) + t[:, None] * np.array([-0.2, 0.4])
    assert_allclose(patch.edge_field(0)(t), want, atol=1e-12)
    # inside a straight-edged square the Coons field is the bilinear interpolant
    u, v = np.meshgrid(t, t)
    c = np.array([k["vector"] for k in corners])
    uu, vv = u[..., None], v[..., None]
    bilinear = (
        (1 - uu) * (1 - vv) * c[0] + uu * (1 - vv) * c[1] + uu * vv * c[2] + (1 - uu) * vv * c[3]
    )
    assert_allclose(patch.field(u, v), bilinear, atol=1e-12)


# --- Figures 10–12: conservative and non-conservative fields from corner vectors --------


def test_rasterized_field_decodes_to_the_patch_field() -> None:
    complex_ = _square(_gradient_corners())
    shape, depth = rasterize(complex_, SIZE, SIZE)
    assert shape.dtype == np.float32 and shape.shape == (SIZE, SIZE, 4)
    decoded = decode_shape_map(shape)
    x, y = canvas_grid(SIZE, SIZE)
    inside = (x > LO) & (x < HI) & (y > LO) & (y < HI)
    assert_array_equal(decoded.alpha, inside.astype(float))  # the edges lie on pixel edges
    want = np.stack(_gradient_field(x, y), axis=-1)
    assert_allclose(decoded.field[inside], want[inside], atol=1e-6)
    assert_allclose(decoded.thickness[inside], 0.5, atol=1e-6)
    assert_array_equal(decoded.field[~inside], 0.0)
    assert_array_equal(depth, 0.0)


@pytest.mark.parametrize("light", LIGHTS, ids=lambda light: repr(light)[:40])
def test_gradient_corner_vectors_give_that_height_under_every_light(light: Light) -> None:
    """Figure 11: corner vectors from −∇h give F0 = h(p) − h(p0), whatever the light."""
    shape, _ = rasterize(_square(_gradient_corners()), SIZE, SIZE)
    heights = layer_heights(_geometry(shape), Material(), light, SIZE, SIZE)
    x, y = canvas_grid(SIZE, SIZE)
    x0, y0 = _box_exit(x, y, light)
    want = _height(x, y) - _height(x0, y0)
    inside = heights.domain
    assert inside.sum() == 32 * 32
    assert np.max(np.abs(want[inside])) > 2.0  # a real relief, not a flat one
    error = np.abs(heights.f0 - want)
    # the bilinear alpha rounds the square's corners off: walks that leave near a corner
    corner = np.zeros(x.shape, dtype=bool)
    for cx in (LO, HI):
        for cy in (LO, HI):
            corner |= np.hypot(x0 - cx, y0 - cy) < 1.5
    assert np.max(error[inside & ~corner]) < 0.01
    assert np.max(error[inside]) < 0.25


def _circulation(corners: list[dict[str, Any]]) -> float:
    """Heights under a light along x minus those under a light along y: for a height field
    ``h(px, y_top) − h(x_left, py)``, a sum of a function of x and one of y, so its second
    difference over a rectangle vanishes; in general that difference is the curl's integral."""
    geometry = _geometry(rasterize(_square(corners), SIZE, SIZE)[0])
    along_x = DirectionalLight(direction=(-1.0, 0.0, 1.0))
    along_y = DirectionalLight(direction=(0.0, -1.0, 1.0))
    d = (
        layer_heights(geometry, Material(), along_x, SIZE, SIZE).f0
        - layer_heights(geometry, Material(), along_y, SIZE, SIZE).f0
    )
    r0, r1 = 10, 37
    return float(d[r1, r1] - d[r1, r0] - d[r0, r1] + d[r0, r0])


def test_turning_one_corner_vector_makes_the_field_non_conservative() -> None:
    """Figure 12: the same patch, one corner vector turned: the heights under two lights
    differ by more than any height field's would."""
    conservative = _gradient_corners()
    turned = [dict(c) for c in conservative]
    n0, n1 = turned[2]["vector"]
    turned[2]["vector"] = [-n1, n0]  # a quarter turn
    assert abs(_circulation(conservative)) < 0.01
    assert abs(_circulation(turned)) > 1.0
    shape, _ = rasterize(_square(turned), SIZE, SIZE)
    light = LIGHTS[3]
    heights = layer_heights(_geometry(shape), Material(), light, SIZE, SIZE)
    x, y = canvas_grid(SIZE, SIZE)
    x0, y0 = _box_exit(x, y, light)
    assert np.max(np.abs(heights.f0 - (_height(x, y) - _height(x0, y0)))[heights.domain]) > 1.0


def test_heights_of_a_conservative_patch_agree_between_lights_up_to_the_boundary() -> None:
    """For a field with h = 0 on the boundary the height is the same under every light."""
    # h = −k·(x−LO)(HI−x) is 0 on the left and right sides: lights along x see the same h
    k = 0.004
    corners = [{"vector": [k * (2 * x - LO - HI), 0.0]} for x in (LO, HI, HI, LO)]
    geometry = _geometry(rasterize(_square(corners), SIZE, SIZE)[0])
    a = layer_heights(geometry, Material(), DirectionalLight(direction=(1.0, 0.0, 1.0)), SIZE, SIZE)
    b = layer_heights(
        geometry, Material(), DirectionalLight(direction=(-1.0, 0.0, 1.0)), SIZE, SIZE
    )
    x, _ = canvas_grid(SIZE, SIZE)
    want = k * (x - LO) * (HI - x)
    assert_allclose(a.f0[a.domain], want[a.domain], atol=0.02)
    assert_allclose(b.f0[b.domain], want[b.domain], atol=0.02)


# --- default corners on a curved boundary ------------------------------------------------


def _disk(radius: float = 20.0, inner: float = 7.0) -> Complex:
    """A disk of five faces: a centre square and four ring faces whose outer edges are
    quarter circles (one cubic each); every corner left to the defaults."""
    points: list[list[float]] = []
    square, rim = [], []
    for k in range(4):
        angle = math.pi / 4 + k * math.pi / 2
        square.append(len(points))
        points.append(
            [
                CENTRE + inner * math.cos(angle) * math.sqrt(2),
                CENTRE + inner * math.sin(angle) * math.sqrt(2),
                0.0,
            ]
        )
        rim.append(len(points))
        points.append([CENTRE + radius * math.cos(angle), CENTRE + radius * math.sin(angle), 0.0])
    edges: list[list[int]] = []
    square_edges = []
    for k in range(4):
        square_edges.append(len(edges))
        edges.append(_straight(points, square[k], square[(k + 1) % 4]))
    spokes = []
    for k in range(4):
        spokes.append(len(edges))
        edges.append(_straight(points, square[k], rim[k]))
    arcs = []
    for k in range(4):
        a0, a1 = math.pi / 4 + k * math.pi / 2, math.pi / 4 + (k + 1) * math.pi / 2
        p0, p3 = np.array(points[rim[k]][:2]), np.array(points[rim[(k + 1) % 4]][:2])
        t0 = np.array([-math.sin(a0), math.cos(a0)])
        t1 = np.array([-math.sin(a1), math.cos(a1)])
        h = KAPPA * radius
        points.append([*(p0 + h * t0), 0.0])
        points.append([*(p3 - h * t1), 0.0])
        arcs.append(len(edges))
        edges.append([rim[k], len(points) - 2, len(points) - 1, rim[(k + 1) % 4]])
    faces: list[Any] = [{"edges": square_edges}]
    for k in range(4):
        # ring face k: outer arc, spoke k+1 (inward), square edge k (backwards), spoke k
        faces.append({"edges": [arcs[k], spokes[(k + 1) % 4], square_edges[k], spokes[k]]})
    return _document(points, edges, faces)


def test_default_corners_are_outward_normals_of_the_silhouette_and_zero_inside() -> None:
    complex_ = _disk()
    corners = default_corners(complex_)
    assert all(c.vector == (0.0, 0.0) for c in corners[0])  # the centre face: inner vertices
    ring = corners[1]
    for corner, angle in ((ring[0], math.pi / 4), (ring[1], 3 * math.pi / 4)):
        assert_allclose(corner.vector, (math.cos(angle), math.sin(angle)), atol=1e-12)
    assert ring[2].vector == (0.0, 0.0) and ring[3].vector == (0.0, 0.0)
    assert all(c.thickness == 1.0 for face in corners for c in face)
    # a lone square: the bisectors at its four sharp corners
    lone = default_corners(_square())[0]
    h = math.sqrt(0.5)
    assert_allclose([c.vector for c in lone], [(-h, -h), (h, -h), (h, h), (-h, h)], atol=1e-12)


def test_default_field_stays_perpendicular_to_a_curved_boundary() -> None:
    complex_ = _disk()
    for f in range(1, 5):
        patch = face_patch(complex_, f)
        t = np.linspace(0.0, 1.0, 201)
        along = patch.field(t, np.zeros_like(t))
        xy = patch.position(t, np.zeros_like(t))[:, :2]
        p = patch.edges[0, :, :2]
        tt = t[:, None]
        d = 3 * (
            (1 - tt) ** 2 * (p[1] - p[0])
            + 2 * tt * (1 - tt) * (p[2] - p[1])
            + tt**2 * (p[3] - p[2])
        )
        tangent = d / np.linalg.norm(d, axis=1, keepdims=True)
        assert_allclose(np.sum(along * tangent, axis=1), 0.0, atol=1e-12)
        assert_allclose(np.linalg.norm(along, axis=1), 1.0, atol=1e-12)
        outward = xy - CENTRE
        assert np.all(np.sum(along * outward, axis=1) > 0.0)
    # and so does the rasterised field near the rim
    shape, _ = rasterize(complex_, SIZE, SIZE)
    decoded = decode_shape_map(shape)
    x, y = canvas_grid(SIZE, SIZE)
    rho = np.hypot(x - CENTRE, y - CENTRE)
    near_rim = (decoded.alpha == 1.0) & (rho > 18.5)
    assert near_rim.sum() > 50
    radial = np.stack([x - CENTRE, y - CENTRE], axis=-1) / rho[..., None]
    n = decoded.field[near_rim]
    cross = n[:, 0] * radial[near_rim][:, 1] - n[:, 1] * radial[near_rim][:, 0]
    assert np.max(np.abs(cross)) < 0.01
    assert np.min(np.sum(n * radial[near_rim], axis=1)) > 0.8
    # the domain is the disk, anti-aliased
    assert_allclose(decoded.alpha.sum(), math.pi * 20.0**2, rtol=5e-3)
    fringe = (decoded.alpha > 0) & (decoded.alpha < 1)
    assert fringe.sum() > 50


# --- visibility, overlaps, depth -------------------------------------------------------


def _two_squares(visible: tuple[bool, bool]) -> Complex:
    """Two overlapping squares, [8, 32]² and [16, 40]², with constant fields."""
    points: list[list[float]] = []
    edges: list[list[int]] = []
    faces: list[Any] = []
    for (lo, hi), vector, shown in zip(
        ((8.0, 32.0), (16.0, 40.0)), ((0.5, 0.0), (0.0, -0.5)), visible, strict=True
    ):
        first = len(points)
        points += [[lo, lo, 0.0], [hi, lo, 0.0], [hi, hi, 0.0], [lo, hi, 0.0]]
        ids = [len(edges) + k for k in range(4)]
        edges += [_straight(points, first + k, first + (k + 1) % 4) for k in range(4)]
        faces.append({"edges": ids, "visible": shown, "corners": [{"vector": list(vector)}] * 4})
    return _document(points, edges, faces)


def test_invisible_faces_give_no_pixels() -> None:
    shape, depth = rasterize(_two_squares((False, False)), SIZE, SIZE)
    assert_array_equal(shape[..., 3], 0.0)
    assert_array_equal(depth, 0.0)
    alone = decode_shape_map(rasterize(_two_squares((False, True)), SIZE, SIZE)[0])
    x, y = canvas_grid(SIZE, SIZE)
    second = (x > 16) & (x < 40) & (y > 16) & (y < 40)
    assert_array_equal(alone.alpha, second.astype(float))


def test_later_faces_cover_earlier_ones() -> None:
    decoded = decode_shape_map(rasterize(_two_squares((True, True)), SIZE, SIZE)[0])
    assert_allclose(decoded.field[20, 20], (0.0, -0.5), atol=1e-6)  # both: the second
    assert_allclose(decoded.field[10, 10], (0.5, 0.0), atol=1e-6)  # only the first
    assert decoded.alpha[20, 20] == 1.0


def test_a_z_only_edit_leaves_the_domain_and_field_unchanged_and_moves_depth() -> None:
    flat = _square(_gradient_corners())
    raised = _square(_gradient_corners(), z=(0.0, 10.0, 20.0, 10.0))
    moved = raised.model_copy(
        update={
            "points": [(x, y, z + 3.0 * math.sin(i)) for i, (x, y, z) in enumerate(raised.points)]
        }
    )
    base_shape, base_depth = rasterize(flat, SIZE, SIZE)
    for edited in (raised, moved):
        shape, depth = rasterize(edited, SIZE, SIZE)
        assert_array_equal(shape[..., 3], base_shape[..., 3])
        assert_array_equal(shape, base_shape)
        assert np.max(np.abs(depth - base_depth)) > 5.0
    # the bilinear corners z = 10·(u + v) give that depth at the pixel centres
    _, depth = rasterize(raised, SIZE, SIZE)
    x, y = canvas_grid(SIZE, SIZE)
    inside = base_shape[..., 3] > 0
    want = 10.0 * ((x - LO) + (y - LO)) / (HI - LO)
    assert_allclose(depth[inside], want[inside], atol=1e-4)
    assert_array_equal(depth[~inside], 0.0)


def test_depth_channel_renders_the_patch_z() -> None:
    """The patch's z through the layer's depth channel (Z = value·D): F0 gains z(p) − z(p0)."""
    raised = _square([{"vector": [0.0, 0.0]}] * 4, z=(0.0, 12.0, 12.0, 0.0))
    shape, depth = rasterize(raised, SIZE, SIZE)
    light = DirectionalLight(direction=(-1.0, 0.0, 1.0))  # walks run to −x, leave at x = LO
    heights = layer_heights(_geometry(shape, depth / SIZE), Material(), light, SIZE, SIZE)
    x, _ = canvas_grid(SIZE, SIZE)
    # the channel extends from the outermost pixel centre (LO + ½) to the boundary
    want = 12.0 * (x - (LO + 0.5)) / (HI - LO)
    assert_allclose(heights.f0[heights.domain], want[heights.domain], atol=0.05)


def test_interior_points_move_depth_not_the_silhouette() -> None:
    flat = _square(_gradient_corners())
    data = flat.model_dump()
    extra = len(data["points"])
    thirds = (LO + 32 / 3, LO + 64 / 3)
    data["points"] += [[x, y, 9.0] for y in thirds for x in thirds]  # row-major, rows along v
    data["faces"][0]["interior"] = [extra, extra + 1, extra + 2, extra + 3]
    shape, depth = rasterize(from_json(data), SIZE, SIZE)
    assert_array_equal(shape, rasterize(flat, SIZE, SIZE)[0])
    x, y = canvas_grid(SIZE, SIZE)
    u, v = (x - LO) / (HI - LO), (y - LO) / (HI - LO)
    want = 9.0 * (3 * u * (1 - u)) * (3 * v * (1 - v))  # B1 + B2 = 3t(1 − t)
    inside = shape[..., 3] == 1.0
    assert_allclose(depth[inside], want[inside], atol=1e-4)


def test_bad_sizes_are_refused() -> None:
    with pytest.raises(ValueError, match="width"):
        rasterize(_square(), 0, 10)
    with pytest.raises(ValueError, match="supersample"):
        rasterize(_square(), 10, 10, supersample=4)
