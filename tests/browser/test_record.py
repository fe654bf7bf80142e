"""RecordingFrame: plans made without a GL context (server/render/record.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.browser import CHAIN, record_baseline, renderer_word
from server.render.frame import Frame
from server.render.glsl import ShaderSourceError
from server.render.record import RecordingError, RecordingFrame
from server.render.shaders import program_source


def _plan(recording: RecordingFrame, tmp_path: Path) -> Any:
    return json.loads(recording.write_plan(tmp_path).read_text(encoding="utf-8"))


def test_record_baseline_segments(tmp_path: Path) -> None:
    """The baseline chain becomes a warm-up segment and five timed segments of CHAIN copies."""
    recording = RecordingFrame()
    record_baseline(recording, 8)
    plan = _plan(recording, tmp_path)
    names = [s["name"] for s in plan["segments"]]
    assert names == ["baseline-warmup"] + ["baseline"] * 5
    ops = [op["op"] for op in plan["segments"][1]["ops"]]
    assert ops == ["draw"] * CHAIN + ["finish"]
    assert [op["op"] for op in plan["segments"][-1]["ops"]][-1] == "release"


def test_record_programs_are_webgl2(tmp_path: Path) -> None:
    """A plan carries the assembled webgl2 sources and the registry's uniforms of what it draws."""
    recording = RecordingFrame()
    record_baseline(recording, 4)
    programs = _plan(recording, tmp_path)["programs"]
    assert list(programs) == ["copy"]
    assert programs["copy"]["fragment"] == program_source("copy", "fragment", "webgl2").text
    assert programs["copy"]["vertex"].startswith("#version 300 es\n")
    assert programs["copy"]["uniforms"] == {"u_source": {"type": "sampler2D", "array": None}}


def test_record_upload_file(tmp_path: Path) -> None:
    """An upload is a raw little-endian float32 RGBA file beside the plan, rows as in the array."""
    recording = RecordingFrame()
    image = np.arange(2 * 3 * 4, dtype=np.float64).reshape(2, 3, 4)
    texture = recording.upload(image)
    assert texture.size == (3, 2)
    plan = _plan(recording, tmp_path)
    (op,) = plan["segments"][0]["ops"]
    assert plan["segments"][0]["name"] == "main"
    assert op["size"] == [3, 2] and plan["textures"][str(texture.id)]["origin"] == "upload"
    data = np.fromfile(tmp_path / op["data"], dtype="<f4").reshape(2, 3, 4)
    np.testing.assert_array_equal(data, image)


def test_record_same_upload_one_file(tmp_path: Path) -> None:
    """Uploads of equal arrays (a warm-up and a timed frame) share one file."""
    recording = RecordingFrame()
    recording.upload(np.ones((2, 2, 4)))
    recording.upload(np.ones((2, 2, 4)))
    _plan(recording, tmp_path)
    assert len(list(tmp_path.glob("upload-*.f32"))) == 1


def test_record_uniforms_filtered_and_plain(tmp_path: Path) -> None:
    """Uniforms the registry does not list are dropped; values become JSON numbers and lists."""
    recording = RecordingFrame()
    textures, fbo = recording.target(4, 4)
    source = recording.upload(np.zeros((4, 4, 4)))
    uniforms = {"u_offset": (np.int64(1), 2), "u_unknown": 3.0}
    recording.draw("place", fbo, (0, 0, 4, 4), uniforms, {"u_source": source})
    draw = _plan(recording, tmp_path)["segments"][0]["ops"][2]
    assert draw["uniforms"] == {"u_offset": [1, 2]}
    assert draw["samplers"] == [["u_source", source.id]]
    assert draw["fbo"] == fbo.id and textures[0].id != fbo.id


def test_record_read_returns_zeros() -> None:
    """read_target records a read and hands back zeros of the target's shape."""
    recording = RecordingFrame()
    _, fbo = recording.target(5, 3, attachments=2)
    out = recording.read_target(fbo, 1)
    assert out.shape == (3, 5, 4) and out.dtype == np.float32 and not out.any()
    assert recording.reads[0].kind == "target" and recording.reads[0].keep


def test_record_unknown_program() -> None:
    """Drawing a program the registry lacks names it."""
    recording = RecordingFrame()
    _, fbo = recording.target(4, 4)
    with pytest.raises(ShaderSourceError, match="'nonexistent'"):
        recording.draw("nonexistent", fbo, (0, 0, 4, 4), {}, {})


def test_record_use_after_release() -> None:
    """A target part stays usable until every part is back; then it is an error to use it."""
    recording = RecordingFrame()
    textures, fbo = recording.target(4, 4)
    _, other = recording.target(4, 4)
    recording.release(fbo)
    recording.draw("copy", other, (0, 0, 4, 4), {}, {"u_source": textures[0]})
    recording.release(textures[0], textures[0])  # twice: harmless, as in Frame
    with pytest.raises(RecordingError, match="after it was released"):
        recording.draw("copy", other, (0, 0, 4, 4), {}, {"u_source": textures[0]})


def test_record_released_upload() -> None:
    """An upload used after release is an error."""
    recording = RecordingFrame()
    _, fbo = recording.target(4, 4)
    source = recording.upload(np.zeros((4, 4, 4)))
    recording.release(source)
    with pytest.raises(RecordingError, match="after it was released"):
        recording.draw("copy", fbo, (0, 0, 4, 4), {}, {"u_source": source})


def test_record_non_finite_uniform() -> None:
    """A uniform JSON cannot carry (inf) is refused, naming the program and uniform."""
    recording = RecordingFrame()
    _, fbo = recording.target(4, 4)
    with pytest.raises(RecordingError, match="'prepare' uniform u_z.*not finite"):
        recording.draw("prepare", fbo, (0, 0, 4, 4), {"u_z": float("inf")}, {})


# Frame methods built only from the others (so a recording records them through those)
DERIVED = {"mip_atlas", "mip_atlas_of", "render", "baseline_s", "copy_chain"}


def test_record_overrides_every_gl_method() -> None:
    """Every Frame method that touches GL itself is recorded (a new one must be added here)."""
    own = {
        name
        for name, value in vars(Frame).items()
        if callable(value) or isinstance(value, property)
        if not name.startswith("_")
    }
    assert own - DERIVED - set(vars(RecordingFrame)) == set()


def test_record_gl_state_named() -> None:
    """Reaching Frame's GL state on a recording says what to do, not just 'no attribute'."""
    with pytest.raises(AttributeError, match="record.py must record that method"):
        RecordingFrame().ctx  # noqa: B018


def test_renderer_word() -> None:
    """The benchmark's one-word renderer names."""
    angle = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero) (0x0000C0DE)), SwiftShader driver)"
    assert renderer_word(angle) == "SwiftShader"
    assert (
        renderer_word("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0)")
        == "NVIDIA"
    )
    assert renderer_word("") == "unknown"
