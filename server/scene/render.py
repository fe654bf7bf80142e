"""The numpy reference renderer: a whole document, DESIGN.md §2–4, in float64.

It is the oracle the GLSL path is tested against, so it favours clarity and exactness
over speed, and it exposes every intermediate pass (heights, visibility, AO, order).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from server.scene.ao import divergence_ao, horizon_ao
from server.scene.compose import (
    LayerPaint,
    background_plane,
    composite,
    depth_order,
    environment_pyramid,
    rgb_plane,
    unpremultiply,
)
from server.scene.geometry import LayerGeometry, layer_geometry
from server.scene.heights import Heights, canvas_grid, layer_heights
from server.scene.lights import light_vectors
from server.scene.model import DirectionalLight, Document, Layer, Light, PointLight
from server.scene.sampling import bilinear, sample_lod
from server.scene.shading import fresnel, illumination, reflection_uv, refraction_offset
from server.scene.shadows import Blocker, visibility
from server.scene.shapemap import shading_normals

#: Rays for AO and ordering when a document has no light: straight overhead, so the
#: document's ``default_ray_angle_deg`` gives their direction.
OVERHEAD = DirectionalLight(direction=(0.0, 0.0, 1.0))


@dataclass(frozen=True)
class PreparedLayer:
    """A visible layer sampled on the canvas grid (arrays of shape (rows, cols[, k]))."""

    layer: Layer
    geometry: LayerGeometry
    alpha: np.ndarray
    field: np.ndarray
    base: np.ndarray
    uv: np.ndarray

    @property
    def support(self) -> np.ndarray:
        return self.alpha > 0.0


@dataclass(frozen=True)
class RenderResult:
    """A render and its passes.

    Attributes
    ----------
    rgba : ndarray of shape (rows, cols, 4)
        Straight (not premultiplied) RGBA in [0, 1].
    layers : list of PreparedLayer
        The visible layers, back to front in list order.
    heights : list of list of Heights
        ``heights[light][layer]``; for a document with no light, one entry for
        ``OVERHEAD``.
    visibility : list of list of ndarray
        ``visibility[light][layer]`` of shape (rows, cols), 1 = lit.
    ao : list of ndarray
        Per layer, shape (rows, cols).
    order : int ndarray of shape (L, rows, cols)
        Back-to-front layer index at each pixel.
    """

    rgba: np.ndarray
    layers: list[PreparedLayer]
    heights: list[list[Heights]]
    visibility: list[list[np.ndarray]]
    ao: list[np.ndarray]
    order: np.ndarray


def prepare_layer(
    layer: Layer, images: Mapping[str, np.ndarray], width: int, height: int
) -> PreparedLayer:
    """Decode a layer and sample its shape on the canvas grid."""
    geometry = layer_geometry(layer, images)
    x, y = canvas_grid(width, height)
    alpha = geometry.alpha(x, y)
    field = np.zeros((height, width, 2))
    support = alpha > 0.0
    field[support] = geometry.field(x[support], y[support])
    u, v = geometry.local(x, y)
    rows, cols = geometry.shape.shape
    uv = np.stack([u / cols, v / rows], axis=-1)
    return PreparedLayer(layer, geometry, alpha, field, geometry.base_z(x, y), uv)


def sample_channel(image: np.ndarray, uv: np.ndarray, name: str) -> np.ndarray:
    """A painted channel at layer coordinates ``uv`` (P, 2) → RGB (P, 3); any size."""
    rgb = rgb_plane(image, name)
    rows, cols = rgb.shape[:2]
    return bilinear(rgb, uv[:, 0] * cols, uv[:, 1] * rows)


def _blocker(prepared: PreparedLayer, heights: Heights) -> Blocker:
    geometry = prepared.geometry
    cx, cy = geometry.centre
    return Blocker(heights, prepared.base, geometry.tilt, (float(cx), float(cy)), geometry.z)


def light_visibility(
    document: Document, layers: Sequence[PreparedLayer], heights: Sequence[Heights], light: Light
) -> list[np.ndarray]:
    """Per-layer visibility of one light (all ones where shadows are off)."""
    settings = document.render
    width, height = document.canvas.width, document.canvas.height
    if not settings.shadows:
        return [np.ones((height, width)) for _ in layers]
    solids = [_blocker(p, h) for p, h in zip(layers, heights, strict=True)]
    casting = [
        s if p.layer.material.casts_shadows else None for p, s in zip(layers, solids, strict=True)
    ]
    radius = light.radius_px if isinstance(light, PointLight) else light.angular_radius_deg
    rays = settings.soft_shadow_rays if settings.soft_shadows and radius > 0.0 else 1
    out = []
    for index, prepared in enumerate(layers):
        if not prepared.layer.material.receives_shadows:
            out.append(np.ones((height, width)))
            continue
        out.append(
            visibility(
                solids[index],
                casting,
                light,
                receiver=index,
                width=width,
                height=height,
                step_px=settings.shadow_step_px,
                rays=rays,
            )
        )
    return out


def ambient_occlusion(
    document: Document, layers: Sequence[PreparedLayer], primary: Sequence[Heights]
) -> list[np.ndarray]:
    """Per-layer AO from the primary light's solids (DESIGN.md §3)."""
    settings = document.render
    shape = (document.canvas.height, document.canvas.width)
    radius = settings.ao_radius * document.canvas.width
    solids = [_blocker(p, h) for p, h in zip(layers, primary, strict=True)]
    out = []
    for index, (prepared, heights) in enumerate(zip(layers, primary, strict=True)):
        if settings.ao == "off" or not prepared.layer.material.receives_ao:
            out.append(np.ones(shape))
        elif settings.ao == "horizon":
            out.append(
                horizon_ao(
                    index,
                    solids,
                    radius_px=radius,
                    directions=settings.ao_directions,
                    strength=settings.ao_strength,
                )
            )
        else:
            out.append(
                divergence_ao(
                    prepared.field,
                    heights.domain,
                    prepared.support,
                    radius_px=radius,
                    strength=settings.ao_strength,
                )
            )
    return out


