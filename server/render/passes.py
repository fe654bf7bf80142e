"""The geometry passes of a GL frame, one function each (see ``frame.py`` for the atlases;
``shade_passes.py`` has the shading passes)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from server.render.frame import AO_LOOPS
from server.render.limits import MAX_LAYERS, MAX_LIGHTS
from server.render.quality import SCAN_OVERSAMPLE
from server.render.scan_passes import scan_heights_into
from server.render.shadow_passes import scan_light_into, scannable
from server.render.uniforms import LayerInputs, padded
from server.scene.lights import default_direction
from server.scene.model import DirectionalLight, Document, Light, PointLight

if TYPE_CHECKING:
    from server.render.frame import Frame


def _light_vec(light: Light) -> tuple[int, tuple[float, float, float]]:
    if isinstance(light, DirectionalLight):
        return 1, light.direction
    return 0, light.position


def layer_arrays(layers: Sequence[LayerInputs], width: int, height: int) -> dict[str, Any]:
    """The per-layer uniform arrays of lib/solids.glsl."""
    return {
        "u_canvas": (width, height),
        "u_layer_count": len(layers),
        "u_layer_z": padded([i.uniforms["u_z"] for i in layers], MAX_LAYERS, 0.0),
        "u_layer_tilt": padded([i.uniforms["u_tilt"] for i in layers], MAX_LAYERS, (0.0, 0.0)),
        "u_layer_centre": padded([i.uniforms["u_centre"] for i in layers], MAX_LAYERS, (0.0, 0.0)),
        "u_layer_casts": padded(
            [1.0 if i.layer.material.casts_shadows else 0.0 for i in layers], MAX_LAYERS, 0.0
        ),
    }


#: what visibility.frag and ao.frag write where the receiver has no heights
UNSHADOWED = (1.0, 1.0, 1.0, 1.0)
UNOCCLUDED = (1.0, 0.0, 0.0, 1.0)


def covered_draw_rect(
    frame: Frame,
    fbo: moderngl.Framebuffer,
    inputs: LayerInputs,
    column: tuple[int, int],
    width: int,
    height: int,
    outside: tuple[float, float, float, float],
) -> tuple[int, int, int, int]:
    """Where a receiver's visibility or AO draws: its covered rectangle of its column
    (``inputs.covered``), the rest of the column cleared to ``outside``, what the pass
    writes where the layer has no heights (so the atlas is the same as a draw over the whole
    column: the merge and the upsample read it all)."""
    x, y, w, h = inputs.covered
    whole = (column[0], column[1], width, height)
    if (w, h) == (width, height):
        return whole
    frame.clear(fbo, outside, whole)
    return column[0] + x, column[1] + y, w, h


#: the march's constant layer loops (visibility.frag LAYER_LOOP; registry visibility*_layersN)
MARCH_LAYER_LOOPS = (1, 2, 4)


def march_layers_suffix(layers: Sequence[LayerInputs]) -> str:
    """The visibility variant's suffix (``_layers1``, ``_layers2``, ``_layers4``, or none)
    whose constant layer loop reaches the last casting layer: only casters enter the march's
    loops, and CPU rasterisers run every unrolled body, taken or not (the demo's third layer,
    its glass, casts nothing)."""
    casting = [i for i, inputs in enumerate(layers) if inputs.layer.material.casts_shadows]
    visits = max(casting, default=0) + 1
    loop = next((n for n in MARCH_LAYER_LOOPS if visits <= n), None)
    return "" if loop is None else f"_layers{loop}"


def ao_loops_suffix(directions: int, samples: int) -> str:
    """The gradient AO variant's suffix (``_d4s4``, ``_d8s4``, ``_d8s8``, or none) whose
    constant direction and sample loops are the first of `AO_LOOPS` to reach ``directions``
    and ``samples``: CPU rasterisers run every unrolled sample, taken or not, and the
    default bounds are 64 and 16."""
    loops = next((ds for ds in AO_LOOPS if directions <= ds[0] and samples <= ds[1]), None)
    return "" if loops is None else f"_d{loops[0]}s{loops[1]}"


def light_arrays(document: Document, lights: Sequence[Light]) -> dict[str, Any]:
    """The per-light uniform arrays of visibility.frag and paint.frag."""
    settings = document.render
    kinds, vectors, radii, rays, colors, decays = [], [], [], [], [], []
    for light in lights:
        kind, vector = _light_vec(light)
        kinds.append(kind)
        vectors.append(tuple(float(v) for v in vector))
        if isinstance(light, PointLight):
            radius = light.radius_px
            radii.append(radius)
            decays.append(light.decay)
        else:
            radius = light.angular_radius_deg
            radii.append(math.radians(radius))
            decays.append(0.0)
        rays.append(settings.soft_shadow_rays if settings.soft_shadows and radius > 0.0 else 1)
        colors.append(tuple(light.intensity * c for c in light.color))
    return {
        "u_light_count": len(lights),
        "u_light_kinds": padded(kinds, MAX_LIGHTS, 0),
        "u_lights": padded(vectors, MAX_LIGHTS, (0.0, 0.0, 1.0)),
        "u_light_radii": padded(radii, MAX_LIGHTS, 0.0),
        "u_light_rays": padded(rays, MAX_LIGHTS, 1),
        "u_light_colors": padded(colors, MAX_LIGHTS, (0.0, 0.0, 0.0)),
        "u_light_decays": padded(decays, MAX_LIGHTS, 0.0),
    }


def prepare_pass(
    frame: Frame,
    layers: Sequence[LayerInputs],
    uploads: Sequence[Mapping[str, moderngl.Texture]],
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
) -> None:
    for index, (inputs, textures) in enumerate(zip(layers, uploads, strict=True)):
        origin = (index * width, 0)
        uniforms = {**inputs.uniforms, "u_origin": origin}
        frame.draw(
            "prepare", fbo, (*origin, width, height), uniforms, {"u_shape": textures["shape"]}
        )


def walk_uniforms(document: Document, inputs: LayerInputs, light: Light) -> dict[str, Any]:
    """The uniforms of lib/walk.glsl for one layer and light (besides the shape's own)."""
    step = document.render.step_px
    kind, vector = _light_vec(light)
    material = inputs.layer.material
    rows, cols = inputs.geometry.shape.shape
    scale = float(np.sqrt(abs(np.linalg.det(inputs.geometry.to_canvas[:, :2]))))
    return {
        **inputs.uniforms,
        "u_light_kind": kind,
        "u_light": tuple(float(v) for v in vector),
        "u_default_dir": default_direction(document.default_ray_angle_deg),
        "u_step": step,
        # less 1e-9: a whole number of steps that rounds up here may round down in JS
        "u_max_steps": int(math.ceil((math.hypot(rows, cols) * scale + 4.0) / step - 1e-9)) + 2,
        "u_s0": material.s0,
        "u_s1": material.s1,
        "u_s2": material.s2,
        "u_n": float(material.n),
    }


def heights_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    uploads: Sequence[Mapping[str, moderngl.Texture]],
    lights: Sequence[Light],
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    *,
    method: str = "walk",
    oversample: float = SCAN_OVERSAMPLE,
    edges: str = "walk",
    angular: float = 1.0,
) -> None:
    """Heights of every layer for every light: by the walk, or by scans along rays
    (``oversample``: ray samples per pixel, along and across; ``edges``, ``angular``: those
    of Quality), each drawn where its layer can cover (``inputs.covered``; ``fbo`` is
    cleared, and outside that the shaders write 0 too)."""
    for row, light in enumerate(lights):
        for index, (inputs, textures) in enumerate(zip(layers, uploads, strict=True)):
            origin = (index * width, row * height)
            uniforms = {**walk_uniforms(document, inputs, light), "u_origin": origin}
            samplers = {
                "u_shape": textures["shape"],
                "u_depth": textures.get("depth", textures["shape"]),
            }
            x, y, w, h = inputs.covered
            rect = (origin[0] + x, origin[1] + y, w, h)
            if method == "scan" and scan_heights_into(
                frame,
                document,
                inputs,
                light,
                uniforms,
                samplers,
                fbo,
                rect,
                oversample,
                edges,
                angular,
            ):
                continue
            frame.draw("heights", fbo, rect, uniforms, samplers)


