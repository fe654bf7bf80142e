"""The editor in Chromium, through its UI only: from a new document and a dropped picture to a
shared, relightable document; two tabs in conflict; bad input. Every step is checked on the
canvas pixels or on the stored document (the API), not only on the page's DOM."""

from __future__ import annotations

import base64
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx2
import numpy as np
import pytest

from bench.browser import Chromium
from server.storage.codecs import encode_png
from tests.api.live import LiveServer
from tests.browser.viewer_pages import WAIT_LOAD, PageProblems
from tests.browser.viewer_pages import viewer_pixels as canvas

pytestmark = [pytest.mark.browser, pytest.mark.gl]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "browser"
SIZE = 64
SETTLE = """async () => {
  const editor = window.mock3dEditor;
  for (let i = 0; i < 3; i += 1) await editor.queue; // writes queued while waiting
  await document.getElementById('viewer').renderFull();
}"""
DROP = """([data, name, type]) => {
  const bytes = Uint8Array.from(atob(data), (c) => c.charCodeAt(0));
  const transfer = new DataTransfer();
  transfer.items.add(new File([bytes], name, { type }));
  document.getElementById('stage').dispatchEvent(
    new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
}"""


def disk(size: int = 40) -> bytes:
    """An orange disk on transparency (an artwork with alpha), brighter towards its middle
    (so that the ``height`` builder reads a dome from it), as PNG."""
    r, c = np.mgrid[0:size, 0:size]
    d2 = ((r - size / 2 + 0.5) ** 2 + (c - size / 2 + 0.5) ** 2) / (0.42 * size) ** 2
    dome = np.sqrt(np.clip(1.0 - d2, 0.0, 1.0))
    image = np.zeros((size, size, 4), np.uint8)
    for channel, value in enumerate((230, 140, 60)):
        image[..., channel] = np.rint(value * (0.35 + 0.65 * dome))
    image[..., 3] = np.where(d2 <= 1.0, 255, 0)
    return encode_png(image)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    data = tmp_path_factory.mktemp("editor") / "data"
    env = {"MOCK3D_MAX_RENDER_PX": "128", "MOCK3D_MAX_PIXELS": "40000"}
    with LiveServer(data, env=env) as live:
        yield live.url


def stored(url: str, ident: str) -> dict[str, Any]:
    """The document as the API stores it."""
    answer = httpx2.get(f"{url}/api/v1/documents/{ident}", timeout=30)
    answer.raise_for_status()
    return dict(answer.json()["document"])


def settle(page: Any) -> None:
    page.evaluate(SETTLE)


def set_value(page: Any, selector: str, value: str) -> None:
    """Type a value into a control and release it (input, then change, as a person does)."""
    page.fill(selector, value)
    page.press(selector, "Tab")  # the browser's own change event, once
    settle(page)


def open_editor(page: Any, url: str, ident: str) -> None:
    page.goto(f"{url}/edit/{ident}")
    page.wait_for_function(
        "() => window.mock3dEditor?.document && document.getElementById('viewer').loaded",
        timeout=120_000,
    )
    settle(page)


def new_document(page: Any, url: str, title: str) -> str:
    """Create a document through the start page; the editor opens; its id."""
    page.goto(f"{url}/")
    page.fill("#new-title", title)
    page.fill("#new-width", str(SIZE))
    page.fill("#new-height", str(SIZE))
    page.click("#new-create")
    page.wait_for_url("**/edit/*", timeout=60_000)
    ident = str(page.url.rsplit("/", 1)[1])
    open_editor(page, url, ident)
    return ident


