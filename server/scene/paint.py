"""Shading one layer's covered pixels: the per-layer half of DESIGN.md §4."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from server.scene.compose import LayerPaint
from server.scene.heights import Heights
from server.scene.lights import OVERHEAD, light_vectors
from server.scene.model import Document, Light, PointLight
from server.scene.prepare import PreparedLayer, sample_channel
from server.scene.sampling import sample_lod
from server.scene.shading import fresnel, illumination, reflection_uv, refraction_offset
from server.scene.shapemap import shading_normals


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
