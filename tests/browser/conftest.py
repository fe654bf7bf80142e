"""Fixtures of the browser tests: the `browser` marker, and a GL frame to compare against."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import NoReturn

import pytest

from bench.browser import Chromium, chromium_problem
from server.render.context import GLUnavailableError, create_context
from server.render.frame import Frame


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "browser: needs headless Chromium (Debian's chromium) driven by playwright"
    )


def _missing(what: str, problem: str) -> NoReturn:
    if os.environ.get("CI"):
        # CI installs both (scripts/system-deps.sh, the dev extras): missing there is a failure
        pytest.fail(f"no {what} in CI: {problem}")
    pytest.skip(f"no {what} here: {problem}")


@pytest.fixture(autouse=True)
def _needs_chromium(request: pytest.FixtureRequest) -> None:
    """A test marked `browser` skips with the cause where Chromium cannot run (fails in CI)."""
    if request.node.get_closest_marker("browser") is not None:
        problem = chromium_problem()
        if problem is not None:
            _missing("headless Chromium", problem)


@pytest.fixture(scope="session")
def chromium() -> Iterator[Chromium]:
    """One headless Chromium for the session's replays (each replay gets a fresh page)."""
    problem = chromium_problem()
    if problem is not None:
        _missing("headless Chromium", problem)
    with Chromium() as browser:
        yield browser


@pytest.fixture(scope="module")
def gl_frame() -> Iterator[Frame]:
    """A Frame on its own EGL context, made and released within one module: moderngl does
    not switch contexts, so this one must be gone before tests/render makes its own."""
    try:
        ctx = create_context()
    except GLUnavailableError as error:
        _missing("headless OpenGL", str(error))
    # no gc_mode "auto": objects collected after ctx.release() would delete the GL names
    # they had in whichever context is current by then (tests/render's)
    yield Frame(ctx)
    ctx.release()
