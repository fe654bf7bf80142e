"""Heights on the GPU by scans along rays (web/shaders/scan_*.frag, heights_lookup.frag).

The same method as ``server/scene/scan.py``: the layer is resampled on polar rays about a
point light's foot (or on parallel lines for a directional light), each row is scanned
with a segmented Hillis–Steele scan of radix 4 (whole-texel offsets: exact), and each
pixel reads its height back between the nearest rays, with the exact walk where the rays
disagree.
``G1`` (n = 0) is ``K1 = G1 − Z``, level along a segment: minus ``Z`` where the segment
starts, plus the pixel's own ``Z``; quantised depth (n > 0) takes the walk.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from server.render.quality import SCAN_OVERSAMPLE
from server.render.registry import ROW_BANDS
from server.render.uniforms import LayerInputs
from server.scene.lights import parallel_direction
from server.scene.model import DirectionalLight, Document, Light
from server.scene.rayscan import layer_corners
from server.scene.scan import (
    DEPTH_SPREAD_PX,
    START_SPREAD_PX,
    ParallelLayout,
    PolarLayout,
    parallel_layout,
    polar_layout,
)

if TYPE_CHECKING:
    from server.render.frame import Frame

#: Ray grids change size as the light moves; their targets are rounded up to a multiple of
#: this, so that the frames of a moving light reuse pooled targets (a new float32 target
#: cost llvmpipe about 1 ms a frame at 1024², quarter level; in Chromium a new framebuffer's
#: status check waits for the GPU, about 4 ms) and draw into a rectangle. 128: a light going
#: round a 1024² canvas at the quarter level meets 2 sizes, not 4 (memory only: the passes
#: draw the rectangle, and these targets are never cleared whole).
GRID_ROUND = 128
#: A ray grid's texels per canvas pixel at most (of a canvas of at least GRID_FLOOR_PX):
#: a layer within the canvas needs up to 9 on parallel lines (the diagonal) and up to about
#: 41 on polar rays (a point light inside, the layer scaled 1.4 past the canvas). A layer
#: reaching far beyond the canvas (a 6324² upload on a 2048² canvas: 38 to 390) takes the
#: walk instead, so that the grid's four targets (16 bytes a texel each) grow with the
#: render, not with an upload: on parallel lines at most 640 bytes a pixel, what
#: server/api/rendering.py estimates a render pixel of one layer to hold (600).
MAX_PARALLEL_TEXELS_PER_PX = 10
MAX_POLAR_TEXELS_PER_PX = 48
GRID_FLOOR_PX = 64 * 64
#: Bytes of one grid target at most: llvmpipe refuses a float32 RGBA texture of 2 GiB or
#: more (INCOMPLETE_ATTACHMENT, which was a 500), so such a grid takes the walk too.
MAX_GRID_TARGET_BYTES = (1 << 31) - 1
#: Samples a ray grid's draws take past the farthest point of the region a band of its rays
#: serves (lib/rows.glsl): a lookup reads the corner one sample past a point's own, and
#: scan_corners the warp one sample past that; the GPU's float32 rays differ from these
#: float64 reaches by far less than a sample.
ROW_END_MARGIN = 3
#: A band's rays are a multiple of this many (llvmpipe's tile): bands thinner than a tile
#: made llvmpipe rasterise every tile as several partly covered triangles, which cost more
#: than the trimming saved at the quarter level (scan_warp at 1024² lit from inside:
#: 4.7–5.2 ms with the full-screen triangle, about the same with 64 bands of 9 rays,
#: 4.1–4.6 with bands of 64).
ROW_TILE = 64

#: The two-level scan's block, in samples (``scan_rows``): its first steps fold within
#: aligned blocks of this many (offsets 1 and 4), scan_blocks takes each block's total onto
#: a grid this many times shorter, which is scanned the same way, and a join folds each
#: sample's in-block value onto the totals of the blocks before its own: three passes over
#: the whole grid in place of one per power of 4 of its length.
SCAN_BLOCK = 16

Point = tuple[float, float]


def _clip(polygon: Sequence[Point], n: Point, c: float) -> list[Point]:
    """The part of the convex ``polygon`` where ``n · q >= c`` (Sutherland–Hodgman, one
    half-plane)."""
    kept: list[Point] = []
    for i, p in enumerate(polygon):
        q = polygon[(i + 1) % len(polygon)]
        dp = n[0] * p[0] + n[1] * p[1] - c
        dq = n[0] * q[0] + n[1] * q[1] - c
        if dp >= 0.0:
            kept.append(p)
        if (dp >= 0.0) != (dq >= 0.0):
            t = dp / (dp - dq)
            kept.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return kept


def _row_ends(
    count: int, samples: int, h: float, reach: Callable[[int, int], float | None]
) -> dict[str, Any]:
    """lib/rows.glsl's uniforms for a grid of ``count`` rays of ``samples`` samples ``h``
    apart, where ``reach(first, last)`` is how far past sample 0 (px) the region reaches
    that rays ``first - 1`` to ``last + 1`` cross (None where they miss it)."""
    rows = ROW_TILE * max(1, -(-count // (ROW_BANDS * ROW_TILE)))
    ends = []
    for band in range(ROW_BANDS):
        first = band * rows
        far = reach(first, min(count, first + rows) - 1) if first < count else None
        drawn = 0 if far is None else math.ceil(far / h) + ROW_END_MARGIN
        ends.append(min(samples, max(0, drawn)))
    return {"u_grid": (samples, count), "u_band_rows": rows, "u_band_ends": ends}


def polar_row_ends(
    polygon: Sequence[Point],
    foot: Point,
    theta0: float,
    dtheta: float,
    s0: float,
    h: float,
    count: int,
    samples: int,
) -> dict[str, Any]:
    """lib/rows.glsl's uniforms for polar rays about ``foot`` (ray a at angle
    ``theta0 + a·dtheta``, sample j at radius ``s0 + j·h``) serving the convex ``polygon``:
    each band reaches the polygon's farthest point within the wedge of its rays and their
    neighbours (the farthest point of a convex polygon cut by a wedge is one of the cut
    polygon's corners)."""
    fx, fy = foot

    def reach(first: int, last: int) -> float | None:
        part = list(polygon)
        if (last - first + 2) * dtheta < math.pi:  # a wider wedge is not the two half-planes
            a = theta0 + (first - 1) * dtheta
            b = theta0 + (last + 1) * dtheta
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            part = _clip(part, (-sa, ca), -sa * fx + ca * fy)  # left of direction a
            part = _clip(part, (sb, -cb), sb * fx - cb * fy)  # right of direction b
        if not part:
            return None
        return max(math.hypot(x - fx, y - fy) for x, y in part) - s0

    return _row_ends(count, samples, h, reach)


def parallel_row_ends(
    polygon: Sequence[Point],
    normal: Point,
    d: Point,
    u0: float,
    v0: float,
    h: float,
    count: int,
    samples: int,
) -> dict[str, Any]:
    """lib/rows.glsl's uniforms for parallel lines along ``d`` (line a at ``u0 + a·h``
    across, along ``normal``; sample j at ``v0 + j·h`` along) serving the convex
    ``polygon``: each band reaches the polygon's farthest point within the strip of its
    lines and their neighbours."""

    def reach(first: int, last: int) -> float | None:
        part = _clip(polygon, normal, u0 + (first - 1) * h)
        part = _clip(part, (-normal[0], -normal[1]), -(u0 + (last + 1) * h))
        if not part:
            return None
        return max(x * d[0] + y * d[1] for x, y in part) - v0

    return _row_ends(count, samples, h, reach)


def scan_rows(
    frame: Frame,
    programs: tuple[str, str, str],
    source: moderngl.Texture,
    samples: int,
    count: int,
    rows: Mapping[str, Any],
    owned: list[Any],
) -> moderngl.Texture:
    """The segmented scan along the rows of ``source`` (``count`` rays of ``samples``
    samples, drawn as far along as ``rows``, lib/rows.glsl, says); the target holding it goes
    to ``owned``, and the others it drew into are handed back (the next target of the grid's
    size, scan_corners', takes the spare one of the pair). ``programs``: the first step, the
    others and the join (``scan_step`` ×2 and ``scan_join``; ``band_first``, ``band_step``,
    ``band_join``: the first step runs even on a ray of one sample). Hillis–Steele steps of
    radix 4 on rays of at most 4 · SCAN_BLOCK samples; the two-level scan on longer ones."""
    first, step, join = programs
    rect = (0, 0, samples, count)
    pair = [frame.target(samples, count, round_to=GRID_ROUND, cleared=False) for _ in range(2)]
    scratch: list[Any] = []  # the block totals and their scan
    held = None  # the one of the pair holding the scan, once done
    try:
        two_level = samples > 4 * SCAN_BLOCK
        block = SCAN_BLOCK if two_level else 0
        reach = SCAN_BLOCK if two_level else samples
        turn, offset, name = 0, 1, first
        while offset < reach or name != step:
            textures, fbo = pair[turn]
            uniforms = {"u_offset": offset, "u_block": block, **rows}
            frame.draw(name, fbo, rect, uniforms, {"u_source": source})
            source, turn, offset, name = textures[0], 1 - turn, offset * 4, step
        if two_level:
            blocks = -(-samples // SCAN_BLOCK)
            totals, totals_fbo = frame.target(blocks, count, round_to=GRID_ROUND, cleared=False)
            scratch += [*totals, totals_fbo]
            frame.draw(
                "scan_blocks",
                totals_fbo,
                (0, 0, blocks, count),
                {"u_block": SCAN_BLOCK},
                {"u_source": source},
            )
            ends = [-(-end // SCAN_BLOCK) for end in rows["u_band_ends"]]
            small = {
                "u_grid": (blocks, count),
                "u_band_rows": rows["u_band_rows"],
                "u_band_ends": ends,
            }
            scanned = scan_rows(frame, (step, step, join), totals[0], blocks, count, small, scratch)
            textures, fbo = pair[turn]
            frame.draw(
                join,
                fbo,
                rect,
                {"u_block": SCAN_BLOCK, **rows},
                {"u_source": source, "u_blocks": scanned},
            )
            turn = 1 - turn
        held = pair[1 - turn]
        owned += [*held[0], held[1]]
        return held[0][0]
    finally:
        spare = [part for target in pair if target is not held for part in (*target[0], target[1])]
        frame.release(*scratch, *spare)


def _layer_polygon(inputs: LayerInputs) -> list[Point]:
    """The layer's rectangle grown by 1 px (layer_corners), corners in order round it."""
    corners = layer_corners(inputs.geometry)
    return [(float(corners[i][0]), float(corners[i][1])) for i in (0, 1, 3, 2)]


def _layout(
    document: Document, inputs: LayerInputs, light: Light, oversample: float, angular: float
) -> tuple[PolarLayout | ParallelLayout, dict[str, Any]]:
    geometry = inputs.geometry
    if isinstance(light, DirectionalLight):
        d = np.array(parallel_direction(light, document.default_ray_angle_deg))
        lay = parallel_layout(geometry, d, oversample)
        return lay, {
            "u_parallel": 1,
            "u_ray_dir": (float(d[0]), float(d[1])),
            "u_ray_normal": lay.normal,
            "u_u0": lay.u0,
            "u_v0": lay.v0,
            "u_h": lay.h,
            "u_full": 0,
        }
    foot = np.array(light.position[:2], dtype=np.float64)
    polar = polar_layout(geometry, foot, oversample, angular)
    return polar, {
        "u_parallel": 0,
        "u_foot": (float(foot[0]), float(foot[1])),
        "u_theta0": polar.theta0,
        "u_dtheta": polar.dtheta,
        "u_r0": polar.s0,
        "u_h": polar.h,
        "u_full": int(polar.full),
    }


def grid_fits(document: Document, lay: PolarLayout | ParallelLayout) -> bool:
    """Whether the layout's ray grid is small enough to scan: at most
    ``MAX_PARALLEL_TEXELS_PER_PX`` (``MAX_POLAR_TEXELS_PER_PX``) texels per canvas pixel,
    each target (rounded up to ``GRID_ROUND``) at most ``MAX_GRID_TARGET_BYTES``."""
    per_px = MAX_POLAR_TEXELS_PER_PX if isinstance(lay, PolarLayout) else MAX_PARALLEL_TEXELS_PER_PX
    canvas = max(GRID_FLOOR_PX, document.canvas.width * document.canvas.height)
    rounded = -(-lay.count // GRID_ROUND) * -(-lay.samples // GRID_ROUND) * GRID_ROUND**2
    return lay.count * lay.samples <= per_px * canvas and rounded * 16 <= MAX_GRID_TARGET_BYTES


def scan_heights_into(
    frame: Frame,
    document: Document,
    inputs: LayerInputs,
    light: Light,
    uniforms: Mapping[str, Any],
    samplers: Mapping[str, moderngl.Texture],
    fbo: moderngl.Framebuffer,
    rect: tuple[int, int, int, int],
    oversample: float = SCAN_OVERSAMPLE,
    edges: str = "walk",
    angular: float = 1.0,
) -> bool:
    """Draw one layer's heights for one light into ``rect`` by scans; False (nothing drawn)
    where the scan does not apply (quantised depth, rays beyond the texture size, or a
    grid too large: :func:`grid_fits`)."""
    if "depth" in inputs.images and inputs.layer.material.n > 0:
        # q_n makes K1 = G1 − Z vary along a segment; the GPU scan keeps no per-sample G1
        return False
    lay, family = _layout(document, inputs, light, oversample, angular)
    polar = isinstance(lay, PolarLayout)
    if max(lay.count, lay.samples) > frame.max_texture or not grid_fits(document, lay):
        return False
    region = _layer_polygon(inputs)
    if isinstance(lay, PolarLayout):
        rows = polar_row_ends(
            region, family["u_foot"], lay.theta0, lay.dtheta, lay.s0, lay.h, lay.count, lay.samples
        )
    else:
        d = family["u_ray_dir"]
        rows = parallel_row_ends(
            region, lay.normal, d, lay.u0, lay.v0, lay.h, lay.count, lay.samples
        )
    common = {
        **uniforms,
        **family,
        **rows,
        # the start spread limit (scan.py: scan_heights), wider with wider polar rays
        "u_oversample": oversample * START_SPREAD_PX / (angular if polar else 1.0),
        "u_depth_spread": DEPTH_SPREAD_PX,
        "u_blend_edges": int(edges == "blend"),
        "u_rays": lay.count,
        "u_samples": lay.samples,
    }
    shape = {"u_shape": samplers["u_shape"]}
    owned: list[Any] = []
    try:
        warp, warp_fbo = frame.target(
            lay.samples, lay.count, attachments=2, round_to=GRID_ROUND, cleared=False
        )
        owned += [*warp, warp_fbo]
        frame.draw("scan_warp", warp_fbo, (0, 0, lay.samples, lay.count), common, shape)
        programs = ("scan_step", "scan_step", "scan_join")
        source = scan_rows(frame, programs, warp[0], lay.samples, lay.count, rows, owned)
        carry, carry_fbo = frame.target(1, lay.count, round_to=GRID_ROUND)
        owned += [*carry, carry_fbo]
        if common["u_full"]:
            frame.draw(
                "scan_carry",
                carry_fbo,
                (0, 0, 1, lay.count),
                common,
                {**shape, "u_scanned": source, "u_field": warp[1]},
            )
        corners, corners_fbo = frame.target(
            lay.samples, lay.count, round_to=GRID_ROUND, cleared=False
        )
        owned += [*corners, corners_fbo]
        tables = {"u_scanned": source, "u_warp": warp[0], "u_field": warp[1], "u_carry": carry[0]}
        frame.draw("scan_corners", corners_fbo, (0, 0, lay.samples, lay.count), common, tables)
        lookup = {**samplers, "u_corners": corners[0]}
        depth = "_depth" if "depth" in inputs.images else ""
        frame.draw(f"heights_lookup{depth}", fbo, rect, common, lookup)
        return True
    finally:
        frame.release(*owned)
