"""Replay recorded plans in headless Chromium (SwiftShader WebGL2), timed in the page.

    python bench/browser.py    # smoke run: a small frame and the copy baseline, replayed

A plan (server/render/record.py) is served with the page ``bench/browser/`` from
127.0.0.1 (an ephemeral port, stdlib ``http.server`` in a thread); Debian's chromium, driven
by playwright with a fresh profile and no network but that server, replays it
(``replay.js``) and reports each segment's time (``performance.now()``, ended by a 1-pixel
``readPixels``) and the pixels of every read the plan keeps.
"""

from __future__ import annotations

import base64
import functools
import http.server
import json
import os
import re
import statistics
import tempfile
import threading
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from server.render.frame import Frame
from server.render.glsl import ShaderSourceError, format_compile_error
from server.render.relight import render
from server.render.shaders import program_source

CHROMIUM = "/usr/bin/chromium"
PAGE = Path(__file__).resolve().parent / "browser"
ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
]
CHAIN = 16  # copies per baseline chain, as in bench/run.py
_STAGES: tuple[Any, ...] = ("vertex", "fragment")


class BrowserUnavailableError(RuntimeError):
    """Chromium or playwright is missing here; the message says which and how to install."""


class ReplayError(RuntimeError):
    """The page could not replay the plan: a shader that fails to compile (``program``,
    ``stage`` and the compiler's ``log`` set), an unknown program, a GL error, a timeout."""

    def __init__(
        self, message: str, *, program: str | None = None, stage: str | None = None, log: str = ""
    ) -> None:
        super().__init__(message)
        self.program = program
        self.stage = stage
        self.log = log


@dataclass(frozen=True)
class SegmentTime:
    """One replayed segment: its time, and when each ``finish`` in it completed (ms)."""

    name: str
    ms: float
    finishes_ms: list[float]


@dataclass(frozen=True)
class Replay:
    """What a replay gives back.

    Attributes
    ----------
    renderer : str
        ``UNMASKED_RENDERER_WEBGL`` (``RENDERER`` where that is hidden).
    segments : list of SegmentTime
        In plan order; a name appears once per time it was recorded.
    images : dict of int to ndarray of shape (rows, cols, 4), float32
        Each kept read by its id, as the `Frame` method would have returned it
        (``read_presented``: row 0 = top; ``read_target``: texel row i = scene row i).
    last_reads : dict of str to int
        The last kept read of the last segment of each name.
    """

    renderer: str
    webgl_renderer: str
    segments: list[SegmentTime]
    images: dict[int, np.ndarray]
    last_reads: dict[str, int]

    def times_ms(self) -> dict[str, float]:
        """The median time of each segment name (over its repeats)."""
        names = dict.fromkeys(s.name for s in self.segments)
        return {n: statistics.median(s.ms for s in self.segments if s.name == n) for n in names}

    def image(self, segment: str) -> np.ndarray:
        """The last image read in the last segment called ``segment``."""
        if segment not in self.last_reads:
            raise KeyError(f"segment {segment!r} read nothing back")
        return self.images[self.last_reads[segment]]


def chromium_problem() -> str | None:
    """Why the browser replay cannot run here (None where it can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is missing (pip install -e '.[dev]')"
    if not os.access(CHROMIUM, os.X_OK):
        return f"{CHROMIUM} is missing (Debian package chromium: scripts/system-deps.sh)"
    return None


def renderer_word(renderer: str) -> str:
    """A one-word name of a WebGL renderer: ``SwiftShader``, ``llvmpipe``, or its first word
    inside ``ANGLE (vendor, …)``."""
    known = re.search(r"SwiftShader|llvmpipe|lavapipe", renderer)
    if known:
        return known.group()
    inner = re.search(r"ANGLE \([^,]*,\s*([A-Za-z0-9]+)", renderer)
    words = re.findall(r"[A-Za-z0-9]+", renderer)
    return inner.group(1) if inner else (words[0] if words else "unknown")


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 (the stdlib's name)
        pass


@contextmanager
def _serve(site: Path) -> Iterator[str]:
    """Serve ``site`` on 127.0.0.1 (an ephemeral port) from a thread; yields the base URL."""
    handler = functools.partial(_Quiet, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, name="plan-server", daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def _reads(plan: dict[str, Any]) -> tuple[dict[int, dict[str, Any]], dict[str, int]]:
    """Every kept read op by id, and the last kept read of each segment name."""
    kept, last = {}, {}
    for segment in plan["segments"]:
        for op in segment["ops"]:
            if op["op"] == "read" and op.get("keep", True):
                kept[op["read"]] = op
                last[segment["name"]] = op["read"]
    return kept, last


def _error(plan: dict[str, Any], error: dict[str, Any]) -> ReplayError:
    """The page's error; a compile log of a registry program gets file:line locations."""
    message, program = error["message"], error.get("program")
    stage: Any = error.get("stage")  # "vertex", "fragment", "link" or absent
    log = error.get("log") or ""
    if isinstance(program, str) and program in plan["programs"] and stage in _STAGES and log:
        try:
            assembled = program_source(program, stage, "webgl2")
        except ShaderSourceError:
            assembled = None
        if assembled is not None and assembled.text == plan["programs"][program][stage]:
            message = format_compile_error(log, assembled, stage, program)
    return ReplayError(message, program=program, stage=stage, log=log)


