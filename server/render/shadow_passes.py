"""Hard shadows on the GPU by band scans along rays (web/shaders/band_*.frag).

The method of ``server/scene/shadow_scan.py``: per casting layer, its solid on the light's
ray family as bands of segment values, a segmented scan of the latest stretch's band
along each ray (Hillis–Steele of radix 4, whole-texel offsets), and each receiver tested against the
bands of the four stretches nearest it on its way to the light (and the rest as a height
field); the flags of all casting layers are combined with MAX blending. Soft lights and a
light straight overhead keep the march.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import moderngl

from server.render.quality import SCAN_OVERSAMPLE
from server.render.scan_passes import GRID_ROUND, parallel_row_ends, polar_row_ends, scan_rows
from server.render.uniforms import LayerInputs
from server.scene.model import Document, Light, PointLight
from server.scene.shadow_scan import ray_family

if TYPE_CHECKING:
    from server.render.frame import Frame


def scannable(
    frame: Frame,
    document: Document,
    light: Light,
    oversample: float = SCAN_OVERSAMPLE,
    angular: float = 1.0,
) -> bool:
    """Whether this light's shadows should come from the band scan: every hard light but
    one straight overhead, as in the numpy renderer's ``scan`` (scene/render.py), while its
    rays fit a texture. Point lights over the canvas (a full circle of rays) were marched at
    2 samples per pixel until issue 15: the band scan has become faster than the march since
    that was measured (512², full level, llvmpipe, visibility: the bench's relight scene
    3.1 s marched against 0.76 s, a dome on a ground 3.6 against 1.1 s, the demo with hard
    lights 6.2 against 3.6 s)."""
    width, height = document.canvas.width, document.canvas.height
    if isinstance(light, PointLight):
        wanted = not (document.render.soft_shadows and light.radius_px > 0.0)
    else:
        hard = not (document.render.soft_shadows and light.angular_radius_deg > 0.0)
        wanted = hard and math.hypot(*light.direction[:2]) >= 1e-6
    if not wanted:
        return False
    family = ray_family(light, width, height, oversample, angular)
    # rays beyond the texture size: the march serves the light after all
    return bool(max(family.origins.shape[0], family.samples) <= frame.max_texture)


def _family_uniforms(
    light: Light, width: int, height: int, oversample: float, angular: float
) -> tuple[dict[str, Any], dict[str, Any], int, int]:
    """The family's uniforms, its grid's row ends (lib/rows.glsl; among the uniforms too),
    its rays and samples."""
    family = ray_family(light, width, height, oversample, angular)
    uniforms = {
        "u_parallel": int(family.kind == "parallel"),
        "u_foot": (float(family.foot[0]), float(family.foot[1])),
        "u_theta0": family.theta0,
        "u_wrap": int(family.wrap),
        "u_dtheta": family.dtheta,
        "u_r0": family.s0,
        "u_ray_dir": (float(family.d[0]), float(family.d[1])),
        "u_ray_normal": (float(family.normal[0]), float(family.normal[1])),
        "u_u0": family.u0,
        "u_v0": family.v0,
        "u_h": family.h,
        "u_light_z": family.z if math.isfinite(family.z) else 0.0,
        "u_tan": family.tan,
        "u_rays": family.origins.shape[0],
        "u_samples": family.samples,
    }
    # the draws of the family's grid reach as far as the canvas does (lib/rows.glsl)
    canvas = [(-1.0, -1.0), (width + 1.0, -1.0), (width + 1.0, height + 1.0), (-1.0, height + 1.0)]
    count = family.origins.shape[0]
    if family.kind == "parallel":
        normal = (float(family.normal[0]), float(family.normal[1]))
        d = (float(family.d[0]), float(family.d[1]))
        rows = parallel_row_ends(
            canvas, normal, d, family.u0, family.v0, family.h, count, family.samples
        )
    else:
        foot = (float(family.foot[0]), float(family.foot[1]))
        rows = polar_row_ends(
            canvas, foot, family.theta0, family.dtheta, family.s0, family.h, count, family.samples
        )
    return {**uniforms, **rows}, rows, count, family.samples


def scan_light_into(
    frame: Frame,
    layers: Sequence[LayerInputs],
    light: Light,
    row: int,
    common: dict[str, Any],
    heights: moderngl.Texture,
    vis_fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    oversample: float = SCAN_OVERSAMPLE,
    angular: float = 1.0,
) -> None:
    """Write light ``row``'s hard-shadow visibility of every receiving layer into its
    channel of the visibility atlas (for a light that is :func:`scannable`)."""
    family, rows, rays, samples = _family_uniforms(light, width, height, oversample, angular)
    uniforms = {**common, **family, "u_light_row": row}
    rect = (0, 0, samples, rays)
    owned: list[Any] = []
    receivers = [i for i, inputs in enumerate(layers) if inputs.layer.material.receives_shadows]
    try:
        blocked = {}
        for r in receivers:
            textures, fbo = frame.target(width, height)
            owned += [*textures, fbo]
            blocked[r] = (textures[0], fbo)
        for k, inputs in enumerate(layers):
            if not inputs.layer.material.casts_shadows:
                continue
            warp, warp_fbo = frame.target(samples, rays, round_to=GRID_ROUND, cleared=False)
            owned += [*warp, warp_fbo]
            frame.draw(
                "band_warp", warp_fbo, rect, {**uniforms, "u_layer": k}, {"u_heights": heights}
            )
            programs = ("band_first", "band_step", "band_join")
            bands = scan_rows(frame, programs, warp[0], samples, rays, rows, owned)
            with frame.blend_max():
                for r, (_, fbo) in blocked.items():
                    query = {**uniforms, "u_layer": k, "u_receiver": r}
                    samplers = {"u_heights": heights, "u_bands": bands}
                    # a receiver's blocked flags are read where it covers (0 elsewhere)
                    frame.draw("band_query", fbo, layers[r].covered, query, samplers)
        with frame.color_mask(vis_fbo, (row == 0, row == 1, row == 2, row == 3)):
            for r, (texture, _) in blocked.items():
                origin = (r * width, 0)
                frame.draw(
                    "band_merge",
                    vis_fbo,
                    (*origin, width, height),
                    {"u_origin": origin},
                    {"u_blocked": texture},
                )
    finally:
        frame.release(*owned)
