"""A reduced quality level's heights, visibility and AO made ready for the canvas-size
shading passes (``relight.py``): brought back to the full canvas by ``upsample.frag``, or
merged into one texture per canvas (``merge.frag``) that paint reads itself
(lib/upsample.glsl)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import moderngl

from server.render.frame import Frame
from server.render.resolution import Resolution, Target

#: a reduced canvas, its scale k to the full one, and its passes' textures
Reduced = tuple[Resolution, float, Mapping[str, moderngl.Texture]]


def upsample(
    frame: Frame,
    full: Resolution,
    low: Resolution,
    k: float,
    small: Mapping[str, Target],
    light_rows: int,
    owned: list[Any],
) -> dict[str, Target]:
    """One pass per layer and light row: heights, visibility and AO of ``low`` (``small``;
    ``k``: its scale to ``full``) at ``full``'s size at once (three targets of the heights
    atlas's size, added to ``owned``; vis and AO use its first light row)."""
    width, height, sw, sh = full.width, full.height, low.width, low.height
    textures, fbo = full.target(frame, owned, rows=light_rows, attachments=3)
    for index in range(len(full.layers)):
        for row in range(light_rows):
            origin = (index * width, row * height)
            uniforms = {
                "u_origin": origin,
                "u_layer": index,
                "u_light": row,
                "u_canvas": (width, height),
                "u_small_size": (sw, sh),
                "u_k": k,
            }
            samplers = {
                "u_small_heights": small["heights"][0][0],
                "u_small_vis": small["vis"][0][0],
                "u_small_ao": small["ao"][0][0],
                "u_prepared": full.prepared[0][0],
            }
            frame.draw("upsample", fbo, (*origin, width, height), uniforms, samplers)
    return {
        "heights": ([textures[0]], fbo),
        "vis": ([textures[1]], fbo),
        "ao": ([textures[2]], fbo),
    }


def merge(
    frame: Frame,
    canvas: Resolution,
    small: Mapping[str, moderngl.Texture],
    rows: int,
    owned: list[Any],
) -> moderngl.Texture:
    """Each light's heights, visibility and AO of ``canvas`` in one texture, a row per
    light (merge.frag; the extra lights' canvas has no AO), its target added to ``owned``."""
    textures, fbo = canvas.target(frame, owned, rows=rows, linear=True, cleared=False)
    with_ao = "ao" in small
    samplers = {f"u_small_{key}": small[key] for key in ("heights", "vis")}
    samplers["u_small_ao"] = small["ao"] if with_ao else small["vis"]  # not read
    samplers["u_small_prepared"] = canvas.prepared[0][0]
    rect = (0, 0, canvas.columns * canvas.width, rows * canvas.height)
    frame.draw("merge", fbo, rect, {"u_with_ao": int(with_ao)}, samplers)
    return textures[0]


def merged(
    frame: Frame,
    rows: int,
    first: Reduced,
    extra: Reduced | None,
    owned: list[Any],
) -> tuple[dict[str, moderngl.Texture], dict[str, Any]]:
    """The merged atlases of a frame whose paint reads them, and their uniforms
    (lib/upsample.glsl): ``rows`` light rows, of the ``first`` canvas alone, or its first
    and the rest of the ``extra`` canvas (without it, the extra lights' uniforms are the
    first's, not apart)."""
    canvas, k, passes = first
    atlas = first_atlas = merge(frame, canvas, passes, 1 if extra is not None else rows, owned)
    if extra is not None:
        canvas, k, passes = extra
        atlas = merge(frame, canvas, passes, rows - 1, owned)
    uniforms = {
        "u_extra_size": (canvas.width, canvas.height),
        "u_extra_k": k,
        "u_extra_skip": int(extra is not None),
    }
    return {"u_small_merged": first_atlas, "u_extra_merged": atlas}, uniforms
