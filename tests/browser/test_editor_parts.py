"""Parts of the editor in Chromium against a real server: the start page (create, list,
duplicate, delete through its confirmation, a picture handed to the editor, a PSD and an
OpenRaster file opened as documents; screenshots at desktop and phone sizes into
artifacts/), the light-orbit video, the builder form's DOM."""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx2
import numpy as np
import pytest

from bench.browser import Chromium
from server.storage.codecs import encode_png
from tests.api.live import LiveServer
from tests.browser.viewer_pages import PageProblems, open_html
from tests.layered_files import Painted, blob, ora_bytes, psd_bytes

pytestmark = [pytest.mark.browser]

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "browser"
# /edit/{id} answered by the test: the editor's own page is not what is tested here; this
# one takes the picture the start page left for it, as the editor does
EDITOR_STUB = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>editor</title>
<script type="module">
  import { takePendingImage } from '/static/editor/start.js';
  const id = decodeURIComponent(location.pathname.split('/').pop());
  const file = await takePendingImage(id);
  window.pending = file && { name: file.name, type: file.type, size: file.size,
    bytes: Array.from(new Uint8Array(await file.slice(0, 8).arrayBuffer())),
    again: (await takePendingImage(id)) === null };
  window.stubDone = true;
</script></head><body><p>editor</p></body></html>"""
VIEWER = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>orbit</title>
<script type="importmap">%(importmap)s</script>
<script type="module" src="/static/viewer/element.js"></script>
<style>body { margin: 0; } mock3d-viewer { width: 96px; }</style></head><body>
<mock3d-viewer id="viewer" src="%(src)s" alt="the demo"></mock3d-viewer>
<script type="module">
  import { recordOrbit } from '/static/editor/orbit.js';
  const viewer = document.getElementById('viewer');
  // the lights as values (the viewer's setter may order a light's keys otherwise)
  const same = (a, b) => JSON.stringify(a.map((l) => Object.entries(l).sort())) ===
    JSON.stringify(b.map((l) => Object.entries(l).sort()));
  window.orbit = async (options) => {
    if (!viewer.loaded) await new Promise((resolve) => viewer.addEventListener('load', resolve, { once: true }));
    const before = viewer.lights;
    const progress = [];
    const renders = [];
    const count = (event) => renders.push(event.detail.level);
    viewer.addEventListener('render', count);
    const started = performance.now();
    const blob = await recordOrbit(viewer, { ...options, onProgress: (f) => progress.push(f) });
    const ms = performance.now() - started;
    viewer.removeEventListener('render', count);
    const bytes = new Uint8Array(await blob.arrayBuffer());
    let text = '';
    for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return { type: blob.type, data: btoa(text), ms, progress, renders: renders.length,
      restored: same(viewer.lights, before), frames: await frames(blob, [0.2, 0.8 * (options.seconds || 4)]) };
  };
  // the video's pictures at those times, decoded by the browser: [mean, spread] of their RGB
  // and how far each lies from the first
  const frames = async (blob, times) => {
    const video = document.createElement('video');
    video.muted = true;
    video.src = URL.createObjectURL(blob);
    await new Promise((resolve, reject) => { video.onloadeddata = resolve; video.onerror = () => reject(new Error('no video')); });
    const canvas = document.createElement('canvas');
    canvas.width = video.videoWidth;
    canvas.height = video.videoHeight;
    const ctx = canvas.getContext('2d', { willReadFrequently: true });
    const out = [];
    let first = null;
    for (const t of times) {
      video.currentTime = t;
      await new Promise((resolve) => { video.onseeked = resolve; });
      ctx.drawImage(video, 0, 0);
      const { data } = ctx.getImageData(0, 0, canvas.width, canvas.height);
      let sum = 0, sq = 0, diff = 0;
      for (let i = 0; i < data.length; i += 4) {
        const v = (data[i] + data[i + 1] + data[i + 2]) / 3;
        sum += v; sq += v * v;
        if (first) diff += Math.abs(v - first[i / 4]);
      }
      const n = data.length / 4;
      if (!first) first = Array.from({ length: n }, (_, k) => (data[4 * k] + data[4 * k + 1] + data[4 * k + 2]) / 3);
      out.push({ size: [canvas.width, canvas.height], mean: sum / n, spread: Math.sqrt(sq / n - (sum / n) ** 2), moved: diff / n });
    }
    return out;
  };
  window.orbitAborted = async () => {
    const controller = new AbortController();
    const before = viewer.lights;
    setTimeout(() => controller.abort(), 300);
    try {
      await recordOrbit(viewer, { seconds: 5, fps: 10, signal: controller.signal });
      return 'finished';
    } catch (error) {
      return `${error.name} ${same(viewer.lights, before)}`;
    }
  };
</script></body></html>"""
FORM = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>form</title>
<link rel="stylesheet" href="/static/editor/start.css"></head><body><main id="slot"></main>
<script type="module">
  import { fieldsOf, renderForm } from '/static/editor/schema_form.js';
  const builders = (await (await fetch('/api/v1/shape-maps')).json()).data;
  const schema = (name) => builders.find((b) => b.name === name).params;
  window.inputs = [];
  const height = renderForm(document, fieldsOf(schema('height')), { strength: 24 },
    { idPrefix: 'h-', onInput: (params, errors) => window.inputs.push({ params, errors }) });
  const inflate = renderForm(document, fieldsOf(schema('inflate')), {}, { idPrefix: 'i-' });
  document.getElementById('slot').append(height.element, inflate.element);
  window.forms = { height, inflate };
  window.formReady = true;
