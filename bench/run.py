"""Benchmarks of the renderers, with baselines measured in the same run (DESIGN.md §9).

    python bench/run.py [--json OUT.json] [--sizes 512 1024] [--lights inside outside
                        directional] [--backends numpy numpy-scan gl gl-scan gl-rt browser
                        browser-scan browser-rt] [--frames 30] [--reference numpy|gl-walk]
                        [--scene relight|demo]

Scenes: ``relight`` is a full relight frame of one non-conservative layer (a twisted ring
drawn onto flat ground) under one light, shadows and AO on (the figure of the "real time"
issue); ``demo`` is the demo document. Back ends: ``numpy`` (the exact per-pixel walk, the
reference) and ``numpy-scan``; on moderngl (llvmpipe here) ``gl`` (the renderer issue's
per-pixel walk), ``gl-scan`` (scans along rays at full quality) and ``gl-rt`` (one row per
real-time quality level of server/render/quality.py); ``browser*``: the same GL work
recorded (server/render/record.py) and replayed in headless Chromium (SwiftShader WebGL2,
bench/browser.py), timed in the page; ``viewer`` and ``viewer-rt``: the viewer itself, a
``<mock3d-viewer>`` at each level in the page (bench/viewer.py; ``passes`` shows its JS
time per frame and the time from its start to its first frame).

Per row: the baseline pass B of that back end (one dependent full-canvas texel copy: a
ping-pong chain of copies ending in a finish on GL and in the page, a bilinear copy in
numpy; on GL measured before the frames and after each, the median, per configuration; in the
browser before the frames, after each configuration's and at the end, the median of all (in
the viewer's page also after each frame): the machine's speed drifts over a run, and B must
be taken over the same moments as the frames), the frame
time T (GL and browser: a document set up once, then the median of ``--frames`` relight
frames with the light moving every frame, one frame for the walk, three for full-quality
scans; numpy: one render), ρ = T/B, the last frame's passes and ``err``, the
mean absolute 8-bit difference of the frame at the document's light against the reference.
Never a test: the numbers belong to the machine.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from server.render.context import create_context, renderer_string
from server.render.frame import Frame
from server.render.quality import FULL, LEVELS, Quality
from server.render.record import RecordingFrame
from server.render.relight import Relighter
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
BACKENDS = [
    "numpy",
    "numpy-scan",
    "gl",
    "gl-scan",
    "gl-rt",
    "browser",
    "browser-scan",
    "browser-rt",
    "viewer",
    "viewer-rt",
]
Case = tuple[Document, dict[str, np.ndarray], int, str]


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
    image: np.ndarray | None = None,
) -> dict[str, Any]:
    """One table row (``image``: the frame, for a later err; not printed or saved)."""
    return {
        "image": image,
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


@dataclass(frozen=True)
class Config:
    """One row's renderer: heights method, quality level, timed frames."""

    label: str
    method: str
    quality: Quality
    frames: int


def configs(kind: str, frames: int) -> list[Config]:
    """The rows of a GL or browser back end: ``walk`` (the renderer issue's per-pixel walk,
    one frame: it takes seconds), ``scan`` (the default fast path at full quality) or ``rt``
    (each real-time quality level, ``frames`` frames)."""
    if kind.endswith("rt"):
        return [Config(level.name, "scan", level, frames) for level in LEVELS if level.scale < 1]
    if kind.endswith("scan"):
        return [Config("scan", "scan", FULL, max(1, min(frames, 3)))]
    return [Config("walk", "walk", FULL, 1)]


def moved(lights: list[Light], step: int) -> list[Light]:
    """The lights of frame ``step`` of a moving-light run: point lights slide by (0.7, 0.4)
    px per frame, directional ones turn by 0.5° about the vertical."""
    out: list[Light] = []
    for light in lights:
        if isinstance(light, PointLight):
            x, y, z = light.position
            out.append(light.model_copy(update={"position": (x + 0.7 * step, y + 0.4 * step, z)}))
        else:
            dx, dy, dz = light.direction
            angle = math.radians(0.5 * step)
            c, s = math.cos(angle), math.sin(angle)
            out.append(
                light.model_copy(update={"direction": (c * dx - s * dy, s * dx + c * dy, dz)})
            )
    return out


def chosen_configs(kinds: list[str], frames: int, only: set[str] | None) -> list[Config]:
    """The configs of ``kinds`` (those labelled in ``only``, if given)."""
    return [c for kind in kinds for c in configs(kind, frames) if only is None or c.label in only]


