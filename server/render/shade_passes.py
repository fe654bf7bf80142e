"""The shading passes of a GL frame (DESIGN.md §4–5): the light-independent surface, paint
and compositing, one function each (``passes.py`` has the geometry passes)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from server.render.passes import light_arrays
from server.render.uniforms import LayerInputs
from server.scene.model import Document, Light
from server.scene.shading import fresnel_knots

if TYPE_CHECKING:
    from server.render.frame import Frame


def _material_uniforms(document: Document, inputs: LayerInputs) -> dict[str, Any]:
    material, settings = inputs.layer.material, document.render
    if material.fresnel == "schlick":
        f0 = ((material.ior - 1.0) / (material.ior + 1.0)) ** 2
        xs, ys, mode = (0.0, 0.0, 0.0, 1.0), (f0, 0.0, 0.0, 0.0), 1
    else:
        positions, values = fresnel_knots(material)
        xs, ys, mode = tuple(positions[::-1]), tuple(values[::-1]), 0
    refraction = {"linear": 0, "snell": 1}[material.refraction] if settings.refraction else -1
    reflection = {"field": 0, "plane": 1}[material.reflection] if settings.reflection else -1
    return {
        "u_paint_mode": inputs.paint_mode,
        "u_color": material.color,
        "u_shadow_tint": material.shadow_tint,
        "u_s": material.s,
        "u_ramp": (material.ramp_lo, material.ramp_hi),
        "u_specular": material.specular if settings.specular else 0.0,
        "u_shininess": material.shininess,
        "u_opacity": material.opacity,
        "u_material_opacity": material.material_opacity,
        "u_refraction_mode": refraction,
        "u_refraction_a": material.refraction_a,
        "u_ior": material.ior,
        "u_gap": material.refraction_gap_px,
        "u_reflection_mode": reflection,
        "u_env_distance": material.env_distance_px,
        "u_env_slide": material.env_slide,
        "u_gloss": material.gloss,
        "u_translucency": material.translucency,
        "u_translucency_blur": material.translucency_blur,
        "u_fresnel_mode": mode,
        "u_fresnel_x": tuple(float(v) for v in xs),
        "u_fresnel_y": tuple(float(v) for v in ys),
        "u_fresnel_bias": material.fresnel_bias,
        "u_has_specular_image": int("specular" in inputs.images),
        "u_has_transparency_image": int("transparency" in inputs.images),
    }


def transmits(layers: Sequence[LayerInputs]) -> bool:
    """Whether any layer lets what is behind it through (opacity < 1 or a transparency
    image): only then does compositing need the reflected and refracted outputs."""
    return any(i.layer.material.opacity < 1.0 or "transparency" in i.images for i in layers)


def surface_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    uploads: Sequence[Mapping[str, moderngl.Texture]],
    prepared: moderngl.Texture,
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    *,
    packed: bool = False,
) -> None:
    """What no light changes of each layer's shading (surface.frag), into a 4-output atlas
    (``packed``: surface_packed, one output)."""
    for index, (inputs, textures) in enumerate(zip(layers, uploads, strict=True)):
        rect = (index * width, 0, width, height)
        uniforms = {
            **inputs.uniforms,
            **_material_uniforms(document, inputs),
            "u_s2": inputs.layer.material.s2,
            "u_canvas": (width, height),
            "u_origin": rect[:2],
            "u_layer": index,
        }
        shape = textures["shape"]
        samplers = {
            "u_prepared": prepared,
            "u_shape": shape,
            "u_dark_image": textures.get("dark", shape),
            "u_light_image": textures.get("light", textures.get("albedo", shape)),
            "u_specular_image": textures.get("specular", shape),
            "u_transparency_image": textures.get("transparency", shape),
        }
        frame.draw("surface_packed" if packed else "surface", fbo, rect, uniforms, samplers)


def paint_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    lights: Sequence[Light],
    atlases: Mapping[str, moderngl.Texture],
    env: tuple[moderngl.Texture, int, tuple[int, int]],
    fbo: moderngl.Framebuffer,
    width: int,
    height: int,
    *,
    over: moderngl.Texture | None = None,
    extra: Mapping[str, Any] | None = None,
    merged: bool = False,
    plain_background: tuple[float, float, float, float] | None = None,
) -> None:
    """Shade every layer into the paint atlas (``extra``: more uniforms). With ``over``, the
    premultiplied background (nothing transmits, list order), draw the layers straight onto
    ``fbo`` in the rows ``present`` would give, back to front: the bottom layer over the
    background unblended, the others under "over" blending. That is the whole compositing
    of such documents. ``merged``: one light, geometry from the merged small atlas (and
    the packed surface, ``u_surface_packed`` in ``atlases``, for layers without a specular
    image); ``plain_background``: the premultiplied colour ``over`` is made of, if it is."""
    from server.scene.lights import OVERHEAD, light_vectors

    toward, _ = light_vectors(
        lights[0] if lights else OVERHEAD, np.array(width / 2), np.array(height / 2), np.array(0.0)
    )
    common = {
        **light_arrays(document, lights),
        "u_opaque_document": int(not transmits(layers)),
        "u_over": int(over is not None),
        "u_canvas": (width, height),
        "u_ambient": document.ambient,
        "u_toward": tuple(float(v) for v in toward),
        "u_env_size": env[2],
        "u_env_levels": env[1],
        **(extra or {}),
    }
    samplers = {**atlases, "u_env": env[0]}
    if over is not None:
        samplers["u_background"] = over
    if plain_background is not None:
        common["u_background_color"] = plain_background
    for index, inputs in enumerate(layers):
        origin = (0, 0) if over is not None else (index * width, 0)
        whole = over is not None and index == 0
        rect = _paint_rect(inputs, origin, whole, over is not None, width, height)
        uniforms = {
            **common,
            **_material_uniforms(document, inputs),
            "u_origin": origin,
            "u_layer": index,
            "u_under": int(over is not None and index == 0),
        }
        packed = "u_surface_packed" in atlases and "specular" not in inputs.images
        program = _paint_program(
            len(lights),
            over is not None,
            merged,
            packed,
            plain_background is not None,
            specular=uniforms["u_specular"] > 0.0,
        )
        if over is not None and index > 0:
            with frame.blend_over():
                frame.draw(program, fbo, rect, uniforms, samplers)
        else:
            frame.draw(program, fbo, rect, uniforms, samplers)


def _paint_rect(
    inputs: LayerInputs,
    origin: tuple[int, int],
    whole: bool,
    flipped: bool,
    width: int,
    height: int,
) -> tuple[int, int, int, int]:
    """Where a layer's paint draws: only the pixels it can cover (``inputs.covered``; compose
    reads the paint atlas only there, and "over" adds nothing elsewhere), in the rows of its
    target (``flipped``: the over path's, present's rows); all of its column for the over
    path's bottom layer (``whole``), which writes the background too."""
    if whole:
        return (*origin, width, height)
    x, y, w, h = inputs.covered
    return origin[0] + x, origin[1] + (height - y - h if flipped else y), w, h