class Chromium:
    """Headless Chromium and a plan server on 127.0.0.1, for one or more replays; each
    replay gets a fresh page (a fresh WebGL context). Use as a context manager.

    Raises
    ------
    BrowserUnavailableError
        Chromium or playwright is missing (on entering).
    """

    def __init__(self) -> None:
        self._stack = ExitStack()
        self._site = Path()
        self._base = ""
        self._plans = 0
        self._context: Any = None
        self._playwright: Any = None
        self._isolated: Any = None

    def __enter__(self) -> Chromium:
        if problem := chromium_problem():
            raise BrowserUnavailableError(problem)
        from playwright.sync_api import sync_playwright

        with ExitStack() as stack:
            temp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="mock3d-browser-")))
            self._site = temp / "site"
            self._site.mkdir()
            (self._site / "page").symlink_to(PAGE, target_is_directory=True)
            # the replay imports the viewer's GL helpers (web/render/gl.js)
            (self._site / "web").symlink_to(PAGE.parents[1] / "web", target_is_directory=True)
            self._base = stack.enter_context(_serve(self._site))
            playwright = stack.enter_context(sync_playwright())
            self._playwright = playwright
            self._context = playwright.chromium.launch_persistent_context(
                str(temp / "profile"), executable_path=CHROMIUM, headless=True, args=ARGS
            )
            stack.callback(self._context.close)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def new_page(self, viewport: tuple[int, int] | None = None) -> Any:
        """A fresh page (and so a fresh WebGL context) of this browser, its viewport
        ``(width, height)`` CSS px if given; close it after use."""
        page = self._context.new_page()
        if viewport is not None:
            page.set_viewport_size({"width": viewport[0], "height": viewport[1]})
        return page

    def isolated_page(self, viewport: tuple[int, int] | None = None) -> Any:
        """A page in a browser context of its own (its own storage: no localStorage or
        IndexedDB shared with new_page's), as a visitor on another machine sees the site;
        close its context (``page.context.close()``) after use."""
        if self._isolated is None:
            self._isolated = self._playwright.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=ARGS
            )
            self._stack.callback(self._isolated.close)
        size = {"width": viewport[0], "height": viewport[1]} if viewport else None
        return self._isolated.new_context(viewport=size).new_page()

    def replay(self, plan_path: Path, *, timeout_s: float = 120.0, check: bool = False) -> Replay:
        """Replay ``plan_path`` (a ``plan.json`` with its upload files beside it).

        ``check`` makes the page call ``getError`` after every op (slower; names a failing op).

        Raises
        ------
        ReplayError
            The page failed (compile or link log, unknown program, GL error) or timed out.
        """
        from playwright.sync_api import Error as PlaywrightError

        plan = json.loads(plan_path.read_text(encoding="utf-8"))
        kept, last = _reads(plan)
        self._plans += 1
        folder = f"plan-{self._plans}"
        (self._site / folder).symlink_to(plan_path.resolve().parent, target_is_directory=True)
        page = self._context.new_page()
        try:
            problems: list[str] = []
            page.on("pageerror", lambda error: problems.append(str(error)))
            query = f"plan=/{folder}/{plan_path.name}" + ("&check=1" if check else "")
            page.goto(f"{self._base}/page/index.html?{query}")
            try:
                page.wait_for_function(
                    "() => window.replayDone === true", timeout=1000 * timeout_s, polling=100
                )
            except PlaywrightError as error:
                said = "; ".join(problems) or page.inner_text("#status")
                raise ReplayError(f"no result in {timeout_s:g} s ({said}): {error}") from None
            result = page.evaluate("() => window.replayResult")
            if not result["ok"]:
                raise _error(plan, result["error"])
            raw = {i: page.evaluate("id => window.replayRead(id)", i) for i in kept}
        finally:
            page.close()
        images = {i: _image(raw[i], kept[i]) for i in kept}
        segments = [
            SegmentTime(s["name"], s["ms"], list(s["finishes"])) for s in result["segments"]
        ]
        renderer = result["unmaskedRenderer"] or result["renderer"]
        return Replay(renderer, result["renderer"], segments, images, last)


