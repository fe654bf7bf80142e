"""The share page and the offline HTML in Chromium: they relight, make no stray request and
log no error; screenshots of the share page at desktop and phone sizes go to artifacts/."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx2
import numpy as np
import pytest

from bench.browser import Chromium
from tests.api.live import LiveServer
from tests.browser.viewer_pages import WAIT_LOAD, PageProblems, open_html, viewer_pixels

pytestmark = [pytest.mark.browser, pytest.mark.gl]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "browser"


@pytest.fixture(scope="module")
def share(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, str]]:
    """A served 64² demo (the pages' behaviour, not the renderer's accuracy, is tested here)."""
    data = tmp_path_factory.mktemp("pages") / "data"
    env = {"MOCK3D_RENDER_BACKEND": "gl", "MOCK3D_DEMO_SIZE": "64", "MOCK3D_MAX_RENDER_PX": "256"}
    with LiveServer(data, demo=True, env=env) as server:
        demo = json.loads((data / "demo.json").read_text(encoding="utf-8"))["id"]
        yield server.url, demo


def _move_and_settle(page: Any, fraction: float) -> None:
    box = page.locator("#viewer").bounding_box()
    page.mouse.move(box["x"] + fraction * box["width"], box["y"] + 0.5 * box["height"], steps=3)
    page.evaluate("() => document.getElementById('viewer').renderFull()")


@pytest.mark.parametrize("size", [(1280, 800), (390, 844)], ids=["desktop", "phone"])
def test_share_page_relights_and_keeps_the_lights_in_its_url(
    chromium: Chromium, share: tuple[str, str], size: tuple[int, int]
) -> None:
    """/d/{id} relights under the pointer, shows where the light is, puts it in the URL's
    fragment, and a copied link reopens with that lighting; screenshots kept as artifacts."""
    url, demo = share
    page = chromium.new_page(size)
    try:
        problems = PageProblems(page)
        page.goto(f"{url}/d/{demo}")
        assert page.evaluate(WAIT_LOAD) == "load"
        before = viewer_pixels(page)
        readout = page.locator("#controls").inner_text()
        _move_and_settle(page, 0.9)
        after = viewer_pixels(page)
        assert np.abs(before.astype(int) - after.astype(int)).mean() > 1.0
        assert page.locator("#controls").inner_text() != readout  # the readout follows
        page.wait_for_timeout(400)  # the page writes the fragment at most every 250 ms
        fragment = page.evaluate("() => location.hash")
        assert fragment.startswith("#lights="), fragment
        lights = page.evaluate("() => document.getElementById('viewer').lights")
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / f"share-{size[0]}x{size[1]}.png"), full_page=True)
        problems.check()
        reopened = chromium.new_page(size)
        try:
            again = PageProblems(reopened)
            reopened.goto(f"{url}/d/{demo}{fragment}")
            assert reopened.evaluate(WAIT_LOAD) == "load"
            same = reopened.evaluate("() => document.getElementById('viewer').lights")
            for ours, theirs in zip(same, lights, strict=True):
                key = "position" if ours["kind"] == "point" else "direction"
                assert np.allclose(ours[key], theirs[key], atol=0.06), (
                    ours[key],
                    theirs[key],
                    fragment,
                )
            again.check()
        finally:
            reopened.close()
    finally:
        page.close()


def test_offline_html_relights_from_file_with_the_network_refused(
    chromium: Chromium, share: tuple[str, str], tmp_path: Path
) -> None:
    """export.html opened from file:// with every request refused loads, relights under the
    pointer, asks for nothing but its own file and logs no error."""
    url, demo = share
    html = httpx2.get(f"{url}/api/v1/documents/{demo}/export.html", timeout=120)
    assert html.status_code == 200
    path = tmp_path / "demo.html"
    path.write_bytes(html.content)
    page = chromium.new_page((800, 700))
    try:
        asked: list[str] = []
        page.on("request", lambda request: asked.append(request.url))

        def refuse(route: Any) -> None:
            if route.request.url.startswith(("file:", "data:")):
                route.continue_()
            else:
                route.abort()

        page.route("**/*", refuse)
        problems = PageProblems(page)
        page.goto(path.as_uri())
        assert page.evaluate(WAIT_LOAD) == "load"
        before = viewer_pixels(page)
        _move_and_settle(page, 0.9)
        after = viewer_pixels(page)
        assert np.abs(before.astype(int) - after.astype(int)).mean() > 1.0
        stray = [u for u in asked if not u.startswith(("data:", path.as_uri()))]
        assert stray == [], stray
        problems.check()
    finally:
        page.close()


MANY = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>three viewers</title>
<script type="importmap">%(importmap)s</script>
<script type="module" src="/static/viewer/element.js"></script>
<style>mock3d-viewer { width: 64px; display: inline-block; }</style></head><body>
<mock3d-viewer src="%(src)s" alt="one"></mock3d-viewer>
<mock3d-viewer src="%(src)s" alt="two" quality="quarter"></mock3d-viewer>
<mock3d-viewer src="%(src)s" alt="three" loading="lazy"></mock3d-viewer>
</body></html>"""


