"""GPU heights by scans along rays agree with the numpy walk (the fast GL path)."""

from __future__ import annotations

import numpy as np
import pytest

from server.render.frame import Frame
from server.render.relight import render
from server.scene.demo import build_demo
from server.scene.fields import dome_shape, ring_shape, rotational_shape
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Light,
    Material,
    Placement,
    PointLight,
    RenderSettings,
)
from server.scene.render import render_document

pytestmark = pytest.mark.gl

N = 96
SHAPES = {
    "dome": dome_shape(N, N, 38.0),
    "curl": rotational_shape(N, N, 38.0, k=0.7),
    "ring": ring_shape(N, N, 15.0, 42.0, twist=0.3),
}
LIGHTS: dict[str, Light] = {
    "centre": PointLight(position=(48.3, 45.2, 40.0)),
    "outside": PointLight(position=(-30.0, 20.0, 50.0)),
    "directional": DirectionalLight(direction=(0.6, -0.3, 0.5)),
}


def _heights(
    frame: Frame, layer: Layer, images: dict[str, np.ndarray], light: Light
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GPU scanned F0, the numpy walk's F0 and the domain of one layer for one light."""
    document = Document(
        id="scan",
        canvas=Canvas(width=N, height=N),
        lights=[light],
        render=RenderSettings(shadows=False, ao="off"),
        layers=[layer],
    )
    result = render(frame, document, images, passes=True, heights="scan")
    exact = render_document(document, images).heights[0][0]
    assert result.passes is not None
    return result.passes.heights[0, 0][..., 0], exact.f0, exact.domain


@pytest.mark.parametrize("light", LIGHTS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_gl_scan_heights_match_the_walk(gl_frame: Frame, shape: str, light: str) -> None:
    """Relative RMS ≤ 1e-3 of the largest height and max ≤ 0.5 px against the numpy walk."""
    layer = Layer(id="a", channels={"shape": "s"})
    scanned, exact, domain = _heights(gl_frame, layer, {"s": SHAPES[shape]}, LIGHTS[light])
    error = (scanned - exact)[domain]
    largest = float(np.abs(exact[domain]).max())
    assert np.sqrt(np.mean(error**2)) / largest <= 1e-3
    assert np.abs(error).max() <= 0.5


@pytest.mark.parametrize("foot", [(53.7, 33.7), (57.4, 14.675), (56.3903, 33.3212)], ids=str)
def test_gl_scan_of_rays_grazing_the_hole(gl_frame: Frame, foot: tuple[float, float]) -> None:
    """Feet whose rays pass the ring's hole between two samples (the first two), or whose
    walk's decisive step lies 1e-4 px from the edge (the third, which float32 sums of steps
    put on the wrong side): the relative RMS stays ≤ 1e-3."""
    layer = Layer(id="a", channels={"shape": "s"})
    light = PointLight(position=(*foot, 40.0))
    scanned, exact, domain = _heights(gl_frame, layer, {"s": SHAPES["ring"]}, light)
    error = (scanned - exact)[domain]
    assert np.sqrt(np.mean(error**2)) / np.abs(exact[domain]).max() <= 1e-3


def _depth_layer(n: int) -> tuple[Layer, dict[str, np.ndarray]]:
    """A placed dome whose depth channel is a ramp with two steps (as tests/scene/test_scan)."""
    x = np.broadcast_to((np.arange(60) + 0.5)[None, :], (50, 60))
    layer = Layer(
        id="a",
        channels={"shape": "s", "depth": "z"},
        placement=Placement(x=20.0, y=18.0, rotation_deg=35.0, scale=0.9, flip_y=True),
        material=Material(n=n),
    )
    depth = 0.2 * x / 60.0 + 0.1 * (x > 20) + 0.1 * (x > 40)
    return layer, {"s": dome_shape(50, 60, 22.0), "z": depth}


DEPTH_LIGHTS: dict[str, Light] = {
    "outside": PointLight(position=(-30.0, 20.0, 50.0)),
    "on the layer": PointLight(position=(52.0, 45.0, 30.0)),
    "directional": DirectionalLight(direction=(0.6, -0.3, 0.5)),
}


@pytest.mark.parametrize("light", DEPTH_LIGHTS, ids=str)
def test_gl_scan_of_a_layer_with_depth(gl_frame: Frame, light: str) -> None:
    """G1 is scanned as K1 = G1 − Z (depth steps stay sharp): relative RMS ≤ 1e-3, max ≤ 0.5
    px against the numpy walk, with the foot off the layer, on it (the carry past the foot)
    and for parallel rays."""
    layer, images = _depth_layer(0)
    scanned, exact, domain = _heights(gl_frame, layer, images, DEPTH_LIGHTS[light])
    error = (scanned - exact)[domain]
    assert np.sqrt(np.mean(error**2)) / np.abs(exact[domain]).max() <= 1e-3
    assert np.abs(error).max() <= 0.5


def test_gl_scan_walks_quantised_depth(gl_frame: Frame) -> None:
    """With q_n (n > 0) K1 = G1 − Z varies along a segment and the GPU scan keeps no
    per-sample G1: such a layer takes the walk (heights equal to heights='walk')."""
    layer, images = _depth_layer(2)
    document = Document(
        id="scan",
        canvas=Canvas(width=N, height=N),
        lights=[DEPTH_LIGHTS["on the layer"]],
        render=RenderSettings(shadows=False, ao="off"),
        layers=[layer],
    )
    scanned = render(gl_frame, document, images, passes=True, heights="scan").passes
    walked = render(gl_frame, document, images, passes=True, heights="walk").passes
    assert scanned is not None and walked is not None
    np.testing.assert_array_equal(scanned.heights, walked.heights)


def test_gl_scan_frame_of_the_demo(gl_frame: Frame) -> None:
    """The whole demo with scanned heights stays within 2/255 of the reference."""
    document, images = build_demo(64)
    rgba = render(gl_frame, document, images, heights="scan").rgba
    reference = render_document(document, images).rgba
    assert np.abs(np.rint(rgba * 255) - np.rint(reference * 255)).mean() <= 2.0


def test_gl_heights_method_is_checked(gl_frame: Frame) -> None:
    """An unknown heights method is refused, naming it."""
    document, images = build_demo(32)
    with pytest.raises(ValueError, match="heights"):
        render(gl_frame, document, images, heights="guess")


@pytest.mark.parametrize("case", ["dome", "board", "demo", "far point light"])
def test_gl_band_scan_shadows_match_the_march(gl_frame: Frame, case: str) -> None:
    """Hard shadows by band scans (directional lights, point lights off the canvas): masks
    within 1% of the numpy march away from shadow boundaries, and the frame within 2/255."""
    from tests.scene.scenes import billboard_document, dome_document, shrink

    light = DirectionalLight(direction=(0.6, 0.5, 0.6))
    if case == "dome":
        document, images = dome_document(80, [light], 26.0)
    elif case == "board":
        document, images = billboard_document(
            80, [DirectionalLight(direction=(-1.0, 0.0, 1.0))], z=20.0
        )
    else:
        demo, images = build_demo(96)
        document = demo.model_copy(update={"lights": [light]})
    result = render(gl_frame, document, images, passes=True, heights="scan")
    reference = render_document(document, images)
    assert result.passes is not None
    for layer, marched in enumerate(reference.visibility[0]):
        lit = marched >= 0.5
        judged = reference.layers[layer].support & (shrink(lit, 2) | shrink(~lit, 2))
        scanned = result.passes.visibility[layer][..., 0] >= 0.5
        assert np.mean(scanned[judged] != lit[judged]) <= 0.01
    assert np.abs(np.rint(result.rgba * 255) - np.rint(reference.rgba * 255)).mean() <= 2.0


@pytest.mark.parametrize("angular", [1.0, 0.5])
@pytest.mark.parametrize("light", LIGHTS, ids=str)
@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_gl_blend_lookup_matches_the_numpy_blend(
    gl_frame: Frame, shape: str, light: str, angular: float
) -> None:
    """The lookup of the real-time levels (``edges="blend"``: corners on no segment left out
    of the blend) gives the numpy scan's heights at one sample per pixel, with all or half
    the polar rays (relative RMS ≤ 2e-4)."""
    from server.render.quality import Quality
    from server.scene.geometry import layer_geometry
    from server.scene.scan import scan_heights

    layer = Layer(id="a", channels={"shape": "s"})
    images = {"s": SHAPES[shape]}
    document = Document(
        id="scan",
        canvas=Canvas(width=N, height=N),
        lights=[LIGHTS[light]],
        render=RenderSettings(shadows=False, ao="off"),
        layers=[layer],
    )
    level = Quality(oversample=1.0, angular=angular, edges="blend", name="blend")
    result = render(gl_frame, document, images, passes=True, heights="scan", quality=level)
    assert result.passes is not None
    ours = result.passes.heights[0, 0][..., 0]
    geometry = layer_geometry(layer, images)
    twin = scan_heights(
        geometry,
        layer.material,
        LIGHTS[light],
        N,
        N,
        oversample=1.0,
        angular=angular,
        edges="blend",
    )
    domain = twin.domain
    error = (ours - twin.f0)[domain]
    largest = float(np.abs(twin.f0[domain]).max())
    assert float(np.sqrt(np.mean(error**2))) / largest <= 2e-4


def _bomb_document(side: int, canvas: int, light: Light) -> tuple[Document, dict[str, np.ndarray]]:
    """A flat, covering ``side``² shape map at its default placement on a smaller canvas."""
    image = np.empty((side, side, 4), np.uint8)
    image[...] = (128, 128, 200, 255)
    document = Document(
        id="bomb",
        canvas=Canvas(width=canvas, height=canvas),
        lights=[light],
        render=RenderSettings(shadows=False, ao="off"),
        layers=[Layer(id="a", channels={"shape": "s"})],
    )
    return document, {"s": image}


def test_grid_fits_refuses_grids_sized_by_an_upload() -> None:
    """On a 2048² canvas: a 6324² upload under the default light (straight down) would scan
    a 12655² grid, targets of 2.4 GiB each that llvmpipe refuses (a 500), and a 4000² one
    on the diagonal 31 texels a pixel (four targets of 2 GB): both take the walk; a layer
    filling the canvas, 8 texels a pixel on the diagonal, is scanned. (Small images
    scaled to those sides: the grid follows the layer's extent on the canvas.)"""
    from server.render.scan_passes import _layout, grid_fits
    from server.render.uniforms import layer_inputs

    down = DirectionalLight(direction=(0.0, 0.0, 1.0))
    diagonal = DirectionalLight(direction=(1.0, 1.0, 1.0))
    for side, scale, light, fits in (
        (102, 62.0, down, False),  # 6324 px
        (100, 40.0, diagonal, False),  # 4000 px
        (64, 32.0, diagonal, True),  # 2048 px
    ):
        document, images = _bomb_document(side, 2048, light)
        layer = document.layers[0].model_copy(update={"placement": Placement(scale=scale)})
        inputs = layer_inputs(layer, images, 2048, 2048)
        lay, _ = _layout(document, inputs, light, 2.0, 1.0)
        assert grid_fits(document, lay) is fits, (side * scale, lay.count, lay.samples)


def test_gl_layer_far_past_the_canvas_takes_the_walk(gl_frame: Frame, monkeypatch) -> None:
    """A 400² layer on a 16² canvas (a grid of 2500 texels a pixel) is walked, not scanned,
    and its heights still match the numpy walk."""
    drawn: list[str] = []
    draw = gl_frame.draw
    monkeypatch.setattr(gl_frame, "draw", lambda name, *a: (drawn.append(name), draw(name, *a)))
    document, images = _bomb_document(400, 16, DirectionalLight(direction=(0.6, -0.3, 0.5)))
    result = render(gl_frame, document, images, passes=True, heights="scan")
    exact = render_document(document, images).heights[0][0]
    assert "scan_warp" not in drawn and "heights" in drawn
    assert result.passes is not None
    scanned = result.passes.heights[0, 0][..., 0]
    assert np.abs(scanned - exact.f0)[exact.domain].max() <= 0.5
