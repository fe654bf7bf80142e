"""The numpy reference renderer: a whole document, DESIGN.md §2–4, in float64.

It is the oracle the GLSL path is tested against, so it favours clarity and exactness
over speed, and it exposes every intermediate pass (heights, visibility, AO, order).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from server.scene.ao import divergence_ao, horizon_ao, multiscale_ao
from server.scene.compose import (
    background_plane,
    composite,
    depth_order,
    environment_pyramid,
    unpremultiply,
)
from server.scene.heights import Heights, layer_heights
from server.scene.lights import OVERHEAD
from server.scene.model import DirectionalLight, Document, Light, PointLight
from server.scene.paint import paint_layer
from server.scene.prepare import PreparedLayer, prepare_layer
from server.scene.scan import scan_heights
from server.scene.shadow_scan import scan_visibilities
from server.scene.shadows import visibility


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
    timings_s: dict[str, float]


def light_visibility(
    document: Document,
    layers: Sequence[PreparedLayer],
    heights: Sequence[Heights],
    light: Light,
    method: Literal["walk", "scan"] = "walk",
) -> list[np.ndarray]:
    """Per-layer visibility of one light (all ones where shadows are off).

    ``scan`` serves hard shadows with band scans along rays (``scene.shadow_scan``); soft
    lights and a light straight overhead are marched either way.
    """
    settings = document.render
    width, height = document.canvas.width, document.canvas.height
    if not settings.shadows:
        return [np.ones((height, width)) for _ in layers]
    solids = [p.solid(h) for p, h in zip(layers, heights, strict=True)]
    casting = [
        s if p.layer.material.casts_shadows else None for p, s in zip(layers, solids, strict=True)
    ]
    radius = light.radius_px if isinstance(light, PointLight) else light.angular_radius_deg
    rays = settings.soft_shadow_rays if settings.soft_shadows and radius > 0.0 else 1
    overhead = isinstance(light, DirectionalLight) and max(map(abs, light.direction[:2])) < 1e-6
    if method == "scan" and rays == 1 and not overhead:
        receives = [p.layer.material.receives_shadows for p in layers]
        return scan_visibilities(solids, casting, receives, light, width=width, height=height)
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
    solids = [p.solid(h) for p, h in zip(layers, primary, strict=True)]
    occluders = [
        s if p.layer.material.casts_shadows else None for p, s in zip(layers, solids, strict=True)
    ]
    out = []
    for index, (prepared, heights) in enumerate(zip(layers, primary, strict=True)):
        if settings.ao == "off" or not prepared.layer.material.receives_ao:
            out.append(np.ones(shape))
        elif settings.ao == "horizon":
            out.append(
                horizon_ao(
                    solids[index],
                    occluders,
                    radius_px=radius,
                    directions=settings.ao_directions,
                    strength=settings.ao_strength,
                )
            )
        elif settings.ao == "multiscale":
            out.append(
                multiscale_ao(
                    solids[index], occluders, radius_px=radius, strength=settings.ao_strength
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
    document: Document,
    images: Mapping[str, np.ndarray],
    *,
    lights: Sequence[Light] | None = None,
    method: Literal["walk", "scan"] = "walk",
) -> RenderResult:
    """Render a document with the numpy reference renderer.

    Parameters
    ----------
    document : Document
    images : mapping of str to ndarray
        The image table the document's keys refer to.
    lights : sequence of lights, optional
        Replace the document's lights.
    method : {'walk', 'scan'}
        How heights are computed. ``walk``: the exact per-pixel march (the oracle);
        ``scan``: prefix sums along resampled rays (``scene.scan``), many times faster,
        within 1e-3 of the walk (the walk's ``step_px`` does not apply to it).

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
    clock = _Clock()
    layers = [
        prepare_layer(layer, images, width, height) for layer in document.layers if layer.visible
    ]
    clock.lap("prepare")
    if method not in ("walk", "scan"):
        raise ValueError(f"method: expected 'walk' or 'scan', got {method!r}")
    solve = layer_heights if method == "walk" else scan_heights
    heights = [
        [
            solve(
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
    clock.lap("heights")
    vis = [
        light_visibility(document, layers, heights[i], lamp, method) for i, lamp in enumerate(lamps)
    ]
    clock.lap("visibility")
    ao = ambient_occlusion(document, layers, heights[0])
    clock.lap("ao")
    environment = environment_pyramid(document, images, for_render=True)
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
    clock.lap("shading")
    order = layer_order(document, layers, heights[0])
    rgba = composite(background_plane(document, images, for_render=True), paints, order)
    clock.lap("composite")
    return RenderResult(unpremultiply(rgba), layers, heights, vis, ao, order, clock.laps)


class _Clock:
    """Wall time of each pass, for benchmarks (``RenderResult.timings_s``)."""

    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = now - self._last
        self._last = now
