"""A document set up once and relit (server/render/relight.py), and the quality knobs.

The reduced levels compute heights, shadows and AO on the document scaled by k and
upsample them; they are held to their own, looser bounds against the full-quality frame
of the same GL path (the exact bounds of the renderer issue belong to FULL).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from server.render.calibrate import calibrate
from server.render.frame import Frame
from server.render.quality import FULL, LEVELS, Quality, choose
from server.render.relight import Relighter, render
from server.scene.model import DirectionalLight, Light, PointLight
from tests.scene.scenes import dome_document, shrink

pytestmark = pytest.mark.gl

A: list[Light] = [PointLight(position=(-20.0, 10.0, 40.0))]
B: list[Light] = [DirectionalLight(direction=(0.6, -0.5, 0.6))]


def test_relighting_keeps_nothing_of_the_previous_light(gl_frame: Frame) -> None:
    """Relit from A then B, a set-up document gives B's frame exactly (pooled targets are
    cleared, nothing light-dependent survives from one frame to the next)."""
    document, images = dome_document(48, A, radius=16.0, soft_shadows=False)
    fresh = render(gl_frame, document, images, B, heights="scan").rgba
    with Relighter(gl_frame, document, images, heights="scan") as relighter:
        relighter.relight(A)
        relighter.relight(B)
        np.testing.assert_array_equal(relighter.read(), fresh)
        relighter.relight(A)
        np.testing.assert_array_equal(
            relighter.read(), render(gl_frame, document, images, A, heights="scan").rgba
        )


def test_read_before_any_frame_names_the_missing_call(gl_frame: Frame) -> None:
    document, images = dome_document(16, A, radius=5.0)
    with Relighter(gl_frame, document, images) as relighter:
        with pytest.raises(RuntimeError, match="relight first"):
            relighter.read()


@pytest.mark.parametrize("level", [q for q in LEVELS if q.scale < 1.0], ids=lambda q: q.name)
def test_reduced_levels_stay_close_to_the_full_frame(gl_frame: Frame, level: Quality) -> None:
    """Heights within 2 % of the largest height (relative RMS, away from the rim), coverage
    and domain exactly the full canvas's (they come from the full-resolution prepare), hard
    shadow masks within 5 % of the judged pixels, the image within 3/255 on average."""
    over = [PointLight(position=(60.0, 40.0, 50.0))]  # band-scanned at the reduced levels
    document, images = dome_document(96, A + over + B, radius=30.0, soft_shadows=False)
    full = render(gl_frame, document, images, heights="scan", passes=True)
    reduced = render(gl_frame, document, images, heights="scan", passes=True, quality=level)
    assert full.passes is not None and reduced.passes is not None
    for light in range(3):
        exact = full.passes.heights[light, 1]
        approx = reduced.passes.heights[light, 1]
        np.testing.assert_array_equal(approx[..., 2:], exact[..., 2:])
        away = shrink(exact[..., 3] > 0.5, 3)
        error = (approx[..., 0] - exact[..., 0])[away]
        assert math.sqrt(float(np.mean(error**2))) <= 0.02 * float(exact[..., 0].max()), light
        lit = full.passes.visibility[1][..., light] >= 0.5
        judged = (shrink(lit, 3) | shrink(~lit, 3)) & (exact[..., 3] > 0.5)
        ours = reduced.passes.visibility[1][..., light] >= 0.5
        assert np.mean(ours[judged] != lit[judged]) <= 0.05, light
    a = np.rint(np.clip(full.rgba, 0, 1) * 255)
    b = np.rint(np.clip(reduced.rgba, 0, 1) * 255)
    assert np.abs(a - b).mean() <= 3.0


def test_painting_from_the_small_atlases_equals_upsampling_them_first(gl_frame: Frame) -> None:
    """Layers painted straight onto the composite read the reduced heights, visibility and
    AO themselves (the merged atlas, a row per light: lib/upsample.glsl); asked for full
    passes, the frame upsamples them into canvas-sized atlases first. Both give the same
    image, within the packed surface's rounding (1.5/255) and the merged fetch's stand-in for
    the upsample's weights at the domain's rim (one pixel of 16 384 is 1.6/255 off: 2/255)."""
    document, images = dome_document(64, A + B, radius=20.0, soft_shadows=False)
    level = Quality(scale=0.5, oversample=1.0, name="half")
    with Relighter(gl_frame, document, images, heights="scan", quality=level) as relighter:
        assert relighter.over
        laps = relighter.relight()
        assert "upsample" not in laps
        direct = relighter.read()
        with pytest.raises(RuntimeError, match="full_passes"):
            relighter.passes()
        assert "upsample" in relighter.relight(full_passes=True)
        np.testing.assert_allclose(direct, relighter.read(), atol=2.0 / 255)


def test_the_lights_past_the_first_run_on_the_extra_canvas(gl_frame: Frame) -> None:
    """With extra_lights_scale, a frame whose paint reads the merged atlases computes the
    first light at the level's scale and the others at the smaller one (their own laps), and
    each light reads its own row of the extra atlas: two coloured lights with long shadows
    of their own, at a quarter of the size in place of a half, stay within 0.8/255 of the
    frame that computes them at a half (mean; p99 20/255: their shadows' edges, within a few
    pixels). Reading the extra rows one light off gives mean 1.7, p99 41; the lights'
    shadows left out, 6.0. Full passes and one-light frames do not split."""
    lights = [
        *A,
        DirectionalLight(direction=(-0.8, 0.0, 0.45), color=(1.0, 0.3, 0.3)),
        DirectionalLight(direction=(0.0, 0.8, 0.45), color=(0.3, 0.3, 1.0)),
    ]
    document, images = dome_document(96, lights, radius=30.0, soft_shadows=False)
    level = Quality(scale=0.5, oversample=1.0, edges="blend", name="half")
    apart = dataclasses.replace(level, extra_lights_scale=0.25)

    def frame_of(quality: Quality, **options: Any) -> tuple[np.ndarray, dict[str, float]]:
        with Relighter(gl_frame, document, images, quality=quality) as relighter:
            laps = relighter.relight(**options)
            return np.rint(np.clip(relighter.read(), 0, 1) * 255), laps

    together, laps = frame_of(level)
    split, split_laps = frame_of(apart)
    assert "extra heights" not in laps
    assert {"extra heights", "extra visibility"} <= set(split_laps)
    delta = np.abs(split - together)
    assert delta.mean() <= 0.8 and np.percentile(delta, 99) <= 20.0
    assert "extra heights" not in frame_of(apart, full_passes=True)[1]
    assert "extra heights" not in frame_of(apart, lights=lights[:1])[1]


def test_reshade_with_every_pass_of_the_full_level_gives_its_frame(gl_frame: Frame) -> None:
    """A reduced frame shaded again with the full level's heights, visibility and AO is the
    full level's frame (paint follows the document's own settings at every level); with
    one pass taken it differs from both; a donor under other lights is refused."""
    document, images = dome_document(48, A + B, radius=16.0, soft_shadows=False)
    level = next(q for q in LEVELS if q.scale < 1.0)
    with (
        Relighter(gl_frame, document, images) as full,
        Relighter(gl_frame, document, images, quality=level) as reduced,
    ):
        full.relight(full_passes=True)
        reduced.relight(full_passes=True)
        alone = reduced.read()
        reduced.reshade(full, ["ao"])
        with_ao = reduced.read()
        assert 0.0 < np.abs(with_ao - alone).max() and np.abs(with_ao - full.read()).max() > 0.0
        reduced.reshade(full, ["heights", "vis", "ao"])
        np.testing.assert_allclose(reduced.read(), full.read(), atol=1e-6)
        with pytest.raises(ValueError, match="expected heights, vis or ao"):
            reduced.reshade(full, ["paint"])
        full.relight(A, full_passes=True)
        with pytest.raises(ValueError, match="other lights"):
            reduced.reshade(full, ["ao"])


@pytest.mark.parametrize(
    ("case", "program"),
    [
        ("plain background", "paint_over_packed_plain_matte"),
        ("background image", "paint_over_packed_matte"),
        ("specular", "paint_over_packed_plain"),
        ("specular image", "paint_over_merged"),
        ("three lights", "paint_over_packed_plain_lights"),
        ("three lights, plain background", "paint_over_packed_plain_matte_lights"),
        ("three lights, background image", "paint_over_packed_matte_lights"),
        ("three lights, background image, specular", "paint_over_packed_lights"),
        ("three lights, specular image", "paint_over_merged_lights"),
    ],
)
def test_the_merged_paint_variants_match_the_upsampled_frame(
    gl_frame: Frame, monkeypatch: pytest.MonkeyPatch, case: str, program: str
) -> None:
    """A reduced frame paints from the merged small atlas (a row per light), and from the
    packed surface (8-bit colours, 12-bit normals) where the layer has no specular image;
    with one light over a plain background without fetching it, and without the specular
    term where it is 0. Each matches the frame that upsamples first and paints from the
    canvas-size atlases, within the packing's rounding (1.5/255; the ground layer is packed
    in every case)."""
    document, images = dome_document(64, B, radius=20.0, soft_shadows=False)
    if case.startswith("three lights"):
        lights = [
            *document.lights,
            PointLight(position=(10.0, 50.0, 30.0), color=(0.5, 0.8, 1.0)),
            DirectionalLight(direction=(-0.6, -0.3, 0.74), intensity=0.6),
        ]
        document = document.model_copy(update={"lights": lights})
        case = case.removeprefix("three lights").removeprefix(", ") or "specular"
    rows = np.linspace(0.0, 1.0, 64)
    if "background image" in case:
        images["bg"] = np.stack(np.broadcast_arrays(rows[:, None], rows[None, :], 0.3), -1)
        document = document.model_copy(
            update={"background": document.background.model_copy(update={"image": "bg"})}
        )
    if "specular" in case:
        dome = document.layers[1]
        channels = dict(dome.channels)
        if "specular image" in case:
            images["spec"] = np.broadcast_to(rows[None, :, None], (64, 64, 3)).copy()
            channels["specular"] = "spec"
        dome = dome.model_copy(
            update={
                "channels": channels,
                "material": dome.material.model_copy(update={"specular": 0.8}),
            }
        )
        document = document.model_copy(update={"layers": [document.layers[0], dome]})
    level = Quality(scale=0.5, oversample=1.0, edges="blend", name="half")
    drawn: list[str] = []
    draw = gl_frame.draw
    monkeypatch.setattr(gl_frame, "draw", lambda name, *a: (drawn.append(name), draw(name, *a)))
    with Relighter(gl_frame, document, images, heights="scan", quality=level) as relighter:
        relighter.relight()
        direct = relighter.read()
        assert program in drawn
        relighter.relight(full_passes=True)
        np.testing.assert_allclose(direct, relighter.read(), atol=1.5 / 255)


def test_the_upsample_does_not_leak_across_the_rim(gl_frame: Frame) -> None:
    """At a quarter of the size, the dome's heights next to its rim come from samples inside
    the dome only: never pulled toward the zero of the texels outside it (a plain bilinear
    would be). They extrapolate the nearest inside samples instead, so on the rim they
    overshoot by at most the rim's slope (1 for this dome) times the 4 px between samples."""
    document, images = dome_document(96, B, radius=30.0, soft_shadows=False)
    full = render(gl_frame, document, images, heights="scan", passes=True)
    quarter = Quality(scale=0.25, name="quarter")
    reduced = render(gl_frame, document, images, heights="scan", passes=True, quality=quarter)
    assert full.passes is not None and reduced.passes is not None
    exact, approx = full.passes.heights[0, 1][..., 0], reduced.passes.heights[0, 1][..., 0]
    domain = full.passes.heights[0, 1][..., 3] > 0.5
    rim = domain & ~shrink(domain, 2)
    difference = (approx - exact)[rim]
    assert float(difference.min()) >= -0.5
    assert float(difference.max()) <= 4.0