def lit_sides(image: np.ndarray) -> tuple[float, float]:
    """Mean brightness of the left and right halves of the disk's middle rows."""
    grey = image[..., :3].astype(float).mean(axis=2)
    rows = slice(SIZE // 2 - 6, SIZE // 2 + 6)
    centre = SIZE // 2
    return float(grey[rows, centre - 14 : centre - 4].mean()), float(
        grey[rows, centre + 4 : centre + 14].mean()
    )


def test_user_story_from_a_picture_to_a_shared_document(
    chromium: Chromium, server: str, tmp_path: Path
) -> None:
    url = server
    page = chromium.new_page((1280, 800))
    try:
        problems = PageProblems(page)
        ident = new_document(page, url, "Story")
        assert stored(url, ident)["title"] == "Story"
        empty = canvas(page)

        # drop a PNG with alpha: a layer, inflated by default, its picture as the colour
        page.evaluate(DROP, [base64.b64encode(disk()).decode(), "disk.png", "image/png"])
        page.wait_for_function("() => window.mock3dEditor.document.layers.length === 1")
        settle(page)
        layer = stored(url, ident)["layers"][0]
        assert layer["name"] == "disk"
        assert "shape" in layer["channels"] and len(layer["channels"]) >= 2
        with_disk = canvas(page)
        assert np.abs(with_disk.astype(int) - empty.astype(int)).mean() > 3.0
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "editor-1280x800.png"))

        # switch the builder to height with a strength: a preview, kept as the shape map
        inflated = layer["channels"]["shape"]
        page.select_option("#builder", "height")
        page.wait_for_selector("#param-strength")
        page.fill("#param-strength", "40")
        page.click("#build-preview")
        page.wait_for_function(
            "() => !document.getElementById('build-keep').disabled", timeout=60_000
        )
        settle(page)
        previewed = canvas(page)
        assert np.abs(previewed.astype(int) - with_disk.astype(int)).mean() > 0.5
        assert stored(url, ident)["layers"][0]["channels"]["shape"] == inflated  # not yet kept
        page.locator("#section-shape").screenshot(
            path=str(ARTIFACTS / "editor-builder-1280x800.png")
        )
        page.click("#build-keep")
        settle(page)
        assert stored(url, ident)["layers"][0]["channels"]["shape"] != inflated

        # a material parameter, a name, a background image and a light
        set_value(page, "#mat-s2", "1.4")
        set_value(page, "#layer-name", "Sun")
        assert stored(url, ident)["layers"][0]["name"] == "Sun"
        backdrop = np.zeros((8, 8, 4), np.uint8)
        backdrop[..., 2], backdrop[..., 3] = 200, 255
        plain = canvas(page)
        page.set_input_files(
            "#scene-background-image",
            files=[{"name": "sky.png", "mimeType": "image/png", "buffer": encode_png(backdrop)}],
        )
        page.wait_for_function("() => window.mock3dEditor.document.background.image")
        settle(page)
        assert stored(url, ident)["background"]["image"] is not None
        corner = canvas(page)[:4, :4, :3].astype(int) - plain[:4, :4, :3].astype(int)
        assert np.abs(corner).mean() > 20  # outside the disk: the background shows
        assert stored(url, ident)["layers"][0]["material"]["s2"] == pytest.approx(1.4)
        page.click("#add-directional-light")
        settle(page)
        lights = stored(url, ident)["lights"]
        index = len(lights) - 1
        set_value(page, f"#light-{index}-azimuth", "180")  # from the left
        set_value(page, f"#light-{index}-elevation", "25")
        direction = stored(url, ident)["lights"][index]["direction"]
        assert direction[0] < -0.8 and direction[2] > 0.3, direction
        left, right = lit_sides(canvas(page))
        assert left > right + 4, (left, right)

        # move (drag the outline), rotate, flip: the light from the left still lights the left
        before = stored(url, ident)["layers"][0]["placement"]
        box = page.locator("#handles .outline").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        scale = page.locator("#viewer").bounding_box()["width"] / SIZE
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx + 4 * scale, cy + 2 * scale, steps=4)
        page.mouse.up()
        settle(page)
        moved = stored(url, ident)["layers"][0]["placement"]
        assert moved["x"] == pytest.approx(before["x"] + 4, abs=0.6)
        assert moved["y"] == pytest.approx(before["y"] + 2, abs=0.6)
        set_value(page, "#place-x", str(before["x"]))  # back to the middle, for the halves
        set_value(page, "#place-y", str(before["y"]))
        set_value(page, "#place-rotation", "90")
        assert stored(url, ident)["layers"][0]["placement"]["rotation_deg"] == 90
        page.click("#place-flip_x")
        settle(page)
        assert stored(url, ident)["layers"][0]["placement"]["flip_x"] is True
        left, right = lit_sides(canvas(page))
        assert left > right + 4, ("after the flip", left, right)

        # undo twice (the flip, the rotation), redo once (the rotation)
        page.click("#undo")
        settle(page)
        page.click("#undo")
        settle(page)
        placement = stored(url, ident)["layers"][0]["placement"]
        assert (placement["rotation_deg"], placement["flip_x"]) == (0, False)
        page.click("#redo")
        settle(page)
        placement = stored(url, ident)["layers"][0]["placement"]
        assert (placement["rotation_deg"], placement["flip_x"]) == (90, False)
        final = canvas(page)
        page.reload()  # the history survives it
        open_editor(page, url, ident)
        assert "rotation" in (page.get_attribute("#undo", "title") or "")
        assert "Flip" in (page.get_attribute("#redo", "title") or "")
        problems.check()

        # share: a visitor (no token) sees no edit controls, and the picture relights
        visitor = chromium.isolated_page((1000, 800))
        try:
            seen = PageProblems(visitor)
            share_url = page.input_value("#share-url")
            visitor.goto(share_url)
            assert visitor.evaluate(WAIT_LOAD) == "load"
            assert visitor.locator("#mat-s2, #add-image, #builder").count() == 0
            assert visitor.locator("#make-copy").count() == 1
            one = canvas(visitor)
            box = visitor.locator("#viewer").bounding_box()
            visitor.mouse.move(
                box["x"] + 0.9 * box["width"], box["y"] + 0.2 * box["height"], steps=3
            )
            visitor.evaluate("() => document.getElementById('viewer').renderFull()")
            two = canvas(visitor)
            assert np.abs(one.astype(int) - two.astype(int)).mean() > 0.5
            seen.check()
        finally:
            visitor.context.close()

        # the exported HTML, opened from disk with the network refused, relights
        with page.expect_download(timeout=120_000) as downloading:
            page.click("#download-html")
        path = tmp_path / "story.html"
        downloading.value.save_as(path)
        offline = chromium.new_page((800, 700))
        try:
            asked: list[str] = []
            offline.on("request", lambda request: asked.append(request.url))
            offline.route(
                "**/*",
                lambda route: (
                    route.continue_()
                    if route.request.url.startswith(("file:", "data:"))
                    else route.abort()
                ),
            )
            quiet = PageProblems(offline)
            offline.goto(path.as_uri())
            assert offline.evaluate(WAIT_LOAD) == "load"
            one = canvas(offline)
            box = offline.locator("#viewer").bounding_box()
            offline.mouse.move(
                box["x"] + 0.1 * box["width"], box["y"] + 0.9 * box["height"], steps=3
            )
            offline.evaluate("() => document.getElementById('viewer').renderFull()")
            assert np.abs(one.astype(int) - canvas(offline).astype(int)).mean() > 0.5
            assert [u for u in asked if not u.startswith(("data:", path.as_uri()))] == []
            quiet.check()
        finally:
            offline.close()
        assert final.shape == (SIZE, SIZE, 4)
    finally:
        page.close()


