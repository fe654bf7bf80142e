"""Pages and helpers of the viewer's browser tests: a served demo, a harness page on the
server's origin that runs the JS renderer directly, and a page with one `<mock3d-viewer>`."""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.storage.codecs import decode_png

#: resolves "load" once #viewer has loaded, or the detail of its error event
WAIT_LOAD = """() => new Promise((resolve) => {
  const viewer = document.getElementById('viewer');
  if (viewer.loaded) { resolve('load'); return; }
  viewer.addEventListener('load', () => resolve('load'), { once: true });
  viewer.addEventListener('error', (event) => resolve(JSON.stringify(event.detail)), { once: true });
})"""


def viewer_pixels(page: Any) -> np.ndarray:
    """The visible canvas of the page's #viewer as RGBA bytes."""
    data = page.evaluate(
        "() => document.getElementById('viewer').shadowRoot.querySelector('canvas.frame')"
        ".toDataURL('image/png')"
    )
    return decode_png(base64.b64decode(data.split(",", 1)[1]))


HARNESS = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>harness</title>
<script type="importmap">%(importmap)s</script>
<script type="module">
  import { Frame } from '/static/render/frame.js';
  import { Relighter } from '/static/render/relight.js';
  import { level } from '/static/render/quality.js';
  import { loadSource } from '/static/viewer/loader.js';
  import { shaderPrograms } from '/static/viewer/renderer.js';
  import { probe } from '/static/viewer/probe.js';

  const b64 = (array) => {
    const bytes = new Uint8Array(array.buffer, array.byteOffset, array.byteLength);
    let text = '';
    for (let i = 0; i < bytes.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    }
    return btoa(text);
  };
  // one document on a fresh context at a quality level: the frame and the light-0 heights
  window.harnessRender = async (src, quality, lights, forceHalf) => {
    const { document, images } = await loadSource(src, location.href, () => {});
    const gl = window.document.createElement('canvas').getContext('webgl2');
    const caps = probe(gl, { forceHalf });
    const frame = new Frame(gl, await shaderPrograms(location.href), { targetFormat: caps.targetFormat });
    const relighter = new Relighter(frame, document, images, { quality: level(quality) });
    relighter.relight(lights, { fullPasses: true });
    const rgba = relighter.read(); // straight float64, sent as float32 as the test reads it
    const passes = relighter.passes();
    const error = gl.getError();
    relighter.close();
    frame.drain();
    gl.getExtension('WEBGL_lose_context')?.loseContext();
    return { rows: rgba.rows, cols: rgba.cols, rgba: b64(Float32Array.from(rgba.data)), error,
      format: caps.targetFormat,
      heights: passes.heights[0].map((block) => b64(block.data)),
      visibility: passes.visibility.map((block) => b64(block.data)),
      ao: passes.ao.map((block) => b64(block.data)) };
  };
  window.harnessReady = true;
</script></head><body></body></html>"""

VIEWER = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>viewer</title>
<script type="importmap">%(importmap)s</script>
<script type="module" src="/static/viewer/element.js"></script>
<style>body { margin: 0; } mock3d-viewer { width: %(width)dpx; }</style>
</head><body>
<mock3d-viewer src="%(src)s" alt="the demo" quality="%(quality)s"></mock3d-viewer>
<script type="module">
  const viewer = document.querySelector('mock3d-viewer');
  window.viewerEvents = [];
  for (const name of ['load', 'error', 'render', 'lightchange', 'progress']) {
    viewer.addEventListener(name, (event) => window.viewerEvents.push(
      { name, detail: name === 'render' || name === 'error' ? event.detail : null }));
  }
  window.viewerBlob = async () => {
    const blob = await viewer.toBlob();
    const bytes = new Uint8Array(await blob.arrayBuffer());
    let text = '';
    for (let i = 0; i < bytes.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    }
    return btoa(text);
  };
</script></body></html>"""


def floats(text: str, rows: int, cols: int) -> np.ndarray:
    """Base64 float32 RGBA from a page → (rows, cols, 4)."""
    return np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(rows, cols, 4).copy()


@dataclass
class Served:
    """The test server and its demo document."""

    url: str
    demo: str
    importmap: str

    @property
    def document_url(self) -> str:
        return f"/api/v1/documents/{self.demo}"


class PageProblems:
    """Console errors and page errors of a page (none may occur anywhere)."""

    def __init__(self, page: Any) -> None:
        self.seen: list[str] = []
        page.on("pageerror", lambda error: self.seen.append(f"pageerror: {error}"))
        page.on(
            "console",
            lambda message: (
                self.seen.append(f"console.{message.type}: {message.text}")
                if message.type == "error"
                else None
            ),
        )

    def check(self) -> None:
        assert not self.seen, "\n".join(self.seen)


def open_html(page: Any, base: str, name: str, html: str) -> None:
    """Open ``html`` as ``{base}/{name}``: on the server's origin, answered by the test
    (playwright's routing), so that the page reaches /static and the API as the share page does."""
    page.route(f"{base}/{name}", lambda route: route.fulfill(body=html, content_type="text/html"))
    page.goto(f"{base}/{name}")


def open_harness(page: Any, served: Served) -> PageProblems:
    """The harness page on the server's origin (served by the test itself through routing)."""
    problems = PageProblems(page)
    html = HARNESS % {"importmap": served.importmap}
    open_html(page, served.url, "__harness__", html)
    page.wait_for_function("() => window.harnessReady === true", timeout=60_000)
    return problems


def open_viewer(page: Any, served: Served, *, width: int, quality: str = "auto") -> PageProblems:
    """A page with one viewer of the demo, waited until its 'load' event."""
    problems = PageProblems(page)
    html = VIEWER % {
        "importmap": served.importmap,
        "width": width,
        "src": served.document_url,
        "quality": quality,
    }
    open_html(page, served.url, "__viewer__", html)
    page.wait_for_function(
        "() => (window.viewerEvents || []).some((e) => e.name === 'load' || e.name === 'error')",
        timeout=120_000,
    )
    failed = page.evaluate("() => window.viewerEvents.filter((e) => e.name === 'error')")
    assert not failed, json.dumps(failed)
    return problems
