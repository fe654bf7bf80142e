"""Benchmarks of the renderers, with baselines measured in the same run (DESIGN.md §9).

    python bench/run.py [--sizes 256 512] [--backends gl gl-scan numpy-scan numpy]
                        [--lights inside outside directional] [--scene relight|demo]
                        [--json OUT.json]

    python bench/run.py --backends gl browser   # also headless Chromium (SwiftShader)

Scenes: ``relight`` is a full relight frame of one non-conservative layer under one light,
shadows and AO on (the figure of the "real time" issue); ``demo`` is the demo document.
Per back end, size and light it prints the baseline pass B (one dependent full-canvas
texel copy of that back end: a ping-pong chain of copy passes ending in a finish on GL, a
bilinear copy in numpy), the frame time T, ρ = T/B, the passes' times, and ``err``, the
mean absolute difference in 8-bit units against the numpy reference (``numpy``: the exact
per-pixel walk) of the same frame. Never a test: the numbers belong to the machine.

``browser`` / ``browser-scan`` record the frames of the ``gl`` / ``gl-scan`` rows (a warm-up
and a timed render) and the baseline chain in one plan (server/render/record.py) and replay
it in headless Chromium (bench/browser.py), timed in the page; ``err`` is that of the image
the page read back.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from server.render.context import create_context, renderer_string
from server.render.frame import Frame
from server.render.record import RecordingFrame
from server.scene.compose import unpremultiply
from server.scene.demo import build_demo
from server.scene.fields import constant_shape, ring_shape
from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Light,
    PointLight,
)
from server.scene.render import render_document
from server.scene.sampling import bilinear

CHAIN = 16
BROWSER_METHODS = {"browser": "walk", "browser-scan": "scan"}
BACKENDS = ["gl", "gl-scan", "numpy-scan", "numpy", *BROWSER_METHODS]


def relight_scene(size: int, light: str) -> tuple[Document, dict[str, np.ndarray]]:
    """One layer (a twisted ring over a flat ground inside the same shape map) and one light."""
    ring = ring_shape(size, size, 0.18 * size, 0.45 * size, twist=0.25)
    ground = constant_shape(size, size, (0.0, 0.0), thickness=0.0)
    shape = np.where(ring[..., 3:4] >= 0.5, ring, ground)
    shape[..., 3] = 1.0  # the ring is drawn onto the ground: the whole image is the domain
    lights: dict[str, Light] = {
        "inside": PointLight(position=(0.42 * size, 0.38 * size, 0.5 * size)),
        "outside": PointLight(position=(-0.4 * size, 0.3 * size, 0.6 * size)),
        "directional": DirectionalLight(direction=(0.7, 0.35, 0.6)),
    }
    document = Document(
        id="relight",
        canvas=Canvas(width=size, height=size),
        lights=[lights[light]],
        layers=[Layer(id="shape", channels={"shape": "shape"})],
    )
    return document, {"shape": shape}


def _best_of(runs: int, work: Callable[[], object]) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def numpy_baseline_s(size: int) -> float:
    """One full-canvas bilinear copy in numpy, from a dependent chain of copies."""
    image = np.random.default_rng(0).random((size, size, 4))
    x, y = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)

    def chain() -> None:
        out = image
        for _ in range(CHAIN):
            out = bilinear(out, x, y)

    return _best_of(3, chain) / CHAIN


def gl_baseline_s(frame: Frame, size: int) -> float:
    """One full-screen texel-copy pass: a ping-pong chain of copies ending in a finish."""
    textures_a, fbo_a = frame.target(size, size)
    textures_b, fbo_b = frame.target(size, size)

    def chain() -> None:
        source, target = textures_a[0], fbo_b
        for k in range(CHAIN):
            frame.draw("copy", target, (0, 0, size, size), {}, {"u_source": source})
            source, target = (textures_b[0], fbo_a) if k % 2 == 0 else (textures_a[0], fbo_b)
        frame.finish()

    chain()  # warm up
    seconds = _best_of(3, chain) / CHAIN
    frame.release(fbo_a, fbo_b, *textures_a, *textures_b)
    return seconds


def _error(rgba: np.ndarray, reference: np.ndarray) -> float:
    ours = np.rint(np.clip(rgba, 0.0, 1.0) * 255.0)
    theirs = np.rint(np.clip(reference, 0.0, 1.0) * 255.0)
    return float(np.abs(ours - theirs).mean())


def _row(
    backend: str,
    size: int,
    light: str,
    b: float,
    t: float,
    passes: dict[str, float],
    err: float | None,
) -> dict[str, Any]:
    return {
        "backend": backend,
        "size": size,
        "light": light,
        "B_ms": 1000 * b,
        "T_ms": 1000 * t,
        "rho": t / b,
        "passes": {k: round(1000 * v, 1) for k, v in passes.items()},
        "err": err,
    }


def _laps(finishes_ms: list[float], names: list[str]) -> dict[str, float]:
    """Each pass's seconds from the page's finish times (one finish per lap of the frame's
    clock, in order); nothing where they do not pair up."""
    if len(finishes_ms) != len(names):
        return {}
    edges = [0.0, *finishes_ms]
    return {name: (edges[k + 1] - edges[k]) / 1000 for k, name in enumerate(names)}


def browser_rows(
    chromium: Any,
    frame: Frame,
    case: tuple[Document, dict[str, np.ndarray], int, str],
    kinds: list[str],
    reference: np.ndarray,
) -> list[dict[str, Any]]:
    """The rows of ``kinds`` (browser, browser-scan) for one ``(document, images, size,
    light)``: the gl rows' frames (a warm-up and a timed render) and the baseline chain,
    recorded in one plan (``frame`` answers the frame's mid-frame read) and replayed in
    ``chromium`` (a bench/browser.py ``Chromium``)."""
    from browser import record_baseline, renderer_word  # bench/browser.py, beside this file

    document, images, size, light = case
    recording = RecordingFrame(live=frame)
    record_baseline(recording, size, chain=CHAIN)
    laps = {}
    for kind in kinds:
        method = BROWSER_METHODS[kind]
        recording.mark(f"warmup-{method}")
        recording.render(document, images, heights=method)
        recording.mark(f"frame-{method}")
        laps[kind] = list(recording.render(document, images, heights=method).timings_s)
    with tempfile.TemporaryDirectory(prefix="mock3d-plan-") as temp:
        result = chromium.replay(recording.write_plan(Path(temp)), timeout_s=600.0)
    b = result.times_ms()["baseline"] / 1000 / CHAIN
    rows = []
    for kind in kinds:
        segment = f"frame-{BROWSER_METHODS[kind]}"
        timed = [s for s in result.segments if s.name == segment][-1]
        rgba = unpremultiply(result.image(segment).astype(np.float64))
        name = f"browser-{BROWSER_METHODS[kind]}-{renderer_word(result.renderer)}"
        passes = _laps(timed.finishes_ms, laps[kind])
        rows.append(_row(name, size, light, b, timed.ms / 1000, passes, _error(rgba, reference)))
    return rows


def bench_case(
    scene: str,
    size: int,
    light: str,
    backends: list[str],
    frame: Frame | None,
    chromium: Any = None,
) -> list[dict[str, Any]]:
    """The rows of one scene, size and light; the exact reference is rendered once for err."""
    document, images = build_demo(size) if scene == "demo" else relight_scene(size, light)
    start = time.perf_counter()
    reference = render_document(document, images)
    reference_s = time.perf_counter() - start
    rows: list[dict[str, Any]] = []
    b_numpy = numpy_baseline_s(size) if any(b.startswith("numpy") for b in backends) else 1.0
    if "numpy" in backends:
        rows.append(_row("numpy-walk", size, light, b_numpy, reference_s, reference.timings_s, 0.0))
    if "numpy-scan" in backends:
        start = time.perf_counter()
        scanned = render_document(document, images, method="scan")
        t = time.perf_counter() - start
        rows.append(
            _row(
                "numpy-scan",
                size,
                light,
                b_numpy,
                t,
                scanned.timings_s,
                _error(scanned.rgba, reference.rgba),
            )
        )
    gl_kinds = [b for b in backends if b.startswith("gl")]
    if gl_kinds and frame is not None:
        b = gl_baseline_s(frame, size)
        for kind in gl_kinds:
            method = "scan" if kind == "gl-scan" else "walk"
            frame.render(document, images, heights=method)  # warm up (first use of programs)
            start = time.perf_counter()
            result = frame.render(document, images, heights=method)
            t = time.perf_counter() - start
            name = f"gl-{method}-" + frame.ctx.info["GL_RENDERER"].split(" ")[0]
            err = _error(result.rgba, reference.rgba)
            rows.append(_row(name, size, light, b, t, result.timings_s, err))
    browser_kinds = [b for b in backends if b in BROWSER_METHODS]
    if browser_kinds and frame is not None and chromium is not None:
        case = (document, images, size, light)
        rows += browser_rows(chromium, frame, case, browser_kinds, reference.rgba)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--scene", choices=["relight", "demo"], default="relight")
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    parser.add_argument(
        "--lights",
        nargs="+",
        default=["inside", "outside", "directional"],
        choices=["inside", "outside", "directional"],
    )
    parser.add_argument(
        "--backends",
        nargs="+",
        default=["gl", "gl-scan", "numpy-scan", "numpy"],
        choices=BACKENDS,
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    browsers = any(b in BROWSER_METHODS for b in args.backends)
    # the browser rows record the GL frame: their plan needs a live frame (record.py)
    needs_gl = browsers or any(b.startswith("gl") for b in args.backends)
    frame = Frame(create_context()) if needs_gl else None
    if frame is not None:
        print(f"GL: {renderer_string(frame.ctx)}")
    lights = ["demo"] if args.scene == "demo" else args.lights
    with ExitStack() as stack:
        chromium = None
        if browsers:
            from browser import Chromium  # bench/browser.py, beside this file

            chromium = stack.enter_context(Chromium())
        rows = [
            row
            for size in args.sizes
            for light in lights
            for row in bench_case(args.scene, size, light, args.backends, frame, chromium)
        ]
    print(
        f"{'backend':24} {'size':>5} {'light':12} {'B ms':>8} {'T ms':>10} {'rho':>8} "
        f"{'err':>6}  passes (ms)"
    )
    for row in rows:
        passes = " ".join(f"{k}={v:.0f}" for k, v in row["passes"].items())
        print(
            f"{row['backend']:24} {row['size']:>5} {row['light']:12} {row['B_ms']:8.2f} "
            f"{row['T_ms']:10.0f} {row['rho']:8.0f} {row['err']:6.3f}  {passes}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
