"""Ray grids drawn only as far as the region they serve (lib/rows.glsl, rows.vert).

The scans' and band scans' grids are drawn band by band of rays, each up to a margin past
the farthest point of the layer's rectangle (or the canvas) that its rays reach; the texels
past those ends are never drawn. Two things hold that: the ends reach every sample that a
point of the region reads (held here on the layouts, independently of the shaders), and no
pass reads a texel past them (held by frames drawn with every grid target filled with NaN
first, which must come out the same to the bit as frames drawn into clean targets).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from server.render.frame import Frame
from server.render.glsl import ShaderSourceError
from server.render.quality import LEVELS, SCAN_OVERSAMPLE
from server.render.registry import ROW_BANDS, VERTICES, load_registry
from server.render.relight import render
from server.render.scan_passes import (
    ROW_END_MARGIN,
    ROW_TILE,
    parallel_row_ends,
    polar_row_ends,
)
from server.render.shaders import SHADER_ROOT, registry
from server.scene.demo import build_demo
from server.scene.fields import ring_shape
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Light,
    Placement,
    PointLight,
)
from server.scene.rayscan import layer_corners
from server.scene.scan import ParallelLayout, PolarLayout, parallel_layout, polar_layout
from server.scene.shadow_scan import ray_family

N = 96
PLAIN = Placement()
ROTATED = Placement(x=30.0, y=12.0, rotation_deg=35.0, scale=0.6)


def test_the_band_count_is_the_shaders() -> None:
    text = (SHADER_ROOT / "lib" / "rows.glsl").read_text(encoding="utf-8")
    match = re.search(r"const int ROW_BANDS = (\d+);", text)
    assert match is not None and int(match.group(1)) == ROW_BANDS
    assert VERTICES["rows.vert"] == 6 * ROW_BANDS


def test_every_program_draws_a_known_number_of_vertices() -> None:
    programs = registry().programs.values()
    assert {spec.name: spec.vertices for spec in programs if spec.vertices != 3} == dict.fromkeys(
        (
            "scan_warp",
            "scan_step",
            "scan_join",
            "scan_corners",
            "band_warp",
            "band_step",
            "band_first",
            "band_join",
        ),
        6 * ROW_BANDS,
    )
    text = '{"programs": {"p": {"vertex": "p.vert", "fragment": "p.frag", "uniforms": {}}}}'
    with pytest.raises(ShaderSourceError, match="'p.vert' draws no known number of vertices"):
        _ = load_registry(text).program("p").vertices


def _points(polygon: np.ndarray, count: int, seed: int) -> np.ndarray:
    """``count`` random points of the convex ``polygon`` (corners in order round it), its
    corners and points along its edges included."""
    rng = np.random.default_rng(seed)
    low, high = polygon.min(axis=0), polygon.max(axis=0)
    inside = []
    while sum(len(chunk) for chunk in inside) < count:
        q = rng.uniform(low, high, size=(4 * count, 2))
        keep = np.ones(len(q), dtype=bool)
        for i in range(len(polygon)):
            a, b = polygon[i], polygon[(i + 1) % len(polygon)]
            cross = (b[0] - a[0]) * (q[:, 1] - a[1]) - (b[1] - a[1]) * (q[:, 0] - a[0])
            keep &= cross >= 0.0
        inside.append(q[keep])
    edges = [
        polygon[i] + t * (polygon[(i + 1) % len(polygon)] - polygon[i])
        for i in range(len(polygon))
        for t in np.linspace(0.0, 1.0, 97)
    ]
    return np.concatenate([np.concatenate(inside)[:count], np.array(edges)])


def _counter_clockwise(corners: np.ndarray) -> np.ndarray:
    polygon = corners[[0, 1, 3, 2]]
    area = sum(
        polygon[i][0] * polygon[(i + 1) % 4][1] - polygon[(i + 1) % 4][0] * polygon[i][1]
        for i in range(4)
    )
    return polygon if area > 0 else polygon[::-1]


def _check(
    ends: dict, points: np.ndarray, rays_of: Callable[[np.ndarray], tuple], samples: int
) -> float:
    """Every sample a point reads lies before its ray's end: the corners' rays a0, a1 and
    samples j0, j0 + 1 (heights_lookup), and the sample past it where the grid has one
    (scan_corners reads the warp there); returns the fraction of the grid drawn."""
    rows, band_ends = ends["u_band_rows"], np.array(ends["u_band_ends"])
    count = ends["u_grid"][1]
    assert ends["u_grid"][0] == samples and len(band_ends) == ROW_BANDS
    af, jf = rays_of(points)
    j0 = np.clip(np.floor(jf), 0, samples - 2).astype(int)
    for a in rays_of.neighbours(np.floor(af).astype(int), count):  # type: ignore[attr-defined]
        end = band_ends[np.minimum(a // rows, ROW_BANDS - 1)]
        # (scan_corners reads no warp past the grid's last sample)
        short = (j0 + 1 >= end) | ((j0 + 2 >= end) & (j0 + 2 < samples))
        assert not short.any(), (
            f"{short.sum()} points read past their ray's end: e.g. ray {a[short][0]}, "
            f"sample {j0[short][0] + 2}, end {end[short][0]}"
        )
    drawn = sum(
        int(band_ends[b]) * max(0, min(count, (b + 1) * rows) - b * rows) for b in range(ROW_BANDS)
    )
    return drawn / (count * samples)


def _polar(lay_theta0: float, dtheta: float, s0: float, h: float, foot, count: int, full: bool):
    def rays_of(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        offset = q - np.asarray(foot)
        theta = np.arctan2(offset[:, 1], offset[:, 0])
        if full:
            af = np.mod(theta, 2 * math.pi) / dtheta
        else:
            af = (np.mod(theta - lay_theta0 + math.pi, 2 * math.pi) - math.pi) / dtheta
        return af, (np.hypot(offset[:, 0], offset[:, 1]) - s0) / h

    def neighbours(a0: np.ndarray, n: int) -> list[np.ndarray]:
        if full:
            return [np.mod(a0, n), np.mod(a0 + 1, n)]
        return [np.clip(a0, 0, n - 1), np.clip(a0 + 1, 0, n - 1)]

    rays_of.neighbours = neighbours  # type: ignore[attr-defined]
    return rays_of


def _parallel(normal, d, u0: float, v0: float, h: float):
    def rays_of(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (q @ np.asarray(normal) - u0) / h, (q @ np.asarray(d) - v0) / h

    def neighbours(a0: np.ndarray, n: int) -> list[np.ndarray]:
        return [np.clip(a0, 0, n - 1), np.clip(a0 + 1, 0, n - 1)]

    rays_of.neighbours = neighbours  # type: ignore[attr-defined]
    return rays_of


def _geometry(placement: Placement) -> LayerGeometry:
    layer = Layer(id="a", channels={"shape": "s"}, placement=placement)
    return layer_geometry(layer, {"s": ring_shape(N, N, 15.0, 42.0)})


FEET = {
    "inside": (48.3, 45.2),
    "near a corner": (3.0, 90.5),
    "outside": (-30.0, 20.0),
    "far outside": (400.0, -250.0),
}
PLACEMENTS = {"canvas": PLAIN, "rotated": ROTATED}


@pytest.mark.parametrize("angular", [1.0, 0.5])
@pytest.mark.parametrize("oversample", [SCAN_OVERSAMPLE, 1.0])
@pytest.mark.parametrize("placement", PLACEMENTS, ids=str)
@pytest.mark.parametrize("foot", FEET, ids=str)
def test_polar_ends_reach_what_the_layer_reads(
    foot: str, placement: str, oversample: float, angular: float
) -> None:
    geometry = _geometry(PLACEMENTS[placement])
    lay = polar_layout(geometry, np.array(FEET[foot]), oversample, angular)
    assert isinstance(lay, PolarLayout)
    polygon = _counter_clockwise(layer_corners(geometry))
    ends = polar_row_ends(
        [tuple(p) for p in polygon],
        FEET[foot],
        lay.theta0,
        lay.dtheta,
        lay.s0,
        lay.h,
        lay.count,
        lay.samples,
    )
    rays_of = _polar(lay.theta0, lay.dtheta, lay.s0, lay.h, FEET[foot], lay.count, lay.full)
    _check(ends, _points(polygon, 20000, 1), rays_of, lay.samples)


@pytest.mark.parametrize(("foot", "most"), [((230.0, 200.0), 0.75), ((12.0, 500.0), 0.45)])
def test_the_ends_cut_a_full_levels_grid(foot: tuple[float, float], most: float) -> None:
    """At the full level's oversample on a 512² layer (bands of 64 rays, 86 bands' worth), the
    drawn part of the grid of a light over the layer: its middle, and near a corner."""
    layer = Layer(id="a", channels={"shape": "s"})
    geometry = layer_geometry(layer, {"s": ring_shape(512, 512, 80.0, 220.0)})
    lay = polar_layout(geometry, np.array(foot), SCAN_OVERSAMPLE)
    polygon = _counter_clockwise(layer_corners(geometry))
    ends = polar_row_ends(
        [tuple(p) for p in polygon], foot, lay.theta0, lay.dtheta, lay.s0, lay.h, lay.count,
        lay.samples,
    )  # fmt: skip
    rays_of = _polar(lay.theta0, lay.dtheta, lay.s0, lay.h, foot, lay.count, lay.full)
    assert _check(ends, _points(polygon, 20000, 4), rays_of, lay.samples) < most


@pytest.mark.parametrize("direction", [(0.6, -0.3), (1.0, 0.0), (-0.2, -0.9), (0.5, 0.5)])
@pytest.mark.parametrize("placement", PLACEMENTS, ids=str)
def test_parallel_ends_reach_what_the_layer_reads(
    direction: tuple[float, float], placement: str
) -> None:
    geometry = _geometry(PLACEMENTS[placement])
    d = np.array(direction) / np.hypot(*direction)
    lay = parallel_layout(geometry, d, SCAN_OVERSAMPLE)
    assert isinstance(lay, ParallelLayout)
    polygon = _counter_clockwise(layer_corners(geometry))
    dd = (float(d[0]), float(d[1]))
    ends = parallel_row_ends(
        [tuple(p) for p in polygon], lay.normal, dd, lay.u0, lay.v0, lay.h, lay.count, lay.samples
    )
    rays_of = _parallel(lay.normal, dd, lay.u0, lay.v0, lay.h)
    _check(ends, _points(polygon, 20000, 2), rays_of, lay.samples)


@pytest.mark.parametrize(
    "light",
    [
        PointLight(position=(48.3, 45.2, 40.0)),
        PointLight(position=(-30.0, 20.0, 50.0)),
        DirectionalLight(direction=(0.6, -0.3, 0.5)),
        DirectionalLight(direction=(-0.1, 0.9, 0.4)),
    ],
    ids=["point inside", "point outside", "directional", "directional up"],
)
def test_band_family_ends_reach_the_whole_canvas(light: Light) -> None:
    """The band scans' grids serve every receiver of the canvas (band_query reads the ray
    nearest it, and samples before its own)."""
    width, height = N, 80
    family = ray_family(light, width, height, SCAN_OVERSAMPLE)
    count = family.origins.shape[0]
    canvas = np.array([[-1.0, -1.0], [width + 1.0, -1.0], [width + 1.0, height + 1.0]])
    canvas = np.concatenate([canvas, [[-1.0, height + 1.0]]])
    corners = [tuple(map(float, p)) for p in canvas]
    if family.kind == "parallel":
        normal = (float(family.normal[0]), float(family.normal[1]))
        d = (float(family.d[0]), float(family.d[1]))
        ends = parallel_row_ends(
            corners, normal, d, family.u0, family.v0, family.h, count, family.samples
        )
        rays_of = _parallel(normal, d, family.u0, family.v0, family.h)
    else:
        foot = (float(family.foot[0]), float(family.foot[1]))
        ends = polar_row_ends(
            corners, foot, family.theta0, family.dtheta, family.s0, family.h, count, family.samples
        )
        rays_of = _polar(
            family.theta0, family.dtheta, family.s0, family.h, foot, count, family.wrap
        )
    receivers = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    _check(ends, _points(receivers, 20000, 3), rays_of, family.samples)


def test_a_band_past_every_point_draws_nothing_and_a_wide_wedge_is_not_cut() -> None:
    square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    # rays leaving the foot away from the square: nothing to draw
    away = polar_row_ends(square, (-5.0, 5.0), math.pi - 0.1, 0.2 / 63, 0.0, 1.0, 64, 40)
    assert away["u_band_ends"] == [0] * ROW_BANDS
    # four rays round the foot, one band (of ROW_TILE rays): its wedge spans more than a
    # half-turn, so it takes the whole square (its farthest corner, sqrt(50) away, and the
    # margin)
    few = polar_row_ends(square, (5.0, 5.0), 0.0, math.pi / 2, 0.0, 1.0, 4, 40)
    assert few["u_band_rows"] == ROW_TILE
    assert few["u_band_ends"][0] == math.ceil(math.sqrt(50.0)) + ROW_END_MARGIN
    assert few["u_band_ends"][1:] == [0] * (ROW_BANDS - 1)


def _documents() -> dict[str, tuple[Document, dict[str, np.ndarray]]]:
    ring = ring_shape(N, N, 15.0, 42.0, twist=0.3)
    # the ring's field over the whole of its rectangle: a domain that reaches the rectangle's
    # border, where the grids' ends are nearest what is read
    filled = ring.copy()
    filled[..., 3] = 1.0
    images = {"s": ring, "f": filled}

    def one(light: Light, placement: Placement = PLAIN, shape: str = "s") -> Document:
        layer = Layer(id="a", channels={"shape": shape}, placement=placement)
        return Document(id="rows", canvas=Canvas(width=N, height=N), lights=[light], layers=[layer])

    demo, demo_images = build_demo(N)
    return {
        "point inside": (one(PointLight(position=(48.3, 45.2, 40.0))), images),
        "point outside": (one(PointLight(position=(-30.0, 20.0, 50.0))), images),
        "directional": (one(DirectionalLight(direction=(0.6, -0.3, 0.5))), images),
        "rotated layer": (one(PointLight(position=(40.0, 60.0, 45.0)), ROTATED), images),
        "filled, point inside": (one(PointLight(position=(30.3, 61.2, 40.0)), shape="f"), images),
        "filled, rotated": (one(PointLight(position=(150.0, 40.0, 60.0)), ROTATED, "f"), images),
        "filled, directional": (
            one(DirectionalLight(direction=(0.5, 0.5, 0.6)), shape="f"),
            images,
        ),
        "demo": (demo, demo_images),
    }


DOCUMENTS = _documents()


@pytest.mark.gl
@pytest.mark.parametrize("poison", [math.nan, 1.0], ids=["nan", "one"])
@pytest.mark.parametrize("level", ["full", "quarter"])
@pytest.mark.parametrize("case", DOCUMENTS, ids=str)
def test_no_pass_reads_a_grid_past_its_ends(
    gl_frame: Frame, monkeypatch: pytest.MonkeyPatch, case: str, level: str, poison: float
) -> None:
    """Frames drawn with every target a pass fills only in part (``cleared=False``: the ray
    grids) filled first with NaN, or with 1 (which every flag of the grids reads as set: a
    NaN compares false), are the frames of such targets cleared to 0, to the bit: heights,
    visibility, AO and the image."""
    document, images = DOCUMENTS[case]
    quality = {q.name: q for q in LEVELS}[level]
    target = Frame.target
    filled = [0.0]

    def filled_target(self: Frame, *args: object, **kwargs: object) -> object:
        made = target(self, *args, **kwargs)  # type: ignore[arg-type]
        if kwargs.get("cleared", True) is False:
            self.clear(made[1], (filled[0],) * 4)
        return made

    monkeypatch.setattr(Frame, "target", filled_target)
    clean = render(gl_frame, document, images, passes=True, quality=quality)
    filled[0] = poison
    dirty = render(gl_frame, document, images, passes=True, quality=quality)
    assert clean.passes is not None and dirty.passes is not None
    for name in ("heights", "visibility", "ao"):
        ours, theirs = getattr(dirty.passes, name), getattr(clean.passes, name)
        assert np.isfinite(ours).all(), f"{name}: a texel past a grid's end was read"
        np.testing.assert_array_equal(ours, theirs, err_msg=name)
    np.testing.assert_array_equal(dirty.rgba, clean.rgba)


def _fold(states: np.ndarray, combine: Callable[[np.ndarray, np.ndarray], np.ndarray]):
    """The inclusive scan of each row of ``states`` (rays, samples, 4), one sample at a time."""
    out = states.copy()
    for j in range(1, states.shape[1]):
        out[:, j] = combine(out[:, j - 1], states[:, j])
    return out


def _scan_combine(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """scan_step.frag's operator."""
    restart = right[:, 1] > 1.5
    return np.stack(
        [
            np.where(restart, right[:, 0], left[:, 0] + right[:, 0]),
            np.maximum(left[:, 1], right[:, 1]),
            np.where(right[:, 1] > 0.5, right[:, 2], left[:, 2]),
            np.minimum(left[:, 3], right[:, 3]),
        ],
        axis=1,
    )