def test_a_stale_write_is_kept_and_re_applied(chromium: Chromium, server: str) -> None:
    """Two browser contexts edit one document (the second given the edit token through the
    editor's paste form): the second's write after the first's gets the conflict message,
    its change survives a re-apply, and the stored document has both changes."""
    url = server
    first = chromium.new_page((1280, 800))
    second = chromium.isolated_page((1280, 800))
    try:
        ident = new_document(first, url, "Two tabs")
        first.evaluate(DROP, [base64.b64encode(disk()).decode(), "disk.png", "image/png"])
        first.wait_for_function("() => window.mock3dEditor.document.layers.length === 1")
        settle(first)
        token = first.evaluate(
            "(id) => JSON.parse(localStorage.getItem('mock3d.tokens.v1')).documents[id]", ident
        )
        second.goto(f"{url}/edit/{ident}")  # no token in this context: the editor asks for it
        second.fill("#paste-token", "not-the-token")
        second.click("#use-token")
        second.wait_for_function("() => document.getElementById('paste-token-error').textContent")
        second.fill("#paste-token", token)
        second.click("#use-token")
        second.wait_for_function(
            "() => window.mock3dEditor?.document && document.getElementById('viewer').loaded",
            timeout=120_000,
        )
        settle(second)
        set_value(first, "#mat-s2", "1.2")
        set_value(second, "#mat-specular", "0.7")  # written against the older version
        banner = second.locator("#conflict")
        assert banner.is_visible()
        assert "changed elsewhere" in banner.inner_text()
        material = stored(url, ident)["layers"][0]["material"]
        assert material["specular"] == 0  # not written
        second.click("#reapply")
        settle(second)
        material = stored(url, ident)["layers"][0]["material"]
        assert material["s2"] == pytest.approx(1.2) and material["specular"] == pytest.approx(0.7)
        assert not banner.is_visible()
    finally:
        first.close()
        second.context.close()