def replay(plan_path: Path, *, timeout_s: float = 120.0, check: bool = False) -> Replay:
    """Replay one plan in a Chromium of its own (see `Chromium.replay`)."""
    with Chromium() as chromium:
        return chromium.replay(plan_path, timeout_s=timeout_s, check=check)


def _image(text: str, op: dict[str, Any]) -> np.ndarray:
    cols, rows = op["size"]
    texels = np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(rows, cols, 4)
    # readPixels returns rows from row 0 up, as moderngl's read does; read_presented flips
    return np.ascontiguousarray(texels[::-1] if op["kind"] == "presented" else texels)


def record_baseline(frame: Frame, size: int, *, chain: int = CHAIN, repeats: int = 5) -> None:
    """Record the baseline of ``Frame.baseline_s`` on a recording ``frame``: a
    ping-pong chain of ``chain`` copies ending in a finish, as segment ``baseline-warmup``
    (which also makes the two targets) and then ``repeats`` segments ``baseline``."""
    frame.mark("baseline-warmup")
    pair = [frame.target(size, size) for _ in range(2)]
    for k in range(1 + repeats):
        if k:
            frame.mark("baseline")
        frame.copy_chain(pair, chain)
    frame.release(*(part for textures, fbo in pair for part in (*textures, fbo)))


def main() -> None:
    """Smoke run: record a 48×40 frame and a baseline chain, replay them, compare."""
    import time

    from server.render.context import create_context, renderer_string
    from server.render.record import RecordingFrame
    from server.scene.fields import ring_shape
    from server.scene.model import Canvas, DirectionalLight, Document, Layer

    document = Document(
        id="smoke",
        canvas=Canvas(width=48, height=40),
        lights=[DirectionalLight(direction=(0.6, 0.4, 0.5))],
        layers=[Layer(id="ring", channels={"shape": "ring"})],
    )
    images = {"ring": ring_shape(40, 48, 6.0, 16.0, twist=0.2)}
    frame = Frame(create_context())
    render(frame, document, images)  # warm up
    start = time.perf_counter()
    expected = render(frame, document, images)
    gl_ms = 1000 * (time.perf_counter() - start)
    recording = RecordingFrame(max_texture=frame.max_texture)
    record_baseline(recording, 48)
    for name in ("warmup", "frame"):
        recording.mark(name)
        render(recording, document, images)
    with tempfile.TemporaryDirectory() as temp:
        result = replay(recording.write_plan(Path(temp)))
    from server.scene.compose import unpremultiply

    got = unpremultiply(result.image("frame").astype(np.float64))
    diff = np.abs(np.rint(np.clip(got, 0, 1) * 255) - np.rint(np.clip(expected.rgba, 0, 1) * 255))
    times = result.times_ms()
    print(f"WebGL: {result.renderer} ({renderer_word(result.renderer)})")
    print(f"GL:    {renderer_string(frame.ctx)}")
    print(f"frame 48×40: browser {times['frame']:.1f} ms, moderngl {gl_ms:.1f} ms")
    print(f"copy 48×48: browser {times['baseline'] / CHAIN:.3f} ms per pass")
    print(f"mean |browser - moderngl| = {diff.mean():.3f} (8-bit), max {diff.max():.0f}")


if __name__ == "__main__":
    main()