def test_calibrate_measures_every_level_in_baseline_units(gl_frame: Frame) -> None:
    """The chooser's inputs come from the device itself: B, and each level's frame time in
    units of B; the full level costs more than the quarter one, and choose() follows."""
    document, images = dome_document(96, A, radius=30.0, soft_shadows=False)
    levels = [FULL, LEVELS[-1]]
    baseline, costs = calibrate(gl_frame, document, images, levels, frames=1)
    assert baseline > 0.0
    assert set(costs) == {"full", "quarter"}
    assert costs["full"] > costs["quarter"] > 1.0
    assert choose(1e3, baseline, costs) is FULL
    assert choose(costs["quarter"] * baseline, baseline, costs).name == "quarter"


def test_choose_takes_the_best_level_that_fits() -> None:
    costs = {"full": 400.0, "half": 60.0, "quarter-horizon-ao": 30.0, "quarter": 15.0}
    assert choose(1.0, 0.001, costs) is FULL
    assert choose(0.050, 0.001, costs).name == "quarter-horizon-ao"
    assert choose(0.016, 0.001, costs).name == "quarter"
    # nothing fits: the cheapest
    assert choose(0.001, 0.001, costs).name == "quarter"
    # levels without a cost are skipped
    assert choose(1.0, 0.001, {"half": 60.0}).name == "half"


