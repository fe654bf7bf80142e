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

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from server.render.quality import SCAN_OVERSAMPLE
from server.render.uniforms import LayerInputs
from server.scene.lights import parallel_direction
from server.scene.model import DirectionalLight, Document, Light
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
    common = {
        **uniforms,
        **family,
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
        pair = [
            frame.target(lay.samples, lay.count, round_to=GRID_ROUND, cleared=False)
            for _ in range(2)
        ]
        owned += [t for textures, f in pair for t in (*textures, f)]
        source, turn, offset = warp[0], 0, 1
        while offset < lay.samples:
            textures, target = pair[turn]
            frame.draw(
                "scan_step",
                target,
                (0, 0, lay.samples, lay.count),
                {"u_offset": offset},
                {"u_source": source},
            )
            source, turn, offset = textures[0], 1 - turn, offset * 4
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