def _band_combine(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """band_step.frag's operator."""
    restart = right[:, 2] >= 0.0
    return np.stack(
        [
            np.where(restart, right[:, 0], np.minimum(left[:, 0], right[:, 0])),
            np.where(restart, right[:, 1], np.maximum(left[:, 1], right[:, 1])),
            np.where(restart, right[:, 2], left[:, 2]),
            np.maximum(left[:, 3], right[:, 3]),
        ],
        axis=1,
    )


def _band_states(warp: np.ndarray) -> np.ndarray:
    """band_first's states of band_warp's (low, high, inside, 0)."""
    inside = warp[..., 2] > 0.5
    before = np.concatenate([np.zeros_like(inside[:, :1]), inside[:, :-1]], axis=1)
    starts = inside & ~before
    j = np.broadcast_to(np.arange(warp.shape[1], dtype=np.float32), inside.shape)
    big = np.float32(1e30)
    return np.stack(
        [
            np.where(inside, warp[..., 0], big),
            np.where(inside, warp[..., 1], -big),
            np.where(inside & starts, j, -1.0),
            np.where(inside, warp[..., 1], -big),
        ],
        axis=-1,
    ).astype(np.float32)


@pytest.mark.gl
@pytest.mark.parametrize("samples", [50, 700, 1500])
@pytest.mark.parametrize("kind", ["scan", "band"])
def test_the_scans_are_the_sequential_fold(gl_frame: Frame, kind: str, samples: int) -> None:
    """scan_rows (Hillis–Steele steps up to 64 samples, the two-level scan past that, which
    past 1024 scans its block totals two-level too) is the one-sample-at-a-time fold of each
    scan's operator, on every sample a band of rays draws (ends cut short of the grid for
    some): the events, positions and flags exactly, the sums within float32 rounding."""
    from server.render.scan_passes import scan_rows

    rng = np.random.default_rng(samples)
    count = 70  # two rays a band: the last bands are empty
    if kind == "scan":
        grid = np.zeros((count, samples, 4), dtype=np.float32)
        grid[..., 0] = rng.normal(size=(count, samples))
        grid[..., 1] = rng.choice([0.0, 1.0, 2.0], p=[0.9, 0.03, 0.07], size=(count, samples))
        grid[..., 2] = np.where(grid[..., 1] > 0.5, rng.uniform(0, samples, (count, samples)), 0)
        grid[..., 3] = rng.random((count, samples)) > 0.02
        expected = _fold(grid, _scan_combine)
        programs = ("scan_step", "scan_step", "scan_join")
    else:
        grid = np.zeros((count, samples, 4), dtype=np.float32)
        grid[..., 0] = rng.normal(size=(count, samples))
        grid[..., 1] = grid[..., 0] + rng.random((count, samples))
        grid[..., 2] = rng.random((count, samples)) > 0.3
        expected = _fold(_band_states(grid), _band_combine)
        programs = ("band_first", "band_step", "band_join")
    ends = [samples - 3 * b for b in range(ROW_BANDS)]
    rows = {"u_grid": (samples, count), "u_band_rows": 2, "u_band_ends": ends}
    source = gl_frame.upload(grid)
    owned: list[object] = []
    textures, fbo = gl_frame.target(samples, count)
    try:
        scanned = scan_rows(gl_frame, programs, source, samples, count, rows, owned)
        gl_frame.draw("copy", fbo, (0, 0, samples, count), {}, {"u_source": scanned})
        result = gl_frame.read_target(fbo)
    finally:
        gl_frame.release(source, *owned, *textures, fbo)
    drawn = np.arange(samples)[None, :] < np.repeat(ends[: (count + 1) // 2], 2)[:count, None]
    assert drawn.mean() < 1.0
    exact = [1, 2, 3] if kind == "scan" else [0, 1, 2, 3]
    np.testing.assert_array_equal(result[drawn][:, exact], expected[drawn][:, exact])
    if kind == "scan":
        scale = np.abs(grid[..., 0]).sum(axis=1, keepdims=True)
        error = np.abs(result[..., 0] - expected[..., 0]) / scale
        assert error[drawn].max() <= 1e-6
