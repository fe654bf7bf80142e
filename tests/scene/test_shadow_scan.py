"""Hard shadows by band scans along rays agree with the march (the fast CPU path)."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.demo import build_demo
from server.scene.fields import ring_shape
from server.scene.model import Canvas, DirectionalLight, Document, Layer, Light, PointLight
from server.scene.render import RenderResult, render_document
from server.scene.shadow_scan import scan_visibilities
from tests.scene.scenes import billboard_document, dome_document, flat_images, ground_layer, shrink


def _mismatch(
    result: RenderResult, document: Document, oversample: float = 2.0, angular: float = 1.0
) -> float:
    """Worst share of receiving pixels, farther than 2 px from a shadow boundary, where the
    scan and the march disagree."""
    worst = 0.0
    width, height = document.canvas.width, document.canvas.height
    for index, light in enumerate(document.lights):
        solids = [p.solid(h) for p, h in zip(result.layers, result.heights[index], strict=True)]
        casting = [
            s if p.layer.material.casts_shadows else None
            for p, s in zip(result.layers, solids, strict=True)
        ]
        receives = [p.layer.material.receives_shadows for p in result.layers]
        scanned = scan_visibilities(
            solids,
            casting,
            receives,
            light,
            width=width,
            height=height,
            oversample=oversample,
            angular=angular,
        )
        for layer, (fast, marched) in enumerate(
            zip(scanned, result.visibility[index], strict=True)
        ):
            lit = marched >= 0.5
            judged = result.layers[layer].support & (shrink(lit, 2) | shrink(~lit, 2))
            if judged.any():
                worst = max(worst, float(np.mean((fast >= 0.5)[judged] != lit[judged])))
    return worst


def _ring_document() -> tuple[Document, dict[str, np.ndarray]]:
    images = flat_images(96)
    images["ring"] = ring_shape(96, 96, 16.0, 40.0, twist=0.2)
    document = Document(
        id="ring",
        canvas=Canvas(width=96, height=96),
        lights=[PointLight(position=(-30.0, 40.0, 40.0))],
        layers=[ground_layer(), Layer(id="ring", channels={"shape": "ring"}, z=12.0)],
    )
    return document, images


CASES: dict[str, tuple[Document, dict[str, np.ndarray]]] = {}


def _case(name: str) -> tuple[Document, dict[str, np.ndarray]]:
    if not CASES:
        lights: list[Light] = [
            PointLight(position=(-20.0, 10.0, 40.0)),
            DirectionalLight(direction=(0.6, 0.5, 0.6)),
        ]
        CASES["dome"] = dome_document(80, lights, 26.0)
        CASES["raised board"] = billboard_document(
            80, [DirectionalLight(direction=(-1.0, 0.0, 1.0))], z=20.0
        )
        CASES["under the board"] = billboard_document(
            80, [PointLight(position=(-60.0, 40.0, 10.0))], z=20.0
        )
        CASES["ring crossed twice"] = _ring_document()
        demo, images = build_demo(96)
        hard = [
            light.model_copy(update={"radius_px": 0.0}) if isinstance(light, PointLight) else light
            for light in demo.lights
        ]
        CASES["demo, hard"] = (demo.model_copy(update={"lights": hard}), images)
    return CASES[name]


@pytest.mark.parametrize(
    "name", ["dome", "raised board", "under the board", "ring crossed twice", "demo, hard"]
)
def test_scan_shadows_match_the_march(name: str) -> None:
    """Masks differ on at most 1% of the receiving pixels away from shadow boundaries."""
    document, images = _case(name)
    assert _mismatch(render_document(document, images), document) <= 0.01


@pytest.mark.parametrize("name", ["dome", "under the board", "ring crossed twice", "demo, hard"])
def test_scan_shadows_at_the_real_time_sampling_match_the_march(name: str) -> None:
    """One sample per pixel and half the polar rays (the quarter level's sampling, with
    sectors that start at the canvas's nearest point): still within 1%."""
    document, images = _case(name)
    result = render_document(document, images)
    assert _mismatch(result, document, oversample=1.0, angular=0.5) <= 0.01


def test_scan_render_is_close_to_the_reference() -> None:
    """render_document(method='scan') (heights and hard shadows by scans) looks like the walk."""
    document, images = _case("demo, hard")
    walk = render_document(document, images).rgba
    scan = render_document(document, images, method="scan").rgba
    assert np.abs(np.rint(walk * 255) - np.rint(scan * 255)).mean() <= 1.0


def test_scan_shadows_refuse_an_overhead_light() -> None:
    """A light straight overhead has only vertical segments: the march serves it, not the scan."""
    document, images = _case("raised board")
    result = render_document(document, images)
    solids = [p.solid(h) for p, h in zip(result.layers, result.heights[0], strict=True)]
    with pytest.raises(ValueError, match="overhead"):
        scan_visibilities(
            solids,
            solids,
            [True, True],
            DirectionalLight(direction=(0.0, 0.0, 1.0)),
            width=80,
            height=80,
        )


def test_render_method_is_checked() -> None:
    """An unknown method is a ValueError naming it."""
    document, images = _case("raised board")
    with pytest.raises(ValueError, match="method"):
        render_document(document, images, method="guess")  # type: ignore[arg-type]
