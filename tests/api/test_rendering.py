"""RenderService: the GL worker first, numpy when EGL is missing (said once), bounded."""

from __future__ import annotations

import logging
import types

import numpy as np
import pytest

from server.api.admission import RenderQueue
from server.api.rendering import RenderService
from server.render.context import GLUnavailableError
from server.render.renderer import RendererBusyError
from server.scene.demo import build_demo


class _FakeGL:
    def __init__(self, error: Exception) -> None:
        self.error, self.calls = error, 0

    def render(self, *args: object, **kwargs: object) -> object:
        self.calls += 1
        raise self.error

    def close(self) -> None:
        pass


def _service(error: Exception, backend: str = "auto") -> tuple[RenderService, _FakeGL]:
    service = RenderService(backend, RenderQueue(1, 0), cache_bytes=0)  # type: ignore[arg-type]
    service.close()
    fake = _FakeGL(error)
    service._gl = fake  # type: ignore[assignment]
    return service, fake


def test_auto_falls_back_to_numpy_once(caplog):
    """Without EGL, auto renders with numpy, logs one warning, and stops trying GL."""
    service, fake = _service(GLUnavailableError("no EGL here"))
    document, images = build_demo(32)
    document = document.model_copy(
        update={"render": document.render.model_copy(update={"ao": "off"})}
    )
    with caplog.at_level(logging.WARNING, logger="mock3d.render"):
        for width in (8, 9):
            png = service.render_png(("d", 1, width), document, images, None, (width, width))
            assert png.startswith(b"\x89PNG")
    assert fake.calls == 1 and service.last_backend == "numpy"
    assert [r.message for r in caplog.records].count(caplog.records[0].message) == 1


def test_gl_busy_is_renderer_busy():
    """A full GL queue surfaces as RendererBusyError (the API's 503), never a numpy render."""
    service, _ = _service(RendererBusyError("full"))
    document, images = build_demo(32)
    with pytest.raises(RendererBusyError):
        service.render_png(("d", 1), document, images, None, (8, 8))


def test_gl_backend_does_not_fall_back():
    """Under backend='gl' a missing EGL is an error, not a numpy render."""
    service, _ = _service(GLUnavailableError("no EGL"), backend="gl")
    document, images = build_demo(32)
    with pytest.raises(GLUnavailableError):
        service.render_png(("d", 1), document, images, None, (8, 8))


def test_gl_worker_state_follows_the_renders():
    """The GL worker is 'not started' until a render tries it, then 'unavailable' with the
    reason once EGL is found missing; a numpy-only service says 'off'."""
    service, _ = _service(GLUnavailableError("no EGL here"))
    assert service.gl_worker() == ("not started", None)
    document, images = build_demo(32)
    service.render_png(("d", 1), document, images, None, (8, 8))
    assert service.gl_worker() == ("unavailable", "no EGL here")
    numpy_only = RenderService("numpy", RenderQueue(1, 0), cache_bytes=0)
    assert numpy_only.gl_worker() == ("off", None)


class _WorkingGL(_FakeGL):
    def render(self, *args: object, **kwargs: object) -> object:
        self.calls += 1
        return types.SimpleNamespace(rgba=np.zeros((8, 8, 4)))


def test_gl_worker_is_ready_after_a_gl_render():
    """Once a GL render succeeded, its context exists: 'ready'."""
    service, _ = _service(GLUnavailableError("unused"))
    service._gl = _WorkingGL(GLUnavailableError("unused"))  # type: ignore[assignment]
    document, images = build_demo(32)
    service.render_png(("d", 1), document, images, None, (8, 8))
    assert service.gl_worker() == ("ready", None) and service.last_backend == "gl"
