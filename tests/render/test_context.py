"""Context creation failures become GLUnavailableError with the cause (no GPU needed)."""

from __future__ import annotations

import ctypes.util

import pytest

from server.render import context
from server.render.context import GLUnavailableError, create_context


def test_create_context_names_a_missing_libegl(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without libEGL the error says so, before glcontext is asked to load nothing."""
    real = ctypes.util.find_library
    monkeypatch.setattr(ctypes.util, "find_library", lambda n: None if n == "EGL" else real(n))
    with pytest.raises(GLUnavailableError, match="libEGL not found; install libegl1"):
        create_context()


def test_create_context_wraps_egl_failures(monkeypatch: pytest.MonkeyPatch) -> None:
    """An EGL failure inside moderngl/glcontext is reported with its message."""

    def fail(**settings: object) -> None:
        raise Exception("requested device index 0, but found 0 devices")  # noqa: TRY002

    monkeypatch.setattr(ctypes.util, "find_library", lambda n: f"lib{n}.so.1")
    monkeypatch.setattr(context.moderngl, "create_standalone_context", fail)
    with pytest.raises(GLUnavailableError, match="no EGL OpenGL 3.3 context: requested device"):
        create_context()