def test_several_viewers_share_one_context(chromium: Chromium, share: tuple[str, str]) -> None:
    """Three viewers on a page all load and draw, on one WebGL2 context between them."""
    url, demo = share
    importmap = httpx2.get(f"{url}/static/importmap.json", timeout=30).text
    html = MANY % {"importmap": importmap, "src": f"/api/v1/documents/{demo}"}
    page = chromium.new_page((400, 300))
    try:
        problems = PageProblems(page)
        contexts: list[str] = []
        page.add_init_script(
            "(() => { const get = HTMLCanvasElement.prototype.getContext;"
            " const off = globalThis.OffscreenCanvas && OffscreenCanvas.prototype.getContext;"
            " window.webglContexts = 0;"
            " HTMLCanvasElement.prototype.getContext = function (kind, ...rest) {"
            "   if (String(kind).startsWith('webgl')) window.webglContexts += 1;"
            "   return get.call(this, kind, ...rest); };"
            " if (off) OffscreenCanvas.prototype.getContext = function (kind, ...rest) {"
            "   if (String(kind).startsWith('webgl')) window.webglContexts += 1;"
            "   return off.call(this, kind, ...rest); }; })()"
        )
        open_html(page, url, "__many__", html)
        page.wait_for_function(
            "() => [...document.querySelectorAll('mock3d-viewer')].every((v) => v.loaded)",
            timeout=120_000,
        )
        contexts.append(str(page.evaluate("() => window.webglContexts")))
        assert contexts == ["1"]
        shown = page.evaluate(
            """() => [...document.querySelectorAll('mock3d-viewer')].map((v) =>
                v.shadowRoot.querySelector('canvas.frame').toDataURL('image/png').length)"""
        )
        assert all(length > 2000 for length in shown), shown  # each holds a frame
        problems.check()
    finally:
        page.close()


def test_a_viewer_of_a_missing_document_says_why(
    chromium: Chromium, share: tuple[str, str]
) -> None:
    """A src that is no document gives an 'error' event of type loadfailure naming the answer,
    and the viewer's status line says it could not show the document."""
    url, _ = share
    importmap = httpx2.get(f"{url}/static/importmap.json", timeout=30).text
    html = MANY.split("<mock3d-viewer")[0] % {"importmap": importmap, "src": ""} + (
        '<mock3d-viewer src="/api/v1/documents/nothing-here" alt="missing"></mock3d-viewer>'
        # a classic script runs before the element module: no event can come before it
        "<script>document.querySelector('mock3d-viewer').addEventListener('error',"
        " (event) => { window.lastError = event.detail; });</script></body></html>"
    )
    page = chromium.new_page((400, 300))
    try:
        open_html(page, url, "__missing__", html)
        page.wait_for_function("() => window.lastError", timeout=60_000)
        detail = page.evaluate("() => window.lastError")
        assert detail["type"] == "loadfailure"
        assert "HTTP 404" in detail["message"] and "nothing-here" in detail["message"]
        status = page.evaluate("() => document.querySelector('mock3d-viewer').statusText")
        assert status.startswith("Could not show this document")
    finally:
        page.close()