def test_bad_input_is_named_and_changes_nothing(chromium: Chromium, server: str) -> None:
    url = server
    page = chromium.new_page((1280, 800))
    try:
        ident = new_document(page, url, "Bad input")
        version = stored(url, ident)["version"]
        # a text file named .png
        page.set_input_files(
            "#add-image",
            files=[
                {"name": "notes.png", "mimeType": "image/png", "buffer": b"hello, not a picture"}
            ],
        )
        page.wait_for_function(
            "() => document.getElementById('add-image-error').textContent !== ''"
        )
        assert "notes.png" in page.inner_text("#add-image-error")
        # an image over the pixel limit (the server here takes 40 000 pixels)
        big = np.zeros((250, 250, 4), np.uint8)
        big[..., 3] = 255
        page.set_input_files(
            "#add-image",
            files=[{"name": "big.png", "mimeType": "image/png", "buffer": encode_png(big)}],
        )
        page.wait_for_function(
            "() => /pixel/i.test(document.getElementById('add-image-error').textContent)",
            timeout=30_000,
        )
        assert stored(url, ident)["version"] == version
        assert stored(url, ident)["layers"] == []
        # a builder parameter out of range
        page.evaluate(DROP, [base64.b64encode(disk()).decode(), "disk.png", "image/png"])
        page.wait_for_function("() => window.mock3dEditor.document.layers.length === 1")
        settle(page)
        shape = stored(url, ident)["layers"][0]["channels"]["shape"]
        version = stored(url, ident)["version"]
        page.select_option("#builder", "height")
        page.wait_for_selector("#param-strength")
        page.fill("#param-strength", "-3")
        page.click("#build-preview")
        page.wait_for_function("() => document.getElementById('build-error').textContent !== ''")
        assert "strength" in page.inner_text("#section-shape").lower()
        assert stored(url, ident)["version"] == version
        assert stored(url, ident)["layers"][0]["channels"]["shape"] == shape
        page.set_viewport_size({"width": 390, "height": 844})
        page.screenshot(path=str(ARTIFACTS / "editor-390x844.png"))
        page.locator("#section-shape").screenshot(
            path=str(ARTIFACTS / "editor-builder-390x844.png")
        )
    finally:
        page.close()


CLIENT_OF = """([x, y]) => {
  const box = document.getElementById('handles').getBoundingClientRect();
  const k = box.width / window.mock3dEditor.document.canvas.width;
  return [box.left + x * k, box.top + y * k];
}"""


def _pick(page: Any, at: list[float], *, shift: bool = False) -> tuple[str, str]:
    """Click canvas point ``at`` (a 2-complex layer's own px: its placement is the
    identity), with Shift held if asked; the Model section's face and edge then."""
    x, y = page.evaluate(CLIENT_OF, at)
    if shift:
        page.keyboard.down("Shift")
    page.mouse.click(x, y)
    if shift:
        page.keyboard.up("Shift")
    page.wait_for_selector("#model-face")
    return page.input_value("#model-face"), page.input_value("#model-edge")