#: the side (px) of the march's tiles: per tile and light, the highest any casting solid
#: reaches near it (ceilings)
TILE_PX = 8


def ceiling_tiles(
    frame: Frame,
    layers: Sequence[LayerInputs],
    lights: Sequence[Light],
    heights: moderngl.Texture,
    width: int,
    height: int,
    step_px: float,
) -> tuple[moderngl.Texture, moderngl.Texture, list[Any]]:
    """Per light and ``TILE_PX`` tile of the canvas, a height that no casting layer's solid
    exceeds within a march step of the tile (the bilinear samples there included), or -1e30
    where no solid comes near (ceilings.frag: ``tiles_x × lights · tiles_y`` texels, light
    i's rows from ``i · tiles_y``), and per light the highest of them (ceilings_top.frag: the
    texel ``(0, i)``). The visibility march skips the pieces whose lowest ray passes above
    their tile's ceiling (nothing there can block any ray) and stops once it is above every
    tile's (as shadows.Blocker.highest). Drawn on the GPU, so that a frame reads nothing back
    mid-way. The tiles, the tops, and what the caller releases."""
    tiles_x, tiles_y = -(-width // TILE_PX), -(-height // TILE_PX)
    rows = len(lights)
    tiles, tiles_fbo = frame.target(tiles_x, rows * tiles_y, cleared=False)
    tops, tops_fbo = frame.target(1, rows, cleared=False)
    uniforms = {
        **layer_arrays(layers, width, height),
        # a piece reaches step_px from its far end, and a bilinear sample 1 px further
        "u_reach": math.ceil(step_px) + 1,
    }
    rect = (0, 0, tiles_x, rows * tiles_y)
    frame.draw("ceilings", tiles_fbo, rect, uniforms, {"u_heights": heights})
    top = {"u_canvas": (width, height)}
    frame.draw("ceilings_top", tops_fbo, (0, 0, 1, rows), top, {"u_tiles": tiles[0]})
    return tiles[0], tops[0], [*tiles, tiles_fbo, *tops, tops_fbo]


def premultiplied_heights(
    frame: Frame, heights: moderngl.Texture, columns: int, width: int, height: int, rows: int
) -> tuple[list[moderngl.Texture], moderngl.Framebuffer]:
    """The first ``rows`` light rows of the heights atlas premultiplied by their domain
    (premultiply.frag) in a bilinearly filtered target, for the *_filtered and *_gradient
    variants' one fetch a sample (the filter's weights may be coarser than float). The
    caller releases it."""
    made = frame.target(columns * width, rows * height, linear=True, cleared=False)
    rect = (0, 0, columns * width, rows * height)
    frame.draw("premultiply", made[1], rect, {}, {"u_heights": heights})
    return made


def visibility_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    lights: Sequence[Light],
    heights: moderngl.Texture,
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    *,
    method: str = "walk",
    oversample: float = SCAN_OVERSAMPLE,
    angular: float = 1.0,
    ray_phase: float = 0.5,
    filtered: bool = False,
) -> None:
    """Visibility of every light on every layer: marched, or (``scan``) hard shadows by
    band scans along rays (``shadow_passes``) and the rest marched. ``ray_phase``: where in
    its share of the light's diameter each soft ray lies (0.5: the middle; the frames at
    rest step it, Relighter.converge). ``filtered``: the march reads the heights
    premultiplied and filtered (:func:`premultiplied_heights`: every level's frames)."""
    use_scan = [
        method == "scan"
        and document.render.shadows
        and scannable(frame, document, light, oversample, angular)
        for light in lights
    ]
    marched = not all(use_scan)
    # the march skips pieces above every solid near them and stops above all
    step = document.render.shadow_step_px
    ceilings = None
    if marched:
        ceilings = ceiling_tiles(frame, layers, lights, heights, width, height, step)
    common = {
        **layer_arrays(layers, width, height),
        **light_arrays(document, lights),
        "u_shadow_step": document.render.shadow_step_px,
        "u_ray_phase": ray_phase,
        "u_light_skip": padded([int(flag) for flag in use_scan], MAX_LIGHTS, 0),
    }
    samplers = {"u_heights": heights}
    premultiplied = None
    if filtered and ceilings is not None:
        columns = max(1, len(layers))
        premultiplied = premultiplied_heights(frame, heights, columns, width, height, len(lights))
        samplers["u_heights_filtered"] = premultiplied[0][0]
    program = "visibility" + ("_filtered" if premultiplied is not None else "")
    program += march_layers_suffix(layers)
    for index, inputs in enumerate(layers):
        rect = (index * width, 0, width, height)
        receives = lights and document.render.shadows and inputs.layer.material.receives_shadows
        if not receives or ceilings is None:
            # lit; scanned lights' channels are written by the band scans below
            frame.clear(fbo, UNSHADOWED, rect)
            continue
        uniforms = {**common, "u_origin": rect[:2], "u_receiver": index}
        tiles = {"u_tiles": ceilings[0], "u_tops": ceilings[1]}
        drawn = covered_draw_rect(frame, fbo, inputs, rect[:2], width, height, UNSHADOWED)
        frame.draw(program, fbo, drawn, uniforms, {**samplers, **tiles})
    if ceilings is not None:
        frame.release(*ceilings[2])
    if premultiplied is not None:
        frame.release(*premultiplied[0], premultiplied[1])
    for row, light in enumerate(lights):
        if use_scan[row]:
            scan_light_into(
                frame, layers, light, row, common, heights, fbo, width, height, oversample, angular
            )