def _paintings(
    prepared: PreparedLayer, images: Mapping[str, np.ndarray], uv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The dark and light paintings at ``uv`` (albedo: ``albedo·shadow_tint``, ``albedo``)."""
    layer = prepared.layer
    material = layer.material
    for kind in ("dark", "light", "albedo"):
        if kind in layer.channels and layer.channels[kind] not in images:
            raise ValueError(
                f"layer {layer.id!r}: {kind} image {layer.channels[kind]!r} is missing"
            )
    name = f"layer {layer.id!r} channel"
    if "dark" in layer.channels:
        dark = sample_channel(images[layer.channels["dark"]], uv, f"{name} 'dark'")
        light = sample_channel(images[layer.channels["light"]], uv, f"{name} 'light'")
        return dark, light
    if "albedo" in layer.channels:
        albedo = sample_channel(images[layer.channels["albedo"]], uv, f"{name} 'albedo'")
    else:
        albedo = np.broadcast_to(np.array(material.color), (uv.shape[0], 3))
    return albedo * np.array(material.shadow_tint), np.array(albedo)


def _optional_channel(
    prepared: PreparedLayer, images: Mapping[str, np.ndarray], kind: str, uv: np.ndarray
) -> np.ndarray | None:
    key = prepared.layer.channels.get(kind)  # type: ignore[call-overload]
    if key is None:
        return None
    if key not in images:
        raise ValueError(f"layer {prepared.layer.id!r}: {kind} image {key!r} is missing")
    return sample_channel(images[key], uv, f"layer {prepared.layer.id!r} channel {kind!r}")


def paint_layer(
    document: Document,
    images: Mapping[str, np.ndarray],
    prepared: PreparedLayer,
    lights: Sequence[Light],
    heights: Sequence[Heights],
    vis: Sequence[np.ndarray],
    ao: np.ndarray,
    environment: list[np.ndarray],
) -> LayerPaint:
    """Shade one layer's covered pixels: FI, opacity, Fresnel, EI(R) and T(p)."""
    material, settings = prepared.layer.material, document.render
    width, height = document.canvas.width, document.canvas.height
    support = prepared.support
    rows, cols = np.nonzero(support)
    x, y, uv, field = cols + 0.5, rows + 0.5, prepared.uv[support], prepared.field[support]
    normal = shading_normals(field, material.s)
    dark, light = _paintings(prepared, images, uv)
    dirs, gains = [], []
    for lamp, lamp_heights, lamp_vis in zip(lights, heights, vis, strict=False):
        to_light, distance = light_vectors(
            lamp, x, y, prepared.base[support] + lamp_heights.f0[support]
        )
        atten = (
            1.0 / (1.0 + lamp.decay * distance / max(width, height))
            if isinstance(lamp, PointLight)
            else 1.0
        )
        gain = lamp.intensity * np.array(lamp.color) * (atten * lamp_vis[support])[:, None]
        dirs.append(to_light)
        gains.append(gain)
    spec_map = _optional_channel(prepared, images, "specular", uv)
    k_s = None
    if settings.specular and material.specular > 0.0:
        k_s = material.specular * (spec_map if spec_map is not None else np.ones((x.size, 3)))
    w, spec = illumination(
        normal, dirs, gains, material, document.ambient, ao[support], specular=k_s
    )
    mask = _optional_channel(prepared, images, "transparency", uv)
    opacity = np.full(x.size, material.opacity)
    if mask is not None:
        opacity = opacity * np.prod(1.0 - mask + np.array(material.material_opacity) * mask, axis=1)
    primary = heights[0]
    thick = primary.f0[support] - primary.f1[support]
    offset = (
        refraction_offset(material, field, normal, thick)
        if settings.refraction
        else np.zeros((x.size, 2))
    )
    toward, _ = light_vectors(
        lights[0] if lights else OVERHEAD, np.array(width / 2), np.array(height / 2), np.array(0.0)
    )
    u, v = reflection_uv(material, field, normal, x, y, (width, height), toward)
    return LayerPaint(
        support=support,
        coverage=np.clip(prepared.alpha[support], 0.0, 1.0),
        color=dark + (light - dark) * w + spec,
        opacity=opacity,
        fresnel=fresnel(normal[:, 2], material) if settings.reflection else np.zeros(x.size),
        reflected=sample_lod(environment, u, v, material.gloss, wrap="mirror"),
        refracted_x=x + offset[:, 0],
        refracted_y=y + offset[:, 1],
        blur_lod=material.translucency
        + material.translucency_blur * np.hypot(offset[:, 0], offset[:, 1]) / max(width, height),
    )


def layer_order(
    document: Document, layers: Sequence[PreparedLayer], primary: Sequence[Heights]
) -> np.ndarray:
    """Back-to-front layer index per pixel: list order, or by ``z_b + F0`` (DESIGN.md §4)."""
    shape = (document.canvas.height, document.canvas.width)
    mode = document.render.layer_order
    if mode == "auto":
        mode = "depth" if any(p.layer.has_depth for p in layers) else "list"
    if mode == "list" or not layers:
        return np.broadcast_to(np.arange(len(layers))[:, None, None], (len(layers),) + shape).copy()
    return depth_order(
        [p.base + np.where(p.support, h.f0, 0.0) for p, h in zip(layers, primary, strict=True)]
    )


def render_document(
    document: Document, images: Mapping[str, np.ndarray], *, lights: Sequence[Light] | None = None
) -> RenderResult:
    """Render a document with the numpy reference renderer.

    Parameters
    ----------
    document : Document
    images : mapping of str to ndarray
        The image table the document's keys refer to.
    lights : sequence of lights, optional
        Replace the document's lights.

    Returns
    -------
    RenderResult

    Raises
    ------
    ValueError
        If an image is missing or malformed (the message names layer and channel).
    """
    lamps = list(document.lights if lights is None else lights)
    width, height = document.canvas.width, document.canvas.height
    layers = [
        prepare_layer(layer, images, width, height) for layer in document.layers if layer.visible
    ]
    heights = [
        [
            layer_heights(
                p.geometry,
                p.layer.material,
                lamp,
                width,
                height,
                default_ray_angle_deg=document.default_ray_angle_deg,
                step_px=document.render.step_px,
            )
            for p in layers
        ]
        for lamp in (lamps or [OVERHEAD])
    ]
    vis = [light_visibility(document, layers, heights[i], lamp) for i, lamp in enumerate(lamps)]
    ao = ambient_occlusion(document, layers, heights[0])
    environment = environment_pyramid(document, images)
    paints = [
        paint_layer(
            document,
            images,
            p,
            lamps,
            [h[i] for h in heights],
            [v[i] for v in vis],
            ao[i],
            environment,
        )
        for i, p in enumerate(layers)
    ]
    order = layer_order(document, layers, heights[0])
    rgba = composite(background_plane(document, images), paints, order)
    return RenderResult(unpremultiply(rgba), layers, heights, vis, ao, order)
