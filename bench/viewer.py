"""The viewer itself in the page (not a plan replay): bench/run.py's ``viewer`` and
``viewer-rt`` rows.

The case's document is imported into a `mock3d serve` app run in this process on 127.0.0.1
(static files, shaders, the bundle), and one ``<mock3d-viewer quality=LEVEL>`` of the
canvas's size (device pixel ratio 1) shows it in headless Chromium. Per level: the light is
moved ``frames`` times through ``viewer.lights`` and each frame's ``render`` event gives its
time T (the passes issued, the one wait for the GPU, and the hand-over to the viewer's
canvas) and its JS time (T less the time spent waiting in ``finish`` and less the
hand-over); B is taken on the shared context as the replay takes it: five chains of 16
copies before the frames, one after each frame and five after, the median per copy. Also:
the JS time of the same level's frames on a 64 px viewer (``js_64px``: the page's own work
with the GPU's next to nothing; at 1024² a software GPU's threads share the cores with the
page), and the time from the element's start to its ``load`` event (download, decode,
shader compiles, the first frame).
"""

from __future__ import annotations

import io
import json
import statistics
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import uvicorn

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.model import Light
from server.storage.bundle import write_bundle

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>viewer bench</title>
<script type="importmap">%(importmap)s</script>
<style>body { margin: 0; } mock3d-viewer { width: %(width)dpx; }</style>
<script>window.started = performance.now();</script>
<script type="module" src="/static/viewer/element.js"></script>
</head><body>
<mock3d-viewer src="%(src)s" quality="%(quality)s"></mock3d-viewer>
<script type="module">
  const viewer = document.querySelector('mock3d-viewer');
  viewer.addEventListener('load', () => { window.loadedAt = performance.now(); }, { once: true });
  window.benchLevel = async (level, frames, lights, size) => {
    const { sharedRenderer } = await import('/static/viewer/renderer.js');
    const frame = (await sharedRenderer(location.href)).frame;
    // B as the replay takes it (bench/browser.py record_baseline, times_ms): chains of 16
    // copies ending in a finish, 5 before and 5 after the frames, the median per copy
    const chains = (count = 5) => {
      const pair = [frame.target(size, size), frame.target(size, size)];
      try {
        frame.copyChain(pair, 16); // warm-up (as baseline-warmup)
        return Array.from({ length: count }, () => {
          const start = performance.now();
          frame.copyChain(pair, 16);
          return (performance.now() - start) / 1000 / 16;
        });
      } finally {
        frame.release(...pair.flatMap(([textures, fbo]) => [...textures, fbo]));
      }
    };
    viewer.quality = level;
    await viewer.renderFull();
    const baselines = chains();
    const times = [], js = [], show = [];
    for (let step = 0; step < frames; step += 1) {
      const drawn = new Promise((resolve) =>
        viewer.addEventListener('render', (event) => resolve(event.detail), { once: true }));
      viewer.lights = lights[step];
      const detail = await drawn;
      baselines.push(...chains(1)); // between the frames too: the host's load drifts
      times.push(detail.ms);
      js.push(detail.jsMs);
      show.push(detail.showMs);
    }
    baselines.push(...chains());
    // the JS time of the same level's frames where the GPU's work is negligible (a 64 px
    // viewer): at 1024² a software GPU's threads share this machine's two cores with the
    // page, and the page's own time per frame grows with the frame
    viewer.style.width = '64px';
    await new Promise((resolve) => setTimeout(resolve, 100)); // the ResizeObserver's turn
    await viewer.renderFull();
    const idle = [];
    for (let step = 0; step < 4 * frames; step += 1) {
      const drawn = new Promise((resolve) =>
        viewer.addEventListener('render', (event) => resolve(event.detail), { once: true }));
      viewer.lights = lights[step %% frames];
      idle.push((await drawn).jsMs);
    }
    return { times, js, show, baselines, idle };
  };
</script></body></html>"""


@contextmanager
def served(data_dir: Path) -> Iterator[str]:
    """The app on a loopback port, in a thread of this process; its base URL."""
    settings = Settings(data_dir=data_dir, demo=False, render_backend="numpy")
    config = uvicorn.Config(create_app(settings), host="127.0.0.1", port=0, log_level="warning")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.time() + 60
    while not server.started:
        if time.time() > deadline or not thread.is_alive():
            raise RuntimeError("the bench's server did not start")
        time.sleep(0.05)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(30)


def _answer(html: str) -> Any:
    """A playwright route handler answering ``html``."""
    return lambda route, _request=None: route.fulfill(body=html, content_type="text/html")


def _codes(image: np.ndarray) -> np.ndarray:
    if image.dtype.kind == "f":
        return np.rint(np.clip(image, 0.0, 1.0) * 65535.0).astype(np.uint16)
    return image


def viewer_rows(
    chromium: Any,
    case: tuple[Any, dict[str, Any], int, str],
    levels: list[str],
    lights: list[list[Light]],
) -> list[dict[str, Any]]:
    """One row per level: T, B and ρ of the viewer, its JS time and load → first frame."""
    import httpx2

    document, images, size, light = case
    rows = []
    with (
        tempfile.TemporaryDirectory(prefix="mock3d-viewer-bench-") as temp,
        served(Path(temp) / "data") as url,
    ):
        bundle = io.BytesIO()
        # a bundle holds PNGs: float images (bench/run.py's scenes) as 16-bit codes
        write_bundle(bundle, document, {key: _codes(image) for key, image in images.items()})
        answer = httpx2.post(
            f"{url}/api/v1/documents/import",
            files={"file": ("bench.mock3d", bundle.getvalue())},
            timeout=120,
        )
        answer.raise_for_status()
        ident = answer.json()["id"]
        importmap = httpx2.get(f"{url}/static/importmap.json", timeout=30).text
        plain = [[json.loads(item.model_dump_json()) for item in step] for step in lights]
        for level in levels:
            page = chromium.new_page((size + 16, size + 16))
            try:
                html = PAGE % {
                    "importmap": importmap,
                    "width": size,
                    "src": f"/api/v1/documents/{ident}",
                    "quality": level,
                }
                page.route(f"{url}/__bench__", _answer(html))
                page.goto(f"{url}/__bench__")
                page.wait_for_function("() => window.loadedAt", timeout=1_800_000, polling=200)
                load_ms = page.evaluate("() => window.loadedAt - window.started")
                got = page.evaluate(
                    "([l, n, lights, size]) => window.benchLevel(l, n, lights, size)",
                    [level, len(plain), plain, size],
                )
            finally:
                page.close()
            b = statistics.median(got["baselines"])  # s (Frame.baselineS)
            t = statistics.median(got["times"]) / 1000
            rows.append(
                {
                    "image": None,
                    "backend": f"viewer-{level}",
                    "size": size,
                    "light": light,
                    "B_ms": 1000 * b,
                    "T_ms": 1000 * t,
                    "rho": t / b,
                    "passes": {
                        "js": round(statistics.median(got["js"]), 2),
                        "show": round(statistics.median(got["show"]), 2),
                        "js_64px": round(statistics.median(got["idle"]), 2),
                        "load_to_first_frame": round(load_ms),
                    },
                    "err": None,
                }
            )
    return rows
