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


class Painter:
    """The paint of one frame: the uniforms its layers share, and one layer's draw, into
    the paint atlas (:meth:`into_atlas`) or over a buffer (:meth:`over`). ``background``:
    the premultiplied background, for the bottom layer's draw over it (``plain_background``:
    the colour it is made of, if it is); ``extra``: more uniforms; ``merged``: geometry from
    the merged small atlases (and the packed surface, ``u_surface_packed`` in ``atlases``,
    for layers without a specular image)."""

    def __init__(
        self,
        frame: Frame,
        document: Document,
        layers: Sequence[LayerInputs],
        lights: Sequence[Light],
        atlases: Mapping[str, moderngl.Texture],
        env: tuple[moderngl.Texture, int, tuple[int, int]],
        width: int,
        height: int,
        *,
        background: moderngl.Texture | None = None,
        extra: Mapping[str, Any] | None = None,
        merged: bool = False,
        plain_background: tuple[float, float, float, float] | None = None,
    ) -> None:
        from server.scene.lights import OVERHEAD, light_vectors

        self.frame, self.document, self.layers, self.lights = frame, document, layers, lights
        self.width, self.height, self.merged = width, height, merged
        self.plain = plain_background is not None
        toward, _ = light_vectors(
            lights[0] if lights else OVERHEAD,
            np.array(width / 2),
            np.array(height / 2),
            np.array(0.0),
        )
        self.common = {
            **light_arrays(document, lights),
            "u_opaque_document": int(not transmits(layers)),
            "u_canvas": (width, height),
            "u_ambient": document.ambient,
            "u_toward": tuple(float(v) for v in toward),
            "u_env_size": env[2],
            "u_env_levels": env[1],
            **(extra or {}),
        }
        self.samplers = {**atlases, "u_env": env[0]}
        if background is not None:
            self.samplers["u_background"] = background
        if plain_background is not None:
            self.common["u_background_color"] = plain_background

    def into_atlas(self, index: int, fbo: moderngl.Framebuffer) -> None:
        """Layer ``index``'s three outputs into its column of the paint atlas, where it can
        cover."""
        origin = (index * self.width, 0)
        rect = _paint_rect(self.layers[index], origin, False, False, self.width, self.height)
        self._draw(index, fbo, rect, origin, over=False)

    def over(self, index: int, fbo: moderngl.Framebuffer, *, under: bool, scene_rows: bool) -> None:
        """Layer ``index`` (which lets nothing through) onto ``fbo``: ``under``, unblended
        over the background, every pixel; otherwise under "over" blending, where it can
        cover. ``scene_rows``: onto a compositing buffer; otherwise onto the presented
        target, in the rows ``present`` would give."""
        rect = _paint_rect(
            self.layers[index], (0, 0), under, not scene_rows, self.width, self.height
        )
        extra = {"u_under": int(under), "u_scene_rows": int(scene_rows)}
        if under:
            self._draw(index, fbo, rect, (0, 0), over=True, extra=extra)
        else:
            with self.frame.blend_over():
                self._draw(index, fbo, rect, (0, 0), over=True, extra=extra)

    def _draw(
        self,
        index: int,
        fbo: moderngl.Framebuffer,
        rect: tuple[int, int, int, int],
        origin: tuple[int, int],
        *,
        over: bool,
        extra: Mapping[str, int] | None = None,
    ) -> None:
        inputs = self.layers[index]
        uniforms = {
            **self.common,
            **_material_uniforms(self.document, inputs),
            "u_origin": origin,
            "u_layer": index,
            "u_over": int(over),
            "u_under": 0,
            "u_scene_rows": 0,
            **(extra or {}),
        }
        packed = "u_surface_packed" in self.samplers and "specular" not in inputs.images
        program = _paint_program(
            len(self.lights),
            over,
            self.merged,
            packed,
            self.plain,
            specular=uniforms["u_specular"] > 0.0,
        )
        self.frame.draw(program, fbo, rect, uniforms, self.samplers)