def _paint_program(
    lights: int, over: bool, merged: bool, packed: bool, plain: bool, *, specular: bool
) -> str:
    """The paint variant (programs.json) that compiles only what a layer's paint uses."""
    if not over:
        name = "paint_merged" if merged else "paint"
        return name + ("_one_light" if lights <= 1 else "")
    if not merged:
        return "paint" if lights > 1 else "paint_over"
    if not packed:
        return "paint_over_merged_lights" if lights > 1 else "paint_over_merged"
    plain_matte = ("_plain" if plain else "") + ("" if specular else "_matte")
    return "paint_over_packed" + plain_matte + ("_lights" if lights > 1 else "")


def layer_order(document: Document, layers: Sequence[LayerInputs]) -> str:
    """``list`` or ``depth``: the document's order, ``auto`` resolved (docs/conventions.md)."""
    mode = document.render.layer_order
    if mode == "auto":
        mode = "depth" if any(i.layer.has_depth for i in layers) else "list"
    return mode


def compose_pass(
    frame: Frame,
    document: Document,
    layers: Sequence[LayerInputs],
    background: moderngl.Texture,
    atlases: Mapping[str, moderngl.Texture],
    width: int,
    height: int,
) -> tuple[moderngl.Texture, list[moderngl.Texture]]:
    """Composite all layers over ``background`` (premultiplied RGBA, rows = scene rows);
    the composite and the textures made for it (the caller releases them)."""
    mode = layer_order(document, layers)
    transmitting = transmits(layers)
    current = background
    made: list[moderngl.Texture] = []
    if not transmitting:
        textures, fbo = frame.target(width, height)
        uniforms = {
            "u_canvas": (width, height),
            "u_layer_count": len(layers),
            "u_depth_order": int(mode == "depth"),
        }
        samplers = {
            "u_prepared": atlases["u_prepared"],
            "u_heights": atlases["u_heights"],
            "u_paint_color": atlases["u_paint_color"],
            "u_background": background,
        }
        frame.draw("compose_opaque", fbo, (0, 0, width, height), uniforms, samplers)
        frame.release(fbo)
        return textures[0], textures
    if mode == "list":
        return _compose_listed(frame, layers, background, atlases, width, height)
    for step in range(len(layers)):
        behind, levels = frame.mip_atlas(current)
        made.append(behind)
        textures, fbo = frame.target(width, height, cleared=False)
        made.extend(textures)
        uniforms = {
            "u_canvas": (width, height),
            "u_step": step,
            "u_layer_count": len(layers),
            "u_depth_order": 1,
            "u_behind_levels": levels,
        }
        samplers = {**atlases, "u_previous": current, "u_behind": behind}
        frame.draw("compose", fbo, (0, 0, width, height), uniforms, samplers)
        frame.release(fbo)
        current = textures[0]
    return current, made