def gl_rows(
    frame: Frame,
    case: Case,
    kinds: list[str],
    frames: int,
    reference: np.ndarray | None,
    only: set[str] | None = None,
) -> list[dict[str, Any]]:
    """Per config (those labelled in ``only``, if given): set the document up, one frame at
    the document's light (its image gives ``err``), then ``frames`` frames with the light
    moving; T is their median."""
    document, images, size, light = case
    word = renderer_string(frame.ctx).split(" ")[0]
    measured = []
    for config in chosen_configs(kinds, frames, only):
        quality, method = config.quality, config.method
        with Relighter(frame, document, images, heights=method, quality=quality) as relighter:
            relighter.relight()
            rgba = relighter.read()
            times, laps = [], {}
            # B between the frames too, and the median of both: the host's speed drifts
            # over seconds, and a B taken at another moment than the frames skews rho
            baselines = [frame.baseline_s(size, size, chain=CHAIN)]
            for step in range(1, config.frames + 1):
                start = time.perf_counter()
                laps = relighter.relight(moved(list(document.lights), step))
                times.append(time.perf_counter() - start)
                baselines.append(frame.baseline_s(size, size, chain=CHAIN))
        err = None if reference is None else _error(rgba, reference)
        name = f"gl-{config.label}-{word}"
        b = statistics.median(baselines)
        measured.append((name, b, statistics.median(times), laps, err, rgba))
    return [
        _row(name, size, light, b, t, laps, err, rgba) for name, b, t, laps, err, rgba in measured
    ]


def browser_rows(
    chromium: Any,
    frame: Frame,
    case: Case,
    kinds: list[str],
    frames: int,
    reference: np.ndarray | None,
    only: set[str] | None = None,
) -> list[dict[str, Any]]:
    """The rows of ``gl_rows`` (``only`` as there) recorded in one plan with the baseline
    chain (planned for ``frame``'s texture limit) and replayed in ``chromium`` (a
    bench/browser.py ``Chromium``), timed in the page."""
    from browser import record_baseline, renderer_word  # bench/browser.py, beside this file

    document, images, size, light = case
    recording = RecordingFrame(max_texture=frame.max_texture)
    record_baseline(recording, size, chain=CHAIN)
    chosen = chosen_configs(kinds, frames, only)
    laps: dict[str, list[str]] = {}
    for config in chosen:
        recording.mark(f"setup-{config.label}")
        quality, method = config.quality, config.method
        with Relighter(recording, document, images, heights=method, quality=quality) as relighter:
            recording.mark(f"first-{config.label}")
            relighter.relight()
            relighter.read()
            for step in range(1, config.frames + 1):
                recording.mark(f"frame-{config.label}")
                laps[config.label] = list(relighter.relight(moved(list(document.lights), step)))
        # B between the configurations too, and after the frames (B is the median of all:
        # the host's load drifts, and the viewer's page takes B between its frames)
        record_baseline(recording, size, chain=CHAIN, repeats=2)
    record_baseline(recording, size, chain=CHAIN)
    with tempfile.TemporaryDirectory(prefix="mock3d-plan-") as temp:
        result = chromium.replay(recording.write_plan(Path(temp)), timeout_s=1800.0)
    b = result.times_ms()["baseline"] / 1000 / CHAIN
    word = renderer_word(result.renderer)
    rows = []
    for config in chosen:
        segment = f"frame-{config.label}"
        timed = [s for s in result.segments if s.name == segment]
        rgba = unpremultiply(result.image(f"first-{config.label}").astype(np.float64))
        passes = _laps(timed[-1].finishes_ms, laps[config.label])
        t = statistics.median(s.ms for s in timed) / 1000
        err = None if reference is None else _error(rgba, reference)
        rows.append(_row(f"browser-{config.label}-{word}", size, light, b, t, passes, err, rgba))
    return rows