def paint_pass(painter: Painter, fbo: moderngl.Framebuffer, *, over: bool = False) -> None:
    """Shade every layer of ``painter`` into the paint atlas, or, with ``over`` (nothing
    transmits, list order), straight onto ``fbo`` in the rows ``present`` would give, back
    to front: the bottom layer over the painter's background unblended, the others under
    "over" blending. That is the whole compositing of such documents. In list order where
    some layer transmits, only the layers that do go into the atlas: the others are painted
    over the buffer as compositing reaches them (``compose_pass``, with the same painter)."""
    document, layers = painter.document, painter.layers
    listed = layer_order(document, layers) == "list"
    for index, inputs in enumerate(layers):
        if over:
            painter.over(index, fbo, under=index == 0, scene_rows=False)
        elif not listed or transmits([inputs]):
            painter.into_atlas(index, fbo)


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
    """The paint variant (programs.json) that compiles only what a layer's paint uses, its
    light loop bounded by 1, 2 or 4 (paint.frag LIGHT_LOOP)."""
    two = "_two_lights" if lights == 2 else ""
    if not over:
        name = "paint_merged" if merged else "paint"
        return name + ("_one_light" if lights <= 1 else two)
    if not merged:
        return "paint" + two if lights > 1 else "paint_over"
    many = (two or "_lights") if lights > 1 else ""
    if not packed:
        return "paint_over_merged" + many
    plain_matte = ("_plain" if plain else "") + ("" if specular else "_matte")
    return "paint_over_packed" + plain_matte + many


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
    painter: Painter | None = None,
) -> tuple[moderngl.Texture, list[moderngl.Texture]]:
    """Composite all layers over ``background`` (premultiplied RGBA, rows = scene rows);
    the composite and the textures made for it (the caller releases them). In list order,
    ``painter`` (paint_pass's) paints the layers that let nothing through."""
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
        if painter is None:
            raise ValueError("compose_pass: list order needs paint_pass's painter")
        return _compose_listed(frame, layers, background, atlases, painter, width, height)
    for step in range(len(layers)):
        whole = (0, 0, width, height)
        current, fbo = _compose_step(
            frame, len(layers), atlases, current, step, whole, made, (width, height)
        )
        frame.release(fbo)
    return current, made


def _compose_step(
    frame: Frame,
    count: int,
    atlases: Mapping[str, moderngl.Texture],
    current: moderngl.Texture,
    step: int,
    rect: tuple[int, int, int, int],
    made: list[moderngl.Texture],
    size: tuple[int, int],
    *,
    listed: bool = False,
    into: moderngl.Framebuffer | None = None,
) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
    """compose.frag's step ``step`` of ``count`` over ``current`` into a new buffer (its
    textures added to ``made``), drawn over ``rect``: where that is not the whole canvas the
    rest of the buffer is a copy of ``current`` (``size``: the canvas's). ``listed``: list
    order. ``into``: ``current``'s own framebuffer, drawn in place, the buffer as it stood
    read from its mip atlas's level 0 (a copy of it: no feedback loop, and nothing else to
    copy). The buffer and its framebuffer."""
    width, height = size
    behind, levels = frame.mip_atlas(current)
    made.append(behind)
    previous = behind if into is not None else current
    if into is not None:
        textures, fbo = [current], into
    else:
        textures, fbo = frame.target(width, height, cleared=False)
        made.extend(textures)
        if rect != (0, 0, width, height):
            frame.draw("copy", fbo, (0, 0, width, height), {}, {"u_source": current})
    uniforms = {
        "u_canvas": (width, height),
        "u_step": step,
        "u_layer_count": count,
        "u_depth_order": int(not listed),
        "u_behind_levels": levels,
    }
    samplers = {**atlases, "u_previous": previous, "u_behind": behind}
    frame.draw("compose", fbo, rect, uniforms, samplers)
    return textures[0], fbo


def _compose_listed(
    frame: Frame,
    layers: Sequence[LayerInputs],
    background: moderngl.Texture,
    atlases: Mapping[str, moderngl.Texture],
    painter: Painter,
    width: int,
    height: int,
) -> tuple[moderngl.Texture, list[moderngl.Texture]]:
    """compose_pass in list order, where step k is layer k at every pixel, so that a step
    changes only the pixels its layer covers (``inputs.covered``). A layer that lets
    nothing through is painted straight over the buffer (``painter.over``: its compositing
    step is ``CI = coverage·(FI, 1) + (1 − coverage)·CI``, the bottom one over the
    background into the buffer); compose.frag draws the step of one that transmits, which
    reads what is behind it from the buffer's mip atlas, in place over its covered rectangle
    (the bottom one into a new buffer, over a copy of the background where it does not
    cover the whole canvas)."""
    made: list[moderngl.Texture] = []
    current, current_fbo = background, None
    for step, inputs in enumerate(layers):
        if not transmits([inputs]):
            if current_fbo is None:
                textures, current_fbo = frame.target(width, height, cleared=False)
                made.extend(textures)
                current = textures[0]
                painter.over(step, current_fbo, under=True, scene_rows=True)
            else:
                painter.over(step, current_fbo, under=False, scene_rows=True)
            continue
        current, current_fbo = _compose_step(
            frame,
            len(layers),
            atlases,
            current,
            step,
            inputs.covered,
            made,
            (width, height),
            listed=True,
            into=current_fbo,
        )
    if current_fbo is not None:
        frame.release(current_fbo)
    return current, made
