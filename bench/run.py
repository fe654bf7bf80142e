"""Benchmarks of the renderers on the demo document, with baselines from the same run.

    python bench/run.py [--sizes 128 512] [--backends gl numpy] [--json OUT.json]

Per back end and canvas size it prints the baseline pass B (a dependent full-canvas texel
copy: a ping-pong chain of copy passes ending in a finish on GL, a bilinear copy in
numpy), the full frame time T, ρ = T/B (DESIGN §9), the passes' times, and the error of the
frame against the numpy reference at the same size (mean absolute difference, 8-bit units).
Never a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from server.render.context import create_context, renderer_string
from server.render.frame import Frame
from server.scene.demo import build_demo
from server.scene.render import render_document
from server.scene.sampling import bilinear

CHAIN = 16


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
    """One full-canvas texel-copy pass: a ping-pong chain of copies ending in a finish."""
    textures_a, fbo_a = frame.target(size, size)
    textures_b, fbo_b = frame.target(size, size)

    def chain() -> None:
        source, target = textures_a[0], fbo_b
        for k in range(CHAIN):
            frame.draw("copy", target, (0, 0, size, size), {}, {"u_source": source})
            source, target = (textures_b[0], fbo_a) if k % 2 == 0 else (textures_a[0], fbo_b)
        frame.ctx.finish()

    chain()  # warm up
    seconds = _best_of(3, chain) / CHAIN
    frame.release(fbo_a, fbo_b, *textures_a, *textures_b)
    return seconds


def _error(rgba: np.ndarray, reference: np.ndarray) -> float:
    ours = np.rint(np.clip(rgba, 0.0, 1.0) * 255.0)
    theirs = np.rint(np.clip(reference, 0.0, 1.0) * 255.0)
    return float(np.abs(ours - theirs).mean())


def _row(
    backend: str, size: int, b: float, t: float, passes: dict[str, float], err: float
) -> dict[str, Any]:
    return {
        "backend": backend,
        "size": size,
        "light": "demo (point inside + directional)",
        "B_ms": 1000 * b,
        "T_ms": 1000 * t,
        "rho": t / b,
        "passes": {k: round(1000 * v, 1) for k, v in passes.items()},
        "err": err,
    }


def bench_size(size: int, backends: list[str], frame: Frame | None) -> list[dict[str, Any]]:
    """The rows for one canvas size; the numpy reference is always rendered (for ``err``)."""
    document, images = build_demo(size)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    reference = render_document(document, images)
    numpy_s = time.perf_counter() - start
    if "numpy" in backends:
        b = numpy_baseline_s(size)
        rows.append(_row("numpy-reference", size, b, numpy_s, reference.timings_s, 0.0))
    if "gl" in backends and frame is not None:
        frame.render(document, images)  # warm up (first use of each program)
        b = gl_baseline_s(frame, size)
        start = time.perf_counter()
        result = frame.render(document, images)
        t = time.perf_counter() - start
        name = "gl-" + frame.ctx.info["GL_RENDERER"].split(" ")[0]
        rows.append(_row(name, size, b, t, result.timings_s, _error(result.rgba, reference.rgba)))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 512])
    parser.add_argument("--backends", nargs="+", default=["gl", "numpy"], choices=["gl", "numpy"])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    frame = Frame(create_context()) if "gl" in args.backends else None
    if frame is not None:
        print(f"GL: {renderer_string(frame.ctx)}")
    rows = [row for size in args.sizes for row in bench_size(size, args.backends, frame)]
    print(f"{'backend':18} {'size':>5} {'B ms':>8} {'T ms':>10} {'rho':>8} {'err':>6}  passes (ms)")
    for row in rows:
        passes = " ".join(f"{k}={v:.0f}" for k, v in row["passes"].items())
        print(
            f"{row['backend']:18} {row['size']:>5} {row['B_ms']:8.2f} {row['T_ms']:10.0f} "
            f"{row['rho']:8.0f} {row['err']:6.3f}  {passes}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