def ao_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    heights: moderngl.Texture,
    prepared: moderngl.Texture,
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    *,
    max_samples: int | None = None,
    phase: float = 0.5,
    filtered: bool = False,
    gradient: bool = False,
) -> None:
    """AO of every receiving layer; ``max_samples`` caps the samples per direction, and
    ``phase`` places the horizon directions in their share of the circle (0.5: the middle;
    the frames at rest step it, Relighter.converge). ``filtered``: the horizon AO reads
    light 0's heights premultiplied and bilinearly filtered by the GPU (one fetch per sample
    in place of four: every level's frames; the filter's weights may be coarser than
    float), and with ``gradient`` takes the receiver's slope along each direction from its
    gradient (the reduced levels)."""
    settings = document.render
    radius = settings.ao_radius * width
    samples = max(2, min(16, int(math.ceil(radius))))
    if max_samples is not None:
        samples = max(1, min(samples, max_samples))
    common = {
        **layer_arrays(layers, width, height),
        "u_mode": 2 if settings.ao == "divergence" else 1,
        "u_radius": radius,
        "u_directions": settings.ao_directions,
        "u_samples": samples,
        "u_strength": settings.ao_strength,
        "u_phase": phase,
    }
    receivers = [
        index
        for index, inputs in enumerate(layers)
        if settings.ao != "off" and inputs.layer.material.receives_ao
    ]
    for index in range(len(layers)):
        if index not in receivers:
            frame.clear(fbo, (1.0, 1.0, 1.0, 1.0), (index * width, 0, width, height))
    if settings.ao == "multiscale" and receivers:
        _multiscale_ao(frame, common, receivers, heights, fbo, width, height)
        return
    samplers = {"u_heights": heights, "u_prepared": prepared}
    program = "ao"
    premultiplied = None
    if filtered and settings.ao == "horizon" and receivers:
        # light 0's row (receivers: at least one layer)
        premultiplied = premultiplied_heights(frame, heights, len(layers), width, height, 1)
        samplers["u_heights_filtered"] = premultiplied[0][0]
        program = "ao_gradient" if gradient else "ao_filtered"
    casters = [i for i, inputs in enumerate(layers) if inputs.layer.material.casts_shadows]
    if settings.ao == "horizon" and 1 <= len(casters) <= 2:
        # the bands' union written out (ao.frag CASTERS)
        program += "_one" if len(casters) == 1 else "_two"
        common = {**common, "u_casters": (casters[0], casters[-1])}
    if program.startswith("ao_gradient"):
        program += ao_loops_suffix(settings.ao_directions, samples)
    for index in receivers:
        column = (index * width, 0)
        uniforms = {**common, "u_origin": column, "u_receiver": index}
        drawn = covered_draw_rect(frame, fbo, layers[index], column, width, height, UNOCCLUDED)
        frame.draw(program, fbo, drawn, uniforms, samplers)
    if premultiplied is not None:
        frame.release(*premultiplied[0], premultiplied[1])