def test_modeling_a_patch_corner_vector_relights_where_the_patch_is(
    chromium: Chromium, server: str
) -> None:
    """A 2-complex layer added through the editor: a click picks a face and an edge; dragging
    one corner's field vector relights the canvas while the pointer moves (rasterised in the
    page, nothing stored yet), and releasing it stores the new vector: the stored render is
    the one shown during the drag, changed inside the patch only."""
    url = server
    page = chromium.new_page((1280, 800))
    try:
        problems = PageProblems(page)
        ident = new_document(page, url, "Model")
        page.select_option("#shape-kind", "grid")
        page.click("#add-shape")
        page.wait_for_function("() => window.mock3dEditor.document.layers.length === 1")
        settle(page)
        page.wait_for_selector("#handles .vector-tip")
        settle(page)
        before = canvas(page)
        layer = stored(url, ident)["layers"][0]
        assert layer["complex"] is not None and len(layer["complex"]["faces"]) == 4
        version = stored(url, ident)["version"]
        # picking: the middle of face 3, then the middle of edge 5 (a Bézier at t = ½)
        points = np.array(layer["complex"]["points"])

        def middle(f: int) -> list[float]:
            ends = [
                i
                for e in layer["complex"]["faces"][f]["edges"]
                for i in layer["complex"]["edges"][e]["points"][::3]
            ]
            return list(points[sorted(set(ends))][:, :2].mean(axis=0))

        face, _ = _pick(page, middle(3))
        assert face == "3"
        assert page.locator('#handles [data-picked="face-3"]').count() == 1
        # Shift-click adds face 1: the two are extruded together
        face, _ = _pick(page, middle(1), shift=True)
        assert face == "1"
        assert page.locator('#handles [data-picked^="face-"]').count() == 2
        assert page.inner_text("#op-extrude") == "Extrude the 2 faces"
        ctrl = points[layer["complex"]["edges"][5]["points"]][:, :2]
        _, edge = _pick(page, list((ctrl[0] + 3 * ctrl[1] + 3 * ctrl[2] + ctrl[3]) / 8))
        assert edge == "5"
        assert page.locator('#handles [data-picked="edge-5"]').count() == 1
        assert stored(url, ident)["version"] == version  # picking stores nothing
        settle(page)
        tip = page.locator('#handles [data-handle="corner-0-0"]')
        box = tip.bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 25, y + 5, steps=4)
        # every move's preview drawn (they are throttled to one per animation frame), the
        # last with the server's samples (a busy machine's lighter preview is drawn again
        # with all of them once the drag rests)
        page.wait_for_function(
            "() => { const e = window.mock3dEditor;"
            " return e.liveRasterMs > 0 && !e.liveComplexFrame && e.liveSettled; }"
        )
        # the images at rest, both (a full frame and one that has taken in more AO directions
        # and soft rays differ by a few steps)
        page.evaluate("() => document.getElementById('viewer').renderConverged()")
        live = canvas(page)
        assert stored(url, ident)["version"] == version  # nothing stored while dragging
        assert np.abs(live.astype(int) - before.astype(int))[..., :3].max() > 2
        page.mouse.up()
        page.wait_for_function(
            "(v) => window.mock3dEditor.document.version > v", arg=version, timeout=30_000
        )
        settle(page)
        corners = stored(url, ident)["layers"][0]["complex"]["faces"][0]["corners"]
        assert corners is not None
        page.evaluate("() => document.getElementById('viewer').renderConverged()")
        after = canvas(page)
        # the drag showed what was stored (a small layer: the page rasterised it with the
        # server's 5² samples per pixel)
        shown = np.abs(after.astype(int) - live.astype(int))[..., :3]
        assert shown.max() <= 1, (shown.mean(), shown.max())
        changed = np.abs(after.astype(int) - before.astype(int))[..., :3].max(axis=2) > 2
        rows, cols = np.nonzero(changed)
        assert rows.size > 0
        # the grid covers the middle 70 % of the canvas: nothing outside it changed
        lo, hi = int(SIZE * 0.15) - 1, int(SIZE * 0.85) + 1
        assert rows.min() >= lo and rows.max() <= hi and cols.min() >= lo and cols.max() <= hi
        page.screenshot(path=str(ARTIFACTS / "editor-model-1280x800.png"))
        problems.check()
    finally:
        page.close()