def test_a_level_replaces_only_horizon_ao_and_caps_directions() -> None:
    document, _ = dome_document(16, A, radius=5.0, ao_directions=16)
    level = Quality(ao="multiscale", ao_directions=4)
    settings = level.apply(document).render
    assert (settings.ao, settings.ao_directions) == ("multiscale", 4)
    divergence = document.model_copy(
        update={"render": document.render.model_copy(update={"ao": "divergence"})}
    )
    assert level.apply(divergence).render.ao == "divergence"
    assert FULL.apply(document) is document


def test_a_level_only_coarsens_the_shadow_step() -> None:
    document, _ = dome_document(16, A, radius=5.0)
    assert document.render.shadow_step_px == 0.5
    assert Quality(shadow_step=1.0).apply(document).render.shadow_step_px == 1.0
    assert Quality(shadow_step=0.25).apply(document) is document


def test_quality_and_choose_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="scale"):
        Quality(scale=0.0)
    with pytest.raises(ValueError, match="oversample"):
        Quality(oversample=8.0)
    with pytest.raises(ValueError, match="ao_samples"):
        Quality(ao_samples=0)
    with pytest.raises(ValueError, match="angular: expected 0.25 to 1"):
        Quality(angular=2.0)
    with pytest.raises(ValueError, match="shadow_step: expected 0.05 to 4 px"):
        Quality(shadow_step=0.0)
    with pytest.raises(ValueError, match=r"extra_lights_scale: expected a fraction in \(0, scale"):
        Quality(scale=0.25, extra_lights_scale=0.5)
    with pytest.raises(ValueError, match="budget_s"):
        choose(0.0, 0.001, {"full": 1.0})
    with pytest.raises(ValueError, match="no cost"):
        choose(1.0, 0.001, {"other": 1.0})
