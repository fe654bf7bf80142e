"""Plans replayed in headless Chromium (bench/browser.py, bench/browser/replay.js)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.browser import Chromium, ReplayError, record_baseline, renderer_word
from server.render.frame import Frame
from server.render.record import RecordingFrame
from server.render.relight import render
from server.scene.compose import unpremultiply
from server.scene.fields import ring_shape
from server.scene.model import Canvas, DirectionalLight, Document, Layer

pytestmark = pytest.mark.browser


def _document() -> tuple[Document, dict[str, np.ndarray]]:
    document = Document(
        id="ring",
        canvas=Canvas(width=48, height=40),
        lights=[DirectionalLight(direction=(0.6, 0.4, 0.5))],
        layers=[Layer(id="ring", channels={"shape": "ring"})],
    )
    return document, {"ring": ring_shape(40, 48, 6.0, 16.0, twist=0.2)}


def _edited(path: Path, edit: str, value: str) -> Path:
    """The plan at ``path`` with one thing changed: the copy shader, or the first program drawn."""
    plan = json.loads(path.read_text(encoding="utf-8"))
    if edit == "fragment":
        plan["programs"]["copy"]["fragment"] = value
    else:
        next(op for s in plan["segments"] for op in s["ops"] if op["op"] == "draw")["program"] = (
            value
        )
    path.write_text(json.dumps(plan), encoding="utf-8")
    return path


@pytest.mark.gl
def test_replay_frame_matches_moderngl(chromium: Chromium, gl_frame: Frame, tmp_path: Path) -> None:
    """A recorded Frame.render replayed in Chromium gives moderngl's image within 2/255 mean."""
    document, images = _document()
    expected = render(gl_frame, document, images)
    recording = RecordingFrame(max_texture=gl_frame.max_texture)
    recording.mark("frame")
    render(recording, document, images)
    result = chromium.replay(recording.write_plan(tmp_path), check=True)
    print(f"WebGL renderer: {result.renderer}")  # noqa: T201 - shown with -s and in CI logs
    got = unpremultiply(result.image("frame").astype(np.float64))
    ours = np.rint(np.clip(got, 0.0, 1.0) * 255.0)
    theirs = np.rint(np.clip(expected.rgba, 0.0, 1.0) * 255.0)
    assert got.shape == expected.rgba.shape
    assert np.abs(ours - theirs).mean() <= 2.0
    assert theirs.std() > 10.0  # a lit ring over the background, not a blank image


def test_replay_baseline_times(chromium: Chromium, tmp_path: Path) -> None:
    """The baseline chain replays: three timed 'baseline' segments with positive times."""
    recording = RecordingFrame()
    record_baseline(recording, 32, repeats=3)
    result = chromium.replay(recording.write_plan(tmp_path))
    assert [s.name for s in result.segments].count("baseline") == 3
    assert result.times_ms()["baseline"] > 0.0
    assert renderer_word(result.renderer) == "SwiftShader"


def test_replay_pixel_conventions(chromium: Chromium, tmp_path: Path) -> None:
    """Row 0 stays row 0 through upload, copy and read_target; present + read_presented too."""
    image = np.zeros((2, 3, 4), dtype=np.float32)
    image[0, 0] = (1.0, 0.0, 0.0, 1.0)  # the only red pixel: row 0, column 0
    image[1, 2] = (0.0, 0.25, 0.5, 0.75)
    recording = RecordingFrame()
    source = recording.upload(image)
    _, copied = recording.target(3, 2)
    _, presented = recording.target(3, 2)
    recording.draw("copy", copied, (0, 0, 3, 2), {}, {"u_source": source})
    recording.draw("present", presented, (0, 0, 3, 2), {}, {"u_source": source})
    recording.read_target(copied)
    recording.read_presented(presented)
    result = chromium.replay(recording.write_plan(tmp_path))
    np.testing.assert_array_equal(result.images[0], image)
    np.testing.assert_array_equal(result.images[1], image)


def test_replay_compile_error_names_program(chromium: Chromium, tmp_path: Path) -> None:
    """A shader that fails to compile is reported with its program, stage and the log."""
    recording = RecordingFrame()
    record_baseline(recording, 4, repeats=1)
    broken = "#version 300 es\nprecision highp float;\nout vec4 o_color;\nvoid main() { o_color = nope; }\n"
    plan = _edited(recording.write_plan(tmp_path), "fragment", broken)
    with pytest.raises(ReplayError, match="program 'copy': fragment shader") as caught:
        chromium.replay(plan)
    assert caught.value.program == "copy" and caught.value.stage == "fragment"
    assert "nope" in caught.value.log


def test_replay_unknown_program(chromium: Chromium, tmp_path: Path) -> None:
    """A draw of a program the plan does not carry is reported naming it."""
    recording = RecordingFrame()
    record_baseline(recording, 4, repeats=1)
    plan = _edited(recording.write_plan(tmp_path), "program", "nonexistent")
    with pytest.raises(ReplayError, match="program 'nonexistent' is not in the plan"):
        chromium.replay(plan)
