"""The worker-thread GL renderer: queue bound, failures, fallback to numpy.

Tests that need a real context take ``gl_ctx`` (which skips, with the cause, where no EGL
context can be made; CI installs Mesa so nothing skips there); the renderers make their own
context on their worker thread.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

import server.render.renderer as renderer_module
from server.cli import main
from server.render.backend import render_with
from server.render.context import GLUnavailableError
from server.render.renderer import GLRenderer, RendererBusyError
from server.scene.model import PointLight
from server.scene.render import render_document
from server.storage.bundle import write_bundle
from tests.scene.scenes import dome_document

pytestmark = pytest.mark.gl

DOME = dome_document(32, [PointLight(position=(0.0, 0.0, 30.0))], 10.0)


@pytest.mark.parametrize("heights", ["scan", "walk"])
def test_renderer_renders_on_its_worker_thread(gl_ctx: object, heights: str) -> None:
    """render() returns the frame from the worker, on either height method (scan is the
    default); it matches the numpy reference."""
    with GLRenderer() as renderer:
        assert "llvmpipe" in renderer.info() or renderer.info()
        result = renderer.render(*DOME, heights=heights)
    reference = render_document(*DOME).rgba
    assert result.rgba.shape == (32, 32, 4)
    assert np.abs(result.rgba - reference).max() < 0.01


def test_renderer_refuses_work_beyond_its_queue(gl_ctx: object) -> None:
    """With every slot taken, a new job is refused at once with RendererBusyError."""
    release = threading.Event()
    started = threading.Event()
    with GLRenderer(queue_size=1) as renderer:

        def hold(_frame: object) -> None:
            started.set()
            release.wait(10.0)

        blocker = threading.Thread(target=renderer._submit, args=(hold,))
        blocker.start()
        assert started.wait(10.0)
        with pytest.raises(RendererBusyError, match="queue is full"):
            renderer.render(*DOME)
        release.set()
        blocker.join(10.0)
        assert renderer.render(*DOME).rgba.shape == (32, 32, 4)


def test_renderer_after_close_is_refused() -> None:
    """A closed renderer refuses new work instead of hanging."""
    renderer = GLRenderer()
    renderer.close()
    with pytest.raises(RendererBusyError, match="shut down"):
        renderer.render(*DOME)


def test_queue_size_must_be_positive() -> None:
    """queue_size below 1 is refused, naming it."""
    with pytest.raises(ValueError, match="queue_size"):
        GLRenderer(queue_size=0)


def _dome_bundle(folder: Path) -> Path:
    """DOME as an 8-bit .mock3d file in ``folder``."""
    bundle = folder / "dome.mock3d"
    document, images = DOME
    write_bundle(
        bundle, document, {k: np.rint(v * 255).astype(np.uint8) for k, v in images.items()}
    )
    return bundle


def _no_egl() -> None:
    raise GLUnavailableError("libEGL not found (simulated)")


def test_no_egl_is_an_error_for_gl_and_a_fallback_for_auto(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without EGL: backend gl raises the cause; auto renders with numpy and says why."""
    monkeypatch.setattr(renderer_module, "create_context", _no_egl)
    with pytest.raises(GLUnavailableError, match="simulated"):
        render_with(*DOME, backend="gl")
    rendered = render_with(*DOME, backend="auto")
    assert rendered.backend == "numpy"
    assert rendered.warning is not None and "simulated" in rendered.warning
    np.testing.assert_array_equal(rendered.rgba, render_document(*DOME).rgba)


def test_cli_render_falls_back_with_one_warning_line(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """mock3d render (auto) without EGL: one warning line on stderr, a numpy render, exit 0."""
    bundle = _dome_bundle(tmp_path)
    monkeypatch.setattr(renderer_module, "create_context", _no_egl)
    assert main(["render", str(bundle), "--out", str(tmp_path / "a.png")]) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        "mock3d: warning: GL renderer not used (libEGL not found (simulated)); rendered with numpy"
    ]
    assert "numpy render" in captured.out
    assert main(["render", str(bundle), "--backend", "gl", "--out", str(tmp_path / "b.png")]) == 2
    assert capsys.readouterr().err.startswith("mock3d: error: --backend gl: libEGL not found")


def test_cli_render_with_gl(
    gl_ctx: object, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """mock3d render --backend gl writes the GL render and says so."""
    bundle = _dome_bundle(tmp_path)
    assert main(["render", str(bundle), "--backend", "gl", "--out", str(tmp_path / "a.png")]) == 0
    assert "gl render" in capsys.readouterr().out


def test_renderer_renders_a_sharp_thumbnail_of_another_size(gl_ctx: object) -> None:
    """size = (w, h) renders the same scene on a canvas of that size (not a resampled picture)."""
    with GLRenderer() as renderer:
        big = renderer.render(*DOME, size=(64, 64)).rgba
    small = render_document(*DOME).rgba
    assert big.shape == (64, 64, 4)
    assert np.abs(big.reshape(32, 2, 32, 2, 4).mean(axis=(1, 3)) - small).mean() < 0.02


def test_cli_render_width(
    gl_ctx: object, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """mock3d render --width 48 writes a 48×48 picture of a 32×32 document; --width 0 is refused."""
    from server.storage.codecs import read_image_file

    bundle = _dome_bundle(tmp_path)
    assert main(["render", str(bundle), "--width", "48", "--out", str(tmp_path / "a.png")]) == 0
    assert read_image_file(tmp_path / "a.png").shape == (48, 48, 4)
    assert "48×48" in capsys.readouterr().out
    assert main(["render", str(bundle), "--width", "0", "--out", str(tmp_path / "b.png")]) == 2
    assert "--width" in capsys.readouterr().err