def _multiscale_ao(
    frame: Frame,
    common: Mapping[str, Any],
    receivers: Sequence[int],
    heights: moderngl.Texture,
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
) -> None:
    """Multi-scale AO (scene/ao.py: multiscale_ao): the casting layers' upper envelope,
    its mip atlas, then one pass per receiving layer."""
    textures, envelope_fbo = frame.target(width, height)
    frame.draw("ao_envelope", envelope_fbo, (0, 0, width, height), common, {"u_heights": heights})
    frame.release(envelope_fbo)
    # the levels 2^k <= R_ao it reads (at least level 1), no more
    needed = 1 + max(1, int(math.floor(math.log2(max(float(common["u_radius"]), 1.0)))))
    atlas, levels = frame.mip_atlas(textures[0], max_levels=needed)
    try:
        for index in receivers:
            rect = (index * width, 0, width, height)
            uniforms = {
                **common,
                "u_origin": rect[:2],
                "u_receiver": index,
                "u_envelope_levels": levels,
            }
            samplers = {"u_heights": heights, "u_envelope": atlas}
            frame.draw("ao_multiscale", fbo, rect, uniforms, samplers)
    finally:
        frame.release(atlas, *textures)


def split_atlas(atlas: np.ndarray, columns: int, rows: int, width: int, height: int) -> np.ndarray:
    """(rows·H, columns·W, 4) → (rows, columns, H, W, 4)."""
    return atlas.reshape(rows, height, columns, width, 4).transpose(0, 2, 1, 3, 4)
