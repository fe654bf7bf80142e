"""GL fixtures: one headless context for the session, and error checks around every GL test."""

from __future__ import annotations

import os
from collections.abc import Iterator

import moderngl
import pytest

from server.render.context import GLUnavailableError, create_context
from server.render.frame import Frame


@pytest.fixture(scope="session")
def gl_ctx() -> Iterator[moderngl.Context]:
    """The session's EGL context; the test skips with the cause where none can be made."""
    try:
        ctx = create_context()
    except GLUnavailableError as error:
        if os.environ.get("CI"):
            # CI installs Mesa (scripts/system-deps.sh): a missing context there is a failure
            pytest.fail(f"no headless OpenGL in CI: {error}")
        pytest.skip(f"no headless OpenGL here: {error}")
    # release each GL object as soon as Python drops it, so tests do not leak into each other
    ctx.gc_mode = "auto"
    yield ctx
    ctx.release()


@pytest.fixture(autouse=True)
def _gl_clean(request: pytest.FixtureRequest) -> Iterator[None]:
    """A test that uses gl_ctx starts and ends with no GL error and default capabilities."""
    if "gl_ctx" not in request.fixturenames:
        yield
        return
    ctx: moderngl.Context = request.getfixturevalue("gl_ctx")
    assert ctx.error == "GL_NO_ERROR", "a GL error was left over before this test"
    yield
    error = ctx.error
    ctx.enable_only(moderngl.NOTHING)
    assert error == "GL_NO_ERROR", "this test left a GL error"


@pytest.fixture(scope="session")
def gl_frame(gl_ctx: moderngl.Context) -> Frame:
    """The GLSL pipeline's programs, compiled once on the session context."""
    return Frame(gl_ctx)