def bench_case(
    scene: str,
    size: int,
    light: str,
    backends: list[str],
    frame: Frame | None,
    chromium: Any = None,
    *,
    frames: int = 30,
    reference_kind: str = "numpy",
) -> list[dict[str, Any]]:
    """The rows of one scene, size and light. ``err`` is against the numpy walk (the exact
    reference) or, with ``reference_kind="gl-walk"``, against the GL walk (the renderer
    issue's per-pixel walk, itself within 0.01/255 of numpy on the renderer's tests)."""
    document, images = build_demo(size) if scene == "demo" else relight_scene(size, light)
    case = (document, images, size, light)
    rows: list[dict[str, Any]] = []
    reference = None
    if reference_kind == "numpy" or "numpy" in backends:
        start = time.perf_counter()
        exact = render_document(document, images)
        reference = exact.rgba
        if "numpy" in backends:
            b = numpy_baseline_s(size)
            t = time.perf_counter() - start
            rows.append(_row("numpy-walk", size, light, b, t, exact.timings_s, 0.0, reference))
    if "numpy-scan" in backends:
        start = time.perf_counter()
        scanned = render_document(document, images, method="scan")
        t = time.perf_counter() - start
        err = None if reference is None else _error(scanned.rgba, reference)
        rows.append(
            _row("numpy-scan", size, light, numpy_baseline_s(size), t, scanned.timings_s, err)
        )
    gl_kinds = [b for b in backends if b.startswith("gl")]
    if reference_kind == "gl-walk" and frame is not None:
        gl_kinds = ["gl", *[k for k in gl_kinds if k != "gl"]]
    if gl_kinds and frame is not None:
        gl = gl_rows(frame, case, gl_kinds, frames, reference)
        if reference is None:
            reference = gl[0]["image"]
            for row in gl:
                row["err"] = _error(row["image"], reference)
        rows += gl
    browser_kinds = [b for b in backends if b.startswith("browser")]
    if browser_kinds and frame is not None and chromium is not None:
        rows += browser_rows(chromium, frame, case, browser_kinds, frames, reference)
    if chromium is not None and any(b.startswith("viewer") for b in backends):
        from viewer import viewer_rows  # bench/viewer.py, beside this file

        for kind, names in (("viewer", ["full"]), ("viewer-rt", [q.name for q in LEVELS[1:]])):
            if kind in backends:
                count = max(1, min(frames, 3)) if kind == "viewer" else frames
                steps = [moved(list(document.lights), step) for step in range(1, count + 1)]
                rows += viewer_rows(chromium, case, names, steps)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--scene", choices=["relight", "demo"], default="relight")
    parser.add_argument("--sizes", type=int, nargs="+", default=[512, 1024])
    parser.add_argument(
        "--lights",
        nargs="+",
        default=["inside", "outside", "directional"],
        choices=["inside", "outside", "directional"],
    )
    parser.add_argument("--backends", nargs="+", default=BACKENDS, choices=BACKENDS)
    parser.add_argument("--frames", type=int, default=30, help="moving-light frames per rt row")
    # none: no err column (the reference's own frame costs minutes at 1024²)
    parser.add_argument("--reference", choices=["numpy", "gl-walk", "none"], default="numpy")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    browsers = any(b.startswith(("browser", "viewer")) for b in args.backends)
    # the browser rows record the GL frame: their plan needs a live frame (record.py)
    needs_gl = (
        browsers or args.reference == "gl-walk" or any(b.startswith("gl") for b in args.backends)
    )
    frame = Frame(create_context()) if needs_gl else None
    if frame is not None:
        print(f"GL: {renderer_string(frame.ctx)}")
    lights = ["demo"] if args.scene == "demo" else args.lights
    rows: list[dict[str, Any]] = []
    with ExitStack() as stack:
        chromium = None
        if browsers:
            from browser import Chromium  # bench/browser.py, beside this file

            chromium = stack.enter_context(Chromium())
        for size in args.sizes:
            for light in lights:
                case = bench_case(
                    args.scene,
                    size,
                    light,
                    args.backends,
                    frame,
                    chromium,
                    frames=args.frames,
                    reference_kind=args.reference,
                )
                _print(case, header=not rows)
                rows += case
    print(f"\nerr against the {args.reference} reference")
    _print(rows, header=True)
    if args.json:
        records = [{k: v for k, v in row.items() if k != "image"} for row in rows]
        args.json.write_text(json.dumps(records, indent=2) + "\n", encoding="utf-8")


def _print(rows: list[dict[str, Any]], *, header: bool) -> None:
    if header:
        print(
            f"{'backend':40} {'size':>5} {'light':12} {'B ms':>8} {'T ms':>10} {'rho':>8} "
            f"{'err':>6}  passes (ms)"
        )
    for row in rows:
        passes = " ".join(
            f"{k}={v:.2f}" if v < 10 else f"{k}={v:.0f}" for k, v in row["passes"].items()
        )
        err = "-" if row["err"] is None else f"{row['err']:.3f}"
        print(
            f"{row['backend']:40} {row['size']:>5} {row['light']:12} {row['B_ms']:8.2f} "
            f"{row['T_ms']:10.0f} {row['rho']:8.0f} {err:>6}  {passes}",
            flush=True,
        )


if __name__ == "__main__":
    main()
