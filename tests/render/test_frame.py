"""The GLSL pipeline against the numpy reference, pass by pass (issue: GL renderer).

Bounds: heights within 0.5 px RMS and 1.5 px max away from domain edges; hard-shadow masks
differ on at most 1% of the pixels farther than 2 px from a shadow boundary; final 8-bit
images within 2/255 in mean absolute difference. Every frame test runs on both GL height
methods (``walk`` and ``scan``, with the band-scan shadows that come with it), under the same
bounds; the numpy reference is rendered once per document.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping

import numpy as np
import pytest

from server.render.frame import Frame
from server.render.limits import GPULimitError
from server.render.passes import visibility_pass
from server.render.relight import render
from server.render.results import FrameResult
from server.render.uniforms import layer_inputs
from server.scene.demo import build_demo
from server.scene.fields import constant_shape, dome_shape, ring_shape, rotational_shape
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
from server.scene.render import RenderResult, render_document
from tests.scene.scenes import billboard_document, dome_document, flat_images, ground_layer, shrink

pytestmark = pytest.mark.gl

_REFERENCES: dict[str, RenderResult] = {}

LIGHTS: list[Light] = [
    PointLight(position=(-20.0, 10.0, 40.0)),
    DirectionalLight(direction=(0.6, 0.5, 0.6)),
]


def _compare(gl: FrameResult, ref: RenderResult, *, hard: bool = True) -> None:
    assert gl.passes is not None
    for light, per_layer in enumerate(ref.heights):
        for layer, heights in enumerate(per_layer):
            away = shrink(heights.domain, 2)
            if not away.any():
                continue
            error = np.abs(gl.passes.heights[light, layer][..., 0] - heights.f0)[away]
            assert math.sqrt(float(np.mean(error**2))) <= 0.5, (light, layer)
            assert error.max() <= 1.5, (light, layer)
            back = np.abs(gl.passes.heights[light, layer][..., 1] - heights.f1)[away]
            assert back.max() <= 1.5, (light, layer)
    for light, per_layer in enumerate(ref.visibility):
        for layer, vis in enumerate(per_layer):
            support = ref.layers[layer].support
            if hard:
                lit = vis >= 0.5
                far = shrink(lit, 2) | shrink(~lit, 2)
                judged = support & far
                gl_lit = gl.passes.visibility[layer][..., light] >= 0.5
                assert np.mean(gl_lit[judged] != lit[judged]) <= 0.01, (light, layer)
            else:
                assert np.abs(gl.passes.visibility[layer][..., light] - vis)[support].mean() <= 0.02
    ours = np.rint(np.clip(gl.rgba, 0.0, 1.0) * 255.0)
    theirs = np.rint(np.clip(ref.rgba, 0.0, 1.0) * 255.0)
    assert np.abs(ours - theirs).mean() <= 2.0


@pytest.fixture(params=["walk", "scan"])
def heights(request: pytest.FixtureRequest) -> str:
    """The GL height method under test (the band-scan shadows come with ``scan``)."""
    return str(request.param)


def _reference(document: Document, images: Mapping[str, np.ndarray]) -> RenderResult:
    """The numpy reference of a document, rendered once for both height methods."""
    digest = hashlib.sha256(document.model_dump_json().encode())
    for key in sorted(images):
        image = np.ascontiguousarray(images[key])
        digest.update(f"{key}{image.shape}{image.dtype}".encode())
        digest.update(image.tobytes())
    key = digest.hexdigest()
    if key not in _REFERENCES:
        _REFERENCES[key] = render_document(document, images)
    return _REFERENCES[key]


def _both(
    frame: Frame, document: Document, images: dict[str, np.ndarray], heights: str
) -> tuple[FrameResult, RenderResult]:
    gl = render(frame, document, images, passes=True, heights=heights)
    return gl, _reference(document, images)


def test_frame_dome_on_ground(gl_frame: Frame, heights: str) -> None:
    """A dome on a ground under a point and a directional light."""
    document, images = dome_document(64, LIGHTS, 20.0)
    _compare(*_both(gl_frame, document, images, heights))


def test_frame_rotational_field(gl_frame: Frame, heights: str) -> None:
    """The curl field: heights depend on the light, and the GPU agrees with the oracle for both."""
    images = flat_images(64)
    images["swirl"] = rotational_shape(64, 64, 24.0, k=0.7)
    document = Document(
        id="swirl",
        canvas=Canvas(width=64, height=64),
        lights=LIGHTS,
        layers=[ground_layer(), Layer(id="swirl", channels={"shape": "swirl"})],
    )
    _compare(*_both(gl_frame, document, images, heights))


def test_frame_non_convex_domain(gl_frame: Frame, heights: str) -> None:
    """A ring (rays re-enter the domain) with an impossible twist."""
    images = flat_images(72)
    images["ring"] = ring_shape(72, 72, 12.0, 30.0, twist=0.3)
    document = Document(
        id="ring",
        canvas=Canvas(width=72, height=72),
        lights=[PointLight(position=(10.0, 8.0, 50.0))],
        layers=[ground_layer(), Layer(id="ring", channels={"shape": "ring"}, z=6.0)],
    )
    _compare(*_both(gl_frame, document, images, heights))


def test_frame_rotated_scaled_flipped_layer(gl_frame: Frame, heights: str) -> None:
    """A placed layer: rotated, scaled and flipped, its field turning with it."""
    images = flat_images(80)
    images["dome"] = dome_shape(40, 30, 12.0, centre=(16.0, 15.0))
    layer = Layer(
        id="dome",
        channels={"shape": "dome"},
        placement=Placement(x=22.0, y=25.0, rotation_deg=63.0, scale=1.3, flip_x=True),
    )
    document = Document(
        id="placed",
        canvas=Canvas(width=80, height=80),
        lights=LIGHTS,
        layers=[ground_layer(), layer],
    )
    _compare(*_both(gl_frame, document, images, heights))


def test_frame_cast_shadow_of_a_raised_layer(gl_frame: Frame, heights: str) -> None:
    """Two layers: a raised board shadows the ground, and a low light passes under it."""
    for light in (
        DirectionalLight(direction=(-1.0, 0.0, 1.0)),
        PointLight(position=(-60.0, 40.0, 10.0)),
    ):
        document, images = billboard_document(80, [light], z=20.0, ao="horizon")
        _compare(*_both(gl_frame, document, images, heights))


def test_frame_soft_shadows(gl_frame: Frame, heights: str) -> None:
    """Soft shadows agree in mean visibility."""
    lights: list[Light] = [PointLight(position=(-20.0, 10.0, 30.0), radius_px=6.0)]
    document, images = dome_document(64, lights, 20.0)
    _compare(*_both(gl_frame, document, images, heights), hard=False)


@pytest.mark.parametrize(
    "light",
    [
        PointLight(position=(10.0, 12.0, 40.0), radius_px=6.0),
        DirectionalLight(direction=(0.6, 0.3, 0.5), angular_radius_deg=8.0),
    ],
    ids=["point", "directional"],
)
def test_soft_shadow_rays_taken_as_one_interval_a_piece_are_the_marchs(
    gl_frame: Frame, light: Light
) -> None:
    """visibility.frag finds the rays a march piece blocks as one interval of ray indices
    (the elevations between the solid's corner slopes), the numpy march tests each ray: over
    flat layers, whose heights both compute exactly, a slab's soft shadow on the ground is
    the same ray for ray, but for a pixel in a thousand one ray apart (rounding at an
    interval's end). Dropping each interval's first ray moves 0.7 % and 1.5 % of the pixels."""
    images = {
        "flat": constant_shape(64, 64, (0.0, 0.0), thickness=0.0),
        "slab": constant_shape(20, 24, (0.0, 0.0), thickness=0.4),
    }
    document = Document(
        id="slab",
        canvas=Canvas(width=64, height=64),
        lights=[light],
        render=RenderSettings(ao="off"),
        layers=[
            Layer(id="ground", channels={"shape": "flat"}),
            Layer(
                id="slab", channels={"shape": "slab"}, placement=Placement(x=22.0, y=24.0), z=8.0
            ),
        ],
    )
    ours = render(gl_frame, document, images, passes=True).passes
    assert ours is not None
    theirs = render_document(document, images).visibility[0][0]
    assert ((theirs > 0.0) & (theirs < 1.0)).mean() > 0.03  # a penumbra to test
    delta = np.abs(ours.visibility[0][..., 0] - theirs)
    assert delta.max() <= 1.0 / 16.0 + 1e-6  # at most one of the 16 rays
    assert (delta > 1e-6).mean() <= 0.001


def _marched_demo() -> tuple[Document, dict[str, np.ndarray]]:
    """The demo at 64² under two marched lights (a soft point light and a soft directional
    one), every layer casting, the lens too (the demo's does not), so that each of the
    march's loops over the casters counts."""
    document, images = build_demo(64)
    lights: list[Light] = [
        PointLight(position=(12.0, 10.0, 70.0), radius_px=5.0),
        DirectionalLight(direction=(0.9, 0.15, 0.36), angular_radius_deg=2.0),
    ]
    layers = [
        layer.model_copy(
            update={"material": layer.material.model_copy(update={"casts_shadows": True})}
        )
        for layer in document.layers
    ]
    return document.model_copy(update={"lights": lights, "layers": layers}), images


def heights_atlas(frame: Frame, document: Document, images: Mapping[str, np.ndarray]) -> np.ndarray:
    """The heights atlas (light rows, layer columns) of ``document``'s frame under the walk."""
    drawn = render(frame, document, images, passes=True, heights="walk")
    assert drawn.passes is not None
    rows = [np.concatenate(list(per_light), axis=1) for per_light in drawn.passes.heights]
    return np.concatenate(rows, axis=0).astype(np.float32)


def marched_visibility(
    frame: Frame, document: Document, images: Mapping[str, np.ndarray], *, filtered: bool
) -> np.ndarray:
    """visibility_pass of ``document``'s layers under its first two lights (channels 0 and
    1), over the heights of its frame under the walk, drawn on ``frame``."""
    width, height = document.canvas.width, document.canvas.height
    inputs = [layer_inputs(layer, images, width, height) for layer in document.layers]
    heights = frame.upload(heights_atlas(frame, document, images))
    textures, fbo = frame.target(len(inputs) * width, height)
    try:
        visibility_pass(
            frame,
            document,
            inputs,
            document.lights,
            heights,
            fbo,
            width,
            height,
            filtered=filtered,
        )
        return frame.read_target(fbo)[..., :2]
    finally:
        frame.release(heights, *textures, fbo)


def test_the_filtered_march_is_the_texel_fetch_march(gl_frame: Frame) -> None:
    """Every level's frames march over the heights premultiplied and filtered by the GPU
    (visibility_filtered*, one fetch a solid in place of maskedHeights' four): on the
    demo's heights, with every layer casting, under a marched soft light and a marched soft
    directional light, its visibility is the texel-fetch march's (measured: on every pixel;
    the bound, a ray on a pixel in a hundred, leaves room for a GPU's coarser filter
    weights). Reading every light's solids from light 0's row fails it."""
    document, images = _marched_demo()
    plain = marched_visibility(gl_frame, document, images, filtered=False)
    filtered_vis = marched_visibility(gl_frame, document, images, filtered=True)
    assert ((plain > 0.0) & (plain < 1.0)).mean() > 0.02  # penumbrae to compare
    delta = np.abs(filtered_vis - plain)
    assert delta.max() <= 1.0 / 16.0 + 1e-6
    assert (delta > 1e-6).mean() <= 0.01


@pytest.mark.parametrize("mode", ["linear", "snell"])
def test_frame_glass_layer_refracts_what_is_behind(
    gl_frame: Frame, mode: str, heights: str
) -> None:
    """A glass dome refracts, reflects and blurs the layers behind it."""
    images = flat_images(64)
    x = (np.arange(64) + 0.5) / 64.0
    images["stripes"] = np.stack([0.5 + 0.5 * np.sin(20 * x)[None, :].repeat(64, 0)] * 3, axis=-1)
    images["lens"] = dome_shape(40, 40, 18.0, thickness=0.6)
    glass = Material(opacity=0.1, refraction=mode, refraction_a=0.5, translucency=0.5, specular=0.6)  # type: ignore[arg-type]
    document = Document(
        id="glass",
        canvas=Canvas(width=64, height=64),
        lights=[PointLight(position=(10.0, 10.0, 60.0))],
        layers=[
            Layer(id="back", channels={"shape": "flat", "albedo": "stripes"}),
            Layer(
                id="lens",
                channels={"shape": "lens"},
                placement=Placement(x=12.0, y=12.0),
                z=5.0,
                material=glass,
            ),
        ],
    )
    _compare(*_both(gl_frame, document, images, heights))


def test_list_order_steps_draw_only_their_layers_rectangles(gl_frame: Frame) -> None:
    """In list order each compositing step changes only the pixels its layer covers: an
    opaque layer is painted over the buffer (the bottom one over the background) and a
    transmitting one composites over a copy, each over its covered rectangle. With the
    layers' depths in list order everywhere, per-pixel depth order composites the same
    layers in the same order with every step over the whole canvas: the two frames agree to
    float rounding, whatever the steps above or below a transmitting layer."""
    images = {
        "dome": dome_shape(28, 28, 13.0, thickness=0.5),
        "disc": dome_shape(20, 20, 9.0, thickness=0.5),
        "red": np.array([[[230, 40, 30]]], dtype=np.uint8),
    }
    glass = Material(opacity=0.2, refraction="linear", refraction_a=0.5, specular=0.5)
    layers = [
        Layer(
            id="glass-low",
            channels={"shape": "dome"},
            placement=Placement(x=4.0, y=6.0),
            material=glass,
        ),
        Layer(
            id="opaque",
            channels={"shape": "disc", "albedo": "red"},
            placement=Placement(x=20.0, y=14.0),
            z=30.0,
        ),
        Layer(
            id="glass-high",
            channels={"shape": "dome"},
            placement=Placement(x=14.0, y=26.0),
            z=60.0,
            material=glass,
        ),
        Layer(id="on-top", channels={"shape": "disc"}, placement=Placement(x=38.0, y=34.0), z=90.0),
    ]
    listed = Document(
        id="steps",
        canvas=Canvas(width=64, height=56),
        lights=[PointLight(position=(20.0, 12.0, 160.0))],
        render=RenderSettings(layer_order="list", soft_shadows=False),
        layers=layers,
    )
    per_pixel = listed.model_copy(
        update={"render": listed.render.model_copy(update={"layer_order": "depth"})}
    )
    ours = render(gl_frame, listed, images).rgba
    theirs = render(gl_frame, per_pixel, images).rgba
    assert np.abs(ours - theirs).max() <= 1e-5
    # the layers show: the frame is not the background alone
    assert (np.abs(ours - ours[0, -1]).max(axis=-1) > 0.05).mean() > 0.3


def test_the_layer_loops_bound_leaves_the_shadows_as_they_are(gl_frame: Frame) -> None:
    """visibility_layers4 (documents of at most four layers) and visibility (up to eight)
    differ only in their loops' bound: the demo's layers, all casting, under a marched soft
    light and a soft directional one, with two more layers placed off the canvas (they
    cover and cast nothing), give the same visibility to the bit, and the frame with them is
    the frame without (within the filtered AO's rounding)."""
    document, images = _marched_demo()
    away = [
        layer.model_copy(update={"id": f"away-{k}", "placement": Placement(x=500.0 + 100 * k)})
        for k, layer in enumerate(document.layers[1:])
    ]
    more = document.model_copy(update={"layers": [*document.layers, *away]})
    assert len(document.layers) <= 4 < len(more.layers)
    few = render(gl_frame, document, images, passes=True)
    many = render(gl_frame, more, images, passes=True)
    assert few.passes is not None and many.passes is not None
    count = len(document.layers)
    assert np.array_equal(few.passes.visibility, many.passes.visibility[:count])
    assert few.passes.visibility[..., :2].min() < 0.5  # the lights cast shadows here
    # the AO reads a filtered heights atlas two layers wider, whose coordinates round apart
    # (measured 2.1e-6)
    assert np.abs(few.rgba - many.rgba).max() <= 1e-5


@pytest.mark.parametrize("casting", [(True, False, False), (True, True, False), (False,) * 3])
def test_the_march_visits_the_layers_up_to_the_last_caster(
    gl_frame: Frame, casting: tuple[bool, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    """visibility*_layers1 and _layers2 stop their loops past the last casting layer (the
    demo's glass casts nothing): the visibility is the loops' of every layer to the bit."""
    from server.render import passes

    document, images = _marched_demo()
    layers = [
        layer.model_copy(
            update={"material": layer.material.model_copy(update={"casts_shadows": c})}
        )
        for layer, c in zip(document.layers, casting, strict=True)
    ]
    document = document.model_copy(update={"layers": layers})
    chosen = passes.march_layers_suffix([layer_inputs(x, images, 64, 64) for x in layers])
    assert chosen == ("_layers2" if casting[1] else "_layers1")
    short = render(gl_frame, document, images, passes=True)
    monkeypatch.setattr(passes, "MARCH_LAYER_LOOPS", ())  # every layer, up to eight
    whole = render(gl_frame, document, images, passes=True)
    assert short.passes is not None and whole.passes is not None
    assert np.array_equal(short.passes.visibility, whole.passes.visibility)
    if casting[0]:
        assert short.passes.visibility[..., :2].min() < 0.5  # the lights cast shadows here


@pytest.mark.parametrize(
    ("level", "loops"),
    [("quarter", "_d4s4"), ("quarter-horizon-ao", "_d8s4"), ("half", "_d8s8")],
)
def test_the_ao_loop_variants_are_the_unbounded_ones(
    gl_frame: Frame, level: str, loops: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The reduced levels' AO takes the variant whose constant direction and sample loops
    are the first of AO_LOOPS to reach its counts (4 or 8 directions, 4 or 8 samples): the
    AO is that of the loops bounded by 64 and 16, to the bit; loops shorter than its counts
    change it."""
    from server.render import passes
    from server.render.quality import LEVELS

    document, images = build_demo(64)
    # a radius of 4.8 px at the quarter level's 16 px and 9.6 px at the half level's 32 px:
    # more samples than the levels' caps
    settings = document.render.model_copy(update={"ao_radius": 0.3})
    document = document.model_copy(update={"render": settings})
    quality = next(q for q in LEVELS if q.name == level)
    chosen: list[str] = []
    suffix = passes.ao_loops_suffix

    def spy(directions: int, samples: int) -> str:
        chosen.append(suffix(directions, samples))
        return chosen[-1]

    monkeypatch.setattr(passes, "ao_loops_suffix", spy)
    bounded = render(gl_frame, document, images, quality=quality, passes=True).passes
    assert chosen and set(chosen) == {loops}
    monkeypatch.setattr(passes, "ao_loops_suffix", lambda _d, _s: "")
    whole = render(gl_frame, document, images, quality=quality, passes=True).passes
    assert bounded is not None and whole is not None
    assert bounded.ao.min() < 0.9
    assert np.array_equal(bounded.ao, whole.ao)
    if loops != "_d4s4":
        monkeypatch.setattr(passes, "ao_loops_suffix", lambda _d, _s: "_d4s4")
        short = render(gl_frame, document, images, quality=quality, passes=True).passes
        assert short is not None and not np.array_equal(short.ao, whole.ao)


def test_the_ao_loops_suffix_is_the_first_bounds_that_reach_the_counts() -> None:
    """Counts up to (4, 4), (8, 4), (8, 8) take those bounds; past them the unbounded
    program (64 directions, 16 samples)."""
    from server.render.passes import ao_loops_suffix

    assert ao_loops_suffix(4, 4) == ao_loops_suffix(1, 2) == "_d4s4"
    assert ao_loops_suffix(8, 4) == ao_loops_suffix(5, 1) == "_d8s4"
    assert ao_loops_suffix(4, 5) == ao_loops_suffix(8, 8) == "_d8s8"
    assert ao_loops_suffix(9, 4) == ao_loops_suffix(8, 9) == ao_loops_suffix(64, 16) == ""


def test_visibility_and_ao_drawn_where_the_layer_covers_are_those_of_its_column(
    gl_frame: Frame, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The march and the AO draw only a receiver's covered rectangle and clear the rest of
    its column to what they write where it has no heights: the atlases are those of draws
    over the whole column, to the bit (the demo's ring and glass cover 39 % and 18 % of it)."""
    from server.render import passes

    document, images = _marched_demo()
    covered = render(gl_frame, document, images, passes=True).passes
    monkeypatch.setattr(
        passes, "covered_draw_rect", lambda _f, _b, _i, column, w, h, _o: (*column, w, h)
    )
    whole = render(gl_frame, document, images, passes=True).passes
    assert covered is not None and whole is not None
    assert np.array_equal(covered.visibility, whole.visibility)
    assert np.array_equal(covered.ao, whole.ao)
    assert covered.ao.min() < 0.9 and covered.visibility[..., :2].min() < 0.5


@pytest.mark.parametrize("level", ["full", "quarter"])
def test_the_two_light_paints_are_the_four_light_ones(
    gl_frame: Frame, level: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """paint*_two_lights bound the light loop by 2 where the *_lights ones bound it by 4:
    the demo's two lights give the same frame to the bit either way."""
    from server.render import shade_passes
    from server.render.quality import LEVELS

    document, images = build_demo(64)
    assert len(document.lights) == 2
    quality = next(q for q in LEVELS if q.name == level)
    drawn: list[str] = []
    chosen = shade_passes._paint_program

    def spy(*args: object, **kwargs: object) -> str:
        name = chosen(*args, **kwargs)  # type: ignore[arg-type]
        drawn.append(name)
        return name

    monkeypatch.setattr(shade_passes, "_paint_program", spy)
    two = render(gl_frame, document, images, quality=quality).rgba
    assert drawn and all(name.endswith("_two_lights") for name in drawn)

    def four(*args: object, **kwargs: object) -> str:
        name: str = chosen(*args, **kwargs)  # type: ignore[arg-type]
        if name.startswith("paint_over"):
            return name.replace("_two_lights", "_lights")
        return name.removesuffix("_two_lights")

    monkeypatch.setattr(shade_passes, "_paint_program", four)
    assert np.array_equal(two, render(gl_frame, document, images, quality=quality).rgba)


def test_frame_demo_document(gl_frame: Frame, heights: str) -> None:
    """The demo (impossible ring, glass, two lights, soft shadow) at 64²."""
    document, images = build_demo(64)
    _compare(*_both(gl_frame, document, images, heights), hard=False)


def test_frame_divergence_ao_and_depth_order(gl_frame: Frame, heights: str) -> None:
    """Divergence AO and per-pixel depth order (two crossing tilted layers)."""
    images = {
        "flat": constant_shape(32, 64, (0.0, 0.0), thickness=0.0),
        "dome": dome_shape(32, 64, 14.0),
        "red": np.array([[[255, 0, 0]]], dtype=np.uint8),
    }
    document = Document(
        id="cross",
        canvas=Canvas(width=64, height=32),
        lights=[DirectionalLight(direction=(0.3, 0.2, 0.9))],
        render=RenderSettings(ao="divergence"),
        layers=[
            Layer(id="a", channels={"shape": "flat", "albedo": "red"}, tilt=(0.5, 0.0)),
            Layer(id="b", channels={"shape": "dome"}, tilt=(-0.5, 0.0)),
        ],
    )
    _compare(*_both(gl_frame, document, images, heights))


def test_frame_refuses_more_than_the_gpu_supports(gl_frame: Frame) -> None:
    """More than 8 layers, 4 lights or 32 soft rays: a clear error naming the limit."""
    images = flat_images(8)
    layers = [ground_layer().model_copy(update={"id": f"l{i}"}) for i in range(9)]
    many_layers = Document(id="m", canvas=Canvas(width=8, height=8), layers=layers)
    with pytest.raises(GPULimitError, match="at most 8 visible layers"):
        render(gl_frame, many_layers, images)
    lights: list[Light] = [PointLight(position=(1.0, 1.0, float(i + 1))) for i in range(5)]
    with pytest.raises(GPULimitError, match="at most 4 lights"):
        render(
            gl_frame,
            many_layers.model_copy(update={"layers": layers[:1], "lights": lights}),
            images,
        )
    rays = many_layers.model_copy(
        update={"layers": layers[:1], "render": RenderSettings(soft_shadow_rays=64)}
    )
    with pytest.raises(GPULimitError, match="soft_shadow_rays"):
        render(gl_frame, rays, images)


def test_a_draw_into_an_empty_rectangle_draws_nothing(gl_frame: Frame) -> None:
    """A layer placed off the canvas covers an empty rectangle, and its passes draw there:
    nothing (moderngl takes a viewport of no width for the whole framebuffer; the layer
    loops' test above failed on it, with the other layers' heights overwritten)."""
    ones = gl_frame.upload(np.ones((8, 8, 4), dtype=np.float32))
    textures, fbo = gl_frame.target(8, 8)
    try:
        gl_frame.draw("copy", fbo, (3, 0, 0, 8), {}, {"u_source": ones})
        gl_frame.draw("copy", fbo, (0, 3, 8, 0), {}, {"u_source": ones})
        assert not gl_frame.read_target(fbo).any()
        gl_frame.draw("copy", fbo, (3, 0, 1, 8), {}, {"u_source": ones})
        assert gl_frame.read_target(fbo)[..., 3, :].all()
    finally:
        gl_frame.release(ones, *textures, fbo)


def test_mip_layout_fits_every_level() -> None:
    """Odd sizes round up, so the column of levels may be taller than level 0 (5 → 3+2+1)."""
    from server.render.frame import mip_layout

    sizes = [(7, 5), (4, 3), (2, 2), (1, 1)]
    (width, height), corners = mip_layout(sizes)
    assert corners == [(0, 0), (7, 0), (7, 3), (7, 5)]
    assert (width, height) == (11, 6)
    for (x, y), (w, h) in zip(corners, sizes, strict=True):
        assert x + w <= width and y + h <= height


def test_frame_frosted_glass_on_an_odd_canvas(gl_frame: Frame, heights: str) -> None:
    """Translucency blur samples the GPU mip chain of the buffer; on a 50×45 canvas its
    levels overflow level 0's height, and the frame still matches the reference."""
    images = {"flat": constant_shape(45, 50, (0.0, 0.0), thickness=0.0)}
    x = (np.arange(50) + 0.5) / 50.0
    images["stripes"] = np.stack([0.5 + 0.5 * np.sin(25 * x)[None, :].repeat(45, 0)] * 3, axis=-1)
    images["frost"] = constant_shape(45, 50, (0.0, 0.0), thickness=0.3)
    document = Document(
        id="frost",
        canvas=Canvas(width=50, height=45),
        lights=[PointLight(position=(25.0, 20.0, 60.0))],
        render=RenderSettings(ao="off"),
        layers=[
            Layer(id="back", channels={"shape": "flat", "albedo": "stripes"}),
            Layer(
                id="frost",
                channels={"shape": "frost"},
                material=Material(opacity=0.0, translucency=3.0),
            ),
        ],
    )
    _compare(*_both(gl_frame, document, images, heights))
