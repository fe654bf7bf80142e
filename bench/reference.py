"""Benchmark: the numpy reference renderer on the demo document.

    python bench/reference.py [--sizes 128 256] [--json OUT.json]

Prints, per canvas size, the baseline pass B (one dependent full-canvas bilinear texel
copy in numpy, the analogue of DESIGN §9's texel-copy pass), the full render time T,
ρ = T/B, and the time of each pass. B and T are measured in the same process and run.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from server.scene.demo import build_demo
from server.scene.render import render_document
from server.scene.sampling import bilinear


def _best_of(runs: int, work: Callable[[], object]) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def baseline_s(size: int, chain: int = 8) -> float:
    """One full-canvas bilinear copy, measured as a dependent chain of ``chain`` copies."""
    image = np.random.default_rng(0).random((size, size, 4))
    x, y = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)

    def copies() -> np.ndarray:
        out = image
        for _ in range(chain):
            out = bilinear(out, x, y)
        return out

    return _best_of(3, copies) / chain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = []
    for size in args.sizes:
        document, images = build_demo(size)
        b = baseline_s(size)
        start = time.perf_counter()
        result = render_document(document, images)
        t = time.perf_counter() - start
        rows.append(
            {
                "backend": "numpy-reference",
                "size": size,
                "layers": len(document.layers),
                "lights": len(document.lights),
                "B_ms": 1000 * b,
                "T_ms": 1000 * t,
                "rho": t / b,
                "passes_ms": {k: 1000 * v for k, v in result.timings_s.items()},
            }
        )
    header = f"{'backend':16} {'size':>5} {'B ms':>8} {'T ms':>10} {'rho':>9}  passes (ms)"
    print(header)
    for row in rows:
        passes = " ".join(f"{k}={v:.0f}" for k, v in row["passes_ms"].items())
        print(
            f"{row['backend']:16} {row['size']:>5} {row['B_ms']:8.2f} {row['T_ms']:10.0f} "
            f"{row['rho']:9.0f}  {passes}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