</script></body></html>"""


def disk(cols: int, rows: int) -> bytes:
    """An orange disk on transparency (an artwork with alpha) as PNG."""
    r, c = np.mgrid[0:rows, 0:cols]
    inside = (r - rows / 2 + 0.5) ** 2 + (c - cols / 2 + 0.5) ** 2 <= (0.4 * min(rows, cols)) ** 2
    image = np.zeros((rows, cols, 4), np.uint8)
    image[..., :3] = (230, 140, 60)
    image[..., 3] = np.where(inside, 255, 0)
    return encode_png(image)


def png(cols: int, rows: int) -> bytes:
    """A small opaque gradient as PNG."""
    image = np.zeros((rows, cols, 4), np.uint8)
    image[..., 0] = np.linspace(40, 220, cols, dtype=np.uint8)[None, :]
    image[..., 1] = np.linspace(200, 60, rows, dtype=np.uint8)[:, None]
    image[..., 2] = 120
    image[..., 3] = 255
    return encode_png(image)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, str]]:
    """A server with a 48² demo; thumbnails of up to 256 px are allowed (numpy renders)."""
    data = tmp_path_factory.mktemp("parts") / "data"
    env = {"MOCK3D_MAX_RENDER_PX": "256", "MOCK3D_DEMO_SIZE": "48"}
    with LiveServer(data, demo=True, env=env) as server:
        demo = json.loads((data / "demo.json").read_text(encoding="utf-8"))["id"]
        yield server.url, demo


def _stub_editor(page: Any, url: str) -> None:
    page.route(
        f"{url}/edit/*",
        lambda route: route.fulfill(body=EDITOR_STUB, content_type="text/html"),
    )


def _items(page: Any) -> list[str]:
    return list(
        page.eval_on_selector_all("#doc-list li .doc-title", "els => els.map(e => e.textContent)")
    )


def _wait_thumbnails(page: Any) -> None:
    page.wait_for_function(
        """() => [...document.querySelectorAll('#doc-list .thumb')].every(
             (t) => t.classList.contains('loaded') || t.classList.contains('failed'))""",
        timeout=60_000,
    )


def test_start_page_creates_lists_duplicates_and_deletes(
    chromium: Chromium, served: tuple[str, str]
) -> None:
    """A document made through the form opens the editor and is listed with its title; its
    duplicate is listed too (sharing the browser's token); deleting one through the
    confirmation naming it leaves the API answering 404 for it. Screenshots kept."""
    url, _ = served
    page = chromium.new_page((1280, 800))
    try:
        problems = PageProblems(page)
        _stub_editor(page, url)
        page.goto(f"{url}/")
        page.wait_for_function(
            "() => document.getElementById('docs-status').textContent.includes('No documents')"
        )
        page.get_by_label("Title").fill("Parts test")
        page.get_by_label("Preset").select_option("custom")
        page.get_by_label("Width (px)").fill("9000")
        page.get_by_role("button", name="Create").click()
        assert "1 to 8192 px" in page.inner_text("#size-error")  # said before sending
        page.get_by_label("Width (px)").fill("96")
        page.get_by_label("Height (px)").fill("64")
        page.get_by_role("button", name="Create").click()
        page.wait_for_url("**/edit/*", timeout=30_000)
        ident = page.url.rsplit("/", 1)[1]
        page.wait_for_function("() => window.stubDone === true")
        assert page.evaluate("() => window.pending") is None
        document = httpx2.get(f"{url}/api/v1/documents/{ident}", timeout=30).json()["document"]
        assert document["title"] == "Parts test"
        assert document["canvas"] == {"width": 96, "height": 64}
        assert len(document["lights"]) == 1
        # a layer (through the API: the editor is not tested here), so that the thumbnail shows it
        own = page.evaluate("() => JSON.parse(localStorage.getItem('mock3d.tokens.v1')).own")
        added = httpx2.post(
            f"{url}/api/v1/documents/{ident}/layers",
            headers={"Authorization": f"Bearer {own}", "If-Match": f'"{document["version"]}"'},
            files={"artwork": ("disk.png", disk(96, 64), "image/png")},
            timeout=60,
        )
        assert added.status_code == 201, added.text

        page.goto(f"{url}/")
        page.wait_for_function(f"() => document.querySelector('li[data-id=\"{ident}\"]')")
        assert _items(page) == ["Parts test"]
        assert "96 × 64 px · 1 layer · updated just now" in page.inner_text(
            f'li[data-id="{ident}"]'
        )
        page.get_by_role("button", name="Duplicate “Parts test”").click()
        page.wait_for_function("() => document.querySelectorAll('#doc-list li').length === 2")
        assert sorted(_items(page)) == ["Parts test", "Parts test (copy)"]
        tokens = page.evaluate("() => JSON.parse(localStorage.getItem('mock3d.tokens.v1'))")
        assert len(set(tokens["documents"].values())) == 1  # the copy shares the browser's token
        copy = next(i for i in tokens["documents"] if i != ident)
        assert tokens["own"] == own
        listed = httpx2.get(
            f"{url}/api/v1/documents", headers={"Authorization": f"Bearer {own}"}, timeout=30
        ).json()
        assert {d["id"] for d in listed["data"]} == {ident, copy}

        _wait_thumbnails(page)
        assert page.eval_on_selector_all(
            "#doc-list .thumb", "ts => ts.map((t) => t.classList.contains('loaded'))"
        ) == [True, True]
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "start-1280x800.png"), full_page=True)
        phone = chromium.new_page((390, 844))
        try:
            phone_problems = PageProblems(phone)
            phone.goto(f"{url}/")
            phone.wait_for_function("() => document.querySelectorAll('#doc-list li').length === 2")
            _wait_thumbnails(phone)
            width = phone.evaluate("() => document.documentElement.scrollWidth")
            assert width <= 390, f"the page scrolls sideways at 390 px ({width} px wide)"
            phone.screenshot(path=str(ARTIFACTS / "start-390x844.png"), full_page=True)
            phone_problems.check()
        finally:
            phone.close()

        # delete the copy: the dialog names it; Cancel keeps it, Delete removes it
        page.get_by_role("button", name="Delete “Parts test (copy)”").click()
        dialog = page.locator("#confirm-delete")
        assert dialog.is_visible()
        assert "Parts test (copy)" in dialog.inner_text()
        page.keyboard.press("Escape")
        assert not dialog.is_visible()
        assert len(_items(page)) == 2
        page.get_by_role("button", name="Delete “Parts test (copy)”").click()
        dialog.get_by_role("button", name="Delete").click()
        page.wait_for_function("() => document.querySelectorAll('#doc-list li').length === 1")
        assert _items(page) == ["Parts test"]
        assert "Deleted “Parts test (copy)”" in page.inner_text("#docs-status")
        assert httpx2.get(f"{url}/api/v1/documents/{copy}", timeout=30).status_code == 404
        tokens = page.evaluate("() => JSON.parse(localStorage.getItem('mock3d.tokens.v1'))")
        assert copy not in tokens["documents"]
        problems.check()
    finally:
        page.close()


def test_start_page_hands_a_picked_picture_to_the_editor(
    chromium: Chromium, served: tuple[str, str]
) -> None:
    """A picture picked on the start page makes a document of its size, named after the
    file, and waits in IndexedDB for that document's editor, which takes it once; a text
    file named .png is refused with a message and makes nothing."""
    url, _ = served
    page = chromium.new_page((800, 700))
    try:
        problems = PageProblems(page)
        _stub_editor(page, url)
        page.goto(f"{url}/")
        page.wait_for_selector("#doc-list[data-loaded]", state="attached")
        before = len(_items(page))
        page.set_input_files(
            "#new-image",
            files=[{"name": "notes.png", "mimeType": "image/png", "buffer": b"not a picture"}],
        )
        page.wait_for_function("() => document.getElementById('image-error').textContent")
        assert "“notes.png” is not an image" in page.inner_text("#image-error")
        assert page.url == f"{url}/"
        picture = png(40, 30)
        page.set_input_files(
            "#new-image",
            files=[{"name": "gradient.png", "mimeType": "image/png", "buffer": picture}],
        )
        page.wait_for_url("**/edit/*", timeout=30_000)
        ident = page.url.rsplit("/", 1)[1]
        page.wait_for_function("() => window.stubDone === true")
        pending = page.evaluate("() => window.pending")
        assert pending == {
            "name": "gradient.png",
            "type": "image/png",
            "size": len(picture),
            "bytes": list(picture[:8]),
            "again": True,
        }
        document = httpx2.get(f"{url}/api/v1/documents/{ident}", timeout=30).json()["document"]
        assert document["canvas"] == {"width": 40, "height": 30}
        assert document["title"] == "gradient"
        page.goto(f"{url}/")
        page.wait_for_function(f"() => document.querySelector('li[data-id=\"{ident}\"]')")
        assert len(_items(page)) == before + 1  # the text file made none
        problems.check()
    finally:
        page.close()


# back to front: two visible pixel layers at different offsets, a hidden one between them
LAYERED = [
    Painted("Back wash", 3, 4, blob(14, 20, (40, 90, 200), 1)),
    Painted("Hidden", 0, 0, blob(8, 8, (0, 0, 0), 2), visible=False),
    Painted("Front ball", 27, 19, blob(12, 12, (220, 40, 30), 3)),
]


def _own_documents(page: Any, url: str) -> set[str]:
    """The ids GET /documents lists for the browser's own token."""
    own = page.evaluate("() => JSON.parse(localStorage.getItem('mock3d.tokens.v1') || '{}').own")
    if not own:
        return set()
    headers = {"Authorization": f"Bearer {own}"}
    listed = httpx2.get(f"{url}/api/v1/documents?limit=100", headers=headers, timeout=30)
    return {d["id"] for d in listed.json()["data"]}


def test_start_page_opens_psd_and_ora_files(chromium: Chromium, served: tuple[str, str]) -> None:
    """A PSD (psd-tools) and an OpenRaster file picked with "Open a file" each become a
    document of the browser's own token, named after the file, whose layers are the files'
    visible ones, back to front, with their names and offsets (the hidden one absent); a
    cancelled upload makes none; a text file named x.psd is refused in the page and a
    dropped broken PSD by the server, each message naming the file and the problem, and
    neither makes a document."""
    url, _ = served
    page = chromium.new_page((800, 700))
    try:
        problems = PageProblems(page)
        _stub_editor(page, url)
        visible = [layer for layer in LAYERED if layer.visible]
        for name, data in [("drawing.psd", psd_bytes(LAYERED)), ("paint.ora", ora_bytes(LAYERED))]:
            page.goto(f"{url}/")
            page.wait_for_selector("#doc-list[data-loaded]", state="attached")
            page.get_by_label("Open a file…").set_input_files(
                files=[{"name": name, "mimeType": "application/octet-stream", "buffer": data}]
            )
            page.wait_for_url("**/edit/*", timeout=60_000)
            ident = page.url.rsplit("/", 1)[1]
            document = httpx2.get(f"{url}/api/v1/documents/{ident}", timeout=30).json()["document"]
            assert document["title"] == Path(name).stem
            assert document["canvas"] == {"width": 48, "height": 40}
            assert [
                (layer["name"], layer["placement"]["x"], layer["placement"]["y"])
                for layer in document["layers"]
            ] == [(p.name, p.x, p.y) for p in visible], name
            tokens = page.evaluate("() => JSON.parse(localStorage.getItem('mock3d.tokens.v1'))")
            assert tokens["documents"][ident] == tokens["own"], name  # shares the own token
            assert ident in _own_documents(page, url)

        page.goto(f"{url}/")
        page.wait_for_selector("#doc-list[data-loaded]", state="attached")
        before = _own_documents(page, url)
        # Cancel while it uploads (the request held here): nothing is made
        held: list[Any] = []
        page.route(f"{url}/api/v1/documents/import", held.append)
        page.get_by_label("Open a file…").set_input_files(
            files=[{"name": "drawing.psd", "mimeType": "", "buffer": psd_bytes(LAYERED)}]
        )
        page.wait_for_selector("#open-transfer progress", state="visible")
        assert "Uploading “drawing.psd”" in page.inner_text("#open-status")
        page.get_by_role("button", name="Cancel").click()
        page.wait_for_function(
            "() => document.getElementById('open-status').textContent.startsWith('Cancelled')"
        )
        assert page.is_hidden("#open-transfer") and len(held) == 1
        page.unroute(f"{url}/api/v1/documents/import")
        assert _own_documents(page, url) == before
        page.get_by_label("Open a file…").set_input_files(
            files=[{"name": "x.psd", "mimeType": "image/vnd.adobe.photoshop", "buffer": b"notes"}]
        )
        page.wait_for_function("() => document.getElementById('open-error').textContent")
        said = page.inner_text("#open-error")
        assert said.startswith("“x.psd” was not opened: it is not a .mock3d bundle, a Photoshop")
        assert page.get_by_label("Open a file…").get_attribute("aria-invalid") is not None
        problems.check()
        # dropped on the drop area: sniffed as a PSD, sent, refused by the server (422)
        page.evaluate(
            """() => {
              const transfer = new DataTransfer();
              transfer.items.add(new File([new TextEncoder().encode('8BPS garbage')], 'y.psd'));
              document.getElementById('drop').dispatchEvent(
                new DragEvent('drop', { dataTransfer: transfer, bubbles: true, cancelable: true }));
            }"""
        )
        page.wait_for_function(
            "() => document.getElementById('open-error').textContent.includes('y.psd')"
        )
        assert page.inner_text("#open-error") == (
            "“y.psd” was not opened: the PSD is truncated (no complete header). Nothing was created."
        )
        assert page.is_hidden("#open-transfer")
        assert page.url == f"{url}/"
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.locator("#new").screenshot(path=str(ARTIFACTS / "start-open-refused-800x700.png"))
        assert _own_documents(page, url) == before
        assert [p for p in problems.seen if "status of 422" not in p] == []
    finally:
        page.close()


def test_light_orbit_video_is_a_webm(chromium: Chromium, served: tuple[str, str]) -> None:
    """recordOrbit records a 1.5 s orbit of the demo as a WebM (EBML magic) of some KB whose
    decoded frames show the picture lit differently, puts the lights back, records through a
    2D copy too, and stops with an AbortError (lights back too) when cancelled."""
    url, demo = served
    importmap = httpx2.get(f"{url}/static/importmap.json", timeout=30).text
    page = chromium.new_page((300, 300))
    try:
        problems = PageProblems(page)
        html = VIEWER % {"importmap": importmap, "src": f"/api/v1/documents/{demo}"}
        open_html(page, url, "__orbit__", html)
        page.wait_for_function("() => typeof window.orbit === 'function'")
        result = page.evaluate("() => window.orbit({ seconds: 1.5, fps: 12 })")
        video = base64.b64decode(result["data"])
        assert video[:4] == b"\x1a\x45\xdf\xa3", video[:16]
        assert len(video) > 3000, len(video)
        assert result["type"] == "video/webm"
        assert result["restored"]
        assert result["progress"][-1] == 1
        assert result["renders"] >= 4, result
        # decoded: the picture (not a blank one) of the viewer's size, lit differently later
        early, late = result["frames"]
        assert early["size"] == page.evaluate(
            "() => { const c = document.getElementById('viewer').shadowRoot"
            ".querySelector('canvas.frame'); return [c.width, c.height]; }"
        )
        assert early["spread"] > 10 and late["spread"] > 10, result["frames"]
        assert late["moved"] > 2, result["frames"]
        assert 1400 < result["ms"] < 8000, result
        # through a 2D copy of each frame (where the viewer's canvas cannot be captured)
        copied = page.evaluate("() => window.orbit({ seconds: 1, fps: 8, copy: true })")
        assert base64.b64decode(copied["data"])[:4] == b"\x1a\x45\xdf\xa3"
        assert copied["frames"][1]["moved"] > 2 and copied["restored"], copied["frames"]
        assert page.evaluate("() => window.orbitAborted()") == "AbortError true"
        problems.check()
    finally:
        page.close()


def test_builder_form_labels_ranges_and_errors(chromium: Chromium, served: tuple[str, str]) -> None:
    """The form of the height and inflate builders from GET /shape-maps: labelled controls
    with their bounds and help, an out-of-range value named next to its control when it is
    committed and gone once mended, a nullable colour left empty as null."""
    url, _ = served
    page = chromium.new_page((600, 800))
    try:
        problems = PageProblems(page)
        open_html(page, url, "__form__", FORM)
        page.wait_for_function("() => window.formReady === true")
        strength = page.get_by_label("Strength")
        assert strength.input_value() == "24"
        assert strength.get_attribute("type") == "number"
        assert strength.get_attribute("max") == "10000"
        assert strength.get_attribute("min") is None  # exclusive: said in the help text
        described = strength.get_attribute("aria-describedby").split()
        help_text = page.inner_text(f"#{described[0]}")
        assert help_text.endswith("luminance. Greater than 0 px, at most 10000 px.")
        strength.fill("-3")
        strength.dispatch_event("change")
        error = page.locator(f"#{described[1]}")
        assert error.inner_text() == "Strength must be greater than 0 px"
        assert strength.get_attribute("aria-invalid") is not None
        strength.fill("40")
        assert error.inner_text() == ""
        assert page.evaluate("() => window.inputs.at(-1).params.strength") == 40
        assert page.get_by_label("Invert").is_checked() is False
        values = page.evaluate("() => window.forms.inflate.values()")
        assert values["errors"] == {}
        assert values["params"]["key_color"] is None
        assert values["params"]["background"] == "alpha"
        page.get_by_label("Key color B").fill("2")
        page.get_by_label("Key color B").dispatch_event("change")
        box = page.locator('[data-field="key_color"]')
        assert box.locator(".sf-error").inner_text() == "Key color R is required"  # one of three
        page.get_by_label("Key color R").fill("0")
        page.get_by_label("Key color G").fill("0.5")
        page.get_by_label("Key color G").dispatch_event("change")
        assert box.locator(".sf-error").inner_text() == "Key color B must be at most 1"
        page.get_by_label("Key color B").fill("1")
        assert box.locator(".sf-error").inner_text() == ""
        assert page.evaluate("() => window.forms.inflate.values().params.key_color") == [0, 0.5, 1]
        problems.check()
    finally:
        page.close()