def _compose_listed(
    frame: Frame,
    layers: Sequence[LayerInputs],
    background: moderngl.Texture,
    atlases: Mapping[str, moderngl.Texture],
    width: int,
    height: int,
) -> tuple[moderngl.Texture, list[moderngl.Texture]]:
    """compose_pass in list order, where step k is layer k at every pixel, so that a step
    changes only the pixels its layer covers (``inputs.covered``). A layer that lets
    nothing through is drawn in place over what is there (compose_over; the bottom one,
    compose_under, over the background into the buffer); one that transmits reads what is
    behind it, so the buffer is copied and compose.frag draws over the copy."""
    made: list[moderngl.Texture] = []
    current, current_fbo = background, None
    canvas = {"u_canvas": (width, height)}
    paint = {name: atlases[name] for name in ("u_prepared", "u_paint_color", "u_paint_refract")}
    for step, inputs in enumerate(layers):
        layer = {**canvas, "u_layer": step}
        if not transmits([inputs]):
            if current_fbo is None:
                # the bottom step, every pixel
                textures, current_fbo = frame.target(width, height, cleared=False)
                made.extend(textures)
                samplers = {**paint, "u_previous": current}
                frame.draw("compose_under", current_fbo, (0, 0, width, height), layer, samplers)
                current = textures[0]
            else:
                with frame.blend_over():
                    frame.draw("compose_over", current_fbo, inputs.covered, layer, paint)
            continue
        behind, levels = frame.mip_atlas(current)
        made.append(behind)
        textures, fbo = frame.target(width, height, cleared=False)
        made.extend(textures)
        frame.draw("copy", fbo, (0, 0, width, height), {}, {"u_source": current})
        uniforms = {
            **canvas,
            "u_step": step,
            "u_layer_count": len(layers),
            "u_depth_order": 0,
            "u_behind_levels": levels,
        }
        samplers = {**atlases, "u_previous": current, "u_behind": behind}
        frame.draw("compose", fbo, inputs.covered, uniforms, samplers)
        if current_fbo is not None:
            frame.release(current_fbo)
        current, current_fbo = textures[0], fbo
    if current_fbo is not None:
        frame.release(current_fbo)
    return current, made
