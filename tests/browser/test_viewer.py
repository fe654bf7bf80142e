"""The browser viewer in Chromium (SwiftShader WebGL2) against the server's moderngl path."""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path

import httpx2
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from bench.browser import Chromium
from server.render.frame import Frame
from server.render.quality import LEVELS
from server.render.relight import render
from server.storage.bundle import read_bundle
from server.storage.codecs import decode_png
from tests.api.live import LiveServer
from tests.browser.viewer_pages import Served, floats, open_harness, open_viewer

pytestmark = [pytest.mark.browser, pytest.mark.gl]

DEMO_PX = 192
VIEWER_PX = 96  # the viewer's canvas: the demo at half its size (as render.png?width=96)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """`mock3d serve` with the GL renderer and a 96² demo, on a loopback port."""
    data = tmp_path_factory.mktemp("viewer") / "data"
    env = {
        "MOCK3D_RENDER_BACKEND": "gl",
        "MOCK3D_DEMO_SIZE": str(DEMO_PX),
        "MOCK3D_MAX_RENDER_PX": "512",
    }
    with LiveServer(data, demo=True, env=env) as server:
        demo = json.loads((data / "demo.json").read_text(encoding="utf-8"))["id"]
        importmap = httpx2.get(f"{server.url}/static/importmap.json", timeout=30).text
        yield Served(server.url, demo, importmap)


def _bundle(served: Served) -> tuple[object, dict[str, np.ndarray]]:
    raw = httpx2.get(f"{served.url}{served.document_url}/export.mock3d", timeout=60).content
    return read_bundle(raw)


def _seams(heights: np.ndarray, scale: float) -> np.ndarray:
    """Pixels within 2/scale px of a jump of the reference's heights (> 2 px between
    neighbours): the endless ring's seam, where its non-conservative field makes F0 jump by
    the climb of one turn. There a ray start rounded apart by another rasteriser lands on
    the other side and the pixel is off by the whole jump; a level at scale k computes on a
    canvas k times smaller, so one such texel covers 1/k px."""
    jump = np.zeros(heights.shape[1:3], dtype=bool)
    for layer in heights:
        f0, domain = layer[..., 0], layer[..., 3] > 0.5
        padded = np.pad(f0, 1, mode="edge")
        for dr, dc in ((0, 1), (2, 1), (1, 0), (1, 2)):
            shifted = padded[dr : dr + f0.shape[0], dc : dc + f0.shape[1]]
            jump |= (np.abs(shifted - f0) > 2.0) & domain
    return binary_dilation(jump, iterations=int(np.ceil(2.0 / scale)))


def _difference(ours: np.ndarray, theirs: np.ndarray) -> tuple[float, float]:
    """Mean and 99th percentile of |Δ| per channel over RGBA, in 1/255."""
    delta = np.abs(ours.astype(np.float64) - theirs.astype(np.float64)) * 255.0
    return float(delta.mean()), float(np.percentile(delta, 99))


def test_chromium_renders_as_moderngl_at_every_level(
    chromium: Chromium, gl_frame: Frame, served: Served
) -> None:
    """Each level in Chromium gives moderngl's frame (mean ≤ 0.5/255, p99 ≤ 4/255) and heights (RMS ≤ 0.05 px / scale) away from the seams."""
    document, images = _bundle(served)
    page = chromium.new_page()
    try:
        problems = open_harness(page, served)
        for level in LEVELS:
            got = page.evaluate(
                "([src, q]) => window.harnessRender(src, q, null, false)",
                [served.document_url, level.name],
            )
            assert got["error"] == 0
            expected = render(gl_frame, document, images, None, quality=level, passes=True)  # type: ignore[arg-type]
            rgba = floats(got["rgba"], got["rows"], got["cols"])
            assert expected.passes is not None
            seams = _seams(expected.passes.heights[0], level.scale)
            mean, p99 = _difference(rgba[~seams], expected.rgba[~seams])
            shown = (
                f"{level.name}: mean {mean:.3f}/255, p99 {p99:.2f}/255 ({seams.mean():.1%} seams)"
            )
            print(shown)  # noqa: T201
            assert mean <= 0.5 and p99 <= 4.0, level.name
            if level.scale == 1.0:  # the full level holds on every pixel, seams included
                assert _difference(rgba, expected.rgba)[1] <= 4.0
            bound = 0.05 / level.scale  # the small canvas's float differences, upsampled
            for index, block in enumerate(got["heights"]):
                ours = floats(block, DEMO_PX, DEMO_PX)[..., 0]
                theirs = expected.passes.heights[0, index]
                kept = (theirs[..., 3] > 0.5) & ~seams
                rms = float(np.sqrt(np.mean((ours - theirs[..., 0])[kept] ** 2)))
                print(f"  layer {index}: heights RMS {rms:.4f} px")  # noqa: T201
                assert rms <= bound, f"{level.name} layer {index}: heights RMS {rms:.4f} px"
        problems.check()
    finally:
        page.close()


def test_half_float_targets_stay_within_the_stated_error(
    chromium: Chromium, served: Served
) -> None:
    """Forced RGBA16F targets against RGBA32F at the full level: heights ≤ 0.03 px, image mean ≤ 0.6/255, p99 ≤ 16/255 (docs/conventions.md)."""
    page = chromium.new_page()
    try:
        problems = open_harness(page, served)
        runs = {
            half: page.evaluate(
                "([src, half]) => window.harnessRender(src, 'full', null, half)",
                [served.document_url, half],
            )
            for half in (False, True)
        }
        assert runs[False]["format"] == "rgba32f" and runs[True]["format"] == "rgba16f"
        images = {h: floats(r["rgba"], r["rows"], r["cols"]) for h, r in runs.items()}
        mean, p99 = _difference(images[True], images[False])
        heights = [
            np.abs(floats(a, DEMO_PX, DEMO_PX)[..., 0] - floats(b, DEMO_PX, DEMO_PX)[..., 0]).max()
            for a, b in zip(runs[True]["heights"], runs[False]["heights"], strict=True)
        ]
        print(f"half floats: mean {mean:.3f}/255, p99 {p99:.2f}/255, heights {max(heights):.4f} px")  # noqa: T201
        # measured on the 192² demo: heights 0.020 px (fp16's spacing at 16–32 px), mean
        # 0.42/255, p99 11.7/255: the band scans' segment values reach hundreds of px, where
        # fp16 steps by 0.25, and a directional light's hard shadow flips in places
        assert mean <= 0.6 and p99 <= 16.0
        assert max(heights) <= 0.03
        problems.check()
    finally:
        page.close()


def _canvas(page: object) -> np.ndarray:
    """The viewer's visible canvas as RGBA bytes."""
    data = page.evaluate(  # type: ignore[attr-defined]
        "() => document.querySelector('mock3d-viewer').shadowRoot.querySelector('canvas.frame')"
        ".toDataURL('image/png')"
    )
    return decode_png(base64.b64decode(data.split(",", 1)[1]))


def _shadow_centroid(page: object) -> float:
    """The x of the floor's shadowed pixels under light 0 (viewer.passes())."""
    return float(
        page.evaluate(  # type: ignore[attr-defined]
            """() => {
        const vis = document.querySelector('mock3d-viewer').passes().visibility[0];
        let sum = 0, count = 0;
        for (let i = 0; i < vis.rows; i += 1) for (let j = 0; j < vis.cols; j += 1) {
          if (vis.data[(i * vis.cols + j) * 4] < 0.5) { sum += j + 0.5; count += 1; }
        }
        return count ? sum / count : NaN;
      }"""
        )
    )


def test_pointer_moves_the_light_and_the_shadow_moves_away(
    chromium: Chromium, served: Served
) -> None:
    """Moving the pointer relights the canvas, and the ring's shadow lies opposite the light."""
    page = chromium.new_page(viewport=(400, 300))
    try:
        problems = open_viewer(page, served, width=VIEWER_PX)
        page.evaluate(
            "() => { const v = document.querySelector('mock3d-viewer');"
            f" v.lights = [{{kind: 'point', position: [96, 96, {0.5 * DEMO_PX}]}}]; }}"
        )
        box = page.evaluate(
            "() => { const r = document.querySelector('mock3d-viewer').getBoundingClientRect();"
            " return [r.left, r.top, r.width, r.height]; }"
        )
        left, top, width, height = box
        xs = {}
        frames = {}
        for side, fraction in (("left", 0.05), ("right", 0.95)):
            page.mouse.move(left + fraction * width, top + 0.5 * height, steps=4)
            page.evaluate("() => document.querySelector('mock3d-viewer').renderFull()")
            frames[side] = _canvas(page)
            xs[side] = _shadow_centroid(page)
        assert np.abs(frames["left"].astype(int) - frames["right"].astype(int)).mean() > 2.0
        # the light went from the left edge to the right: the shadow from right to left
        assert xs["left"] > xs["right"] + 0.1 * VIEWER_PX, xs
        levels = page.evaluate(
            "() => window.viewerEvents.filter((e) => e.name === 'render').map((e) => e.detail.level)"
        )
        assert "full" in levels and any(level != "full" for level in levels), levels
        problems.check()
    finally:
        page.close()


def test_to_blob_is_the_image_at_rest_of_render_png(chromium: Chromium, served: Served) -> None:
    """toBlob() at the document's lights, once the frames at rest are shown, is the server's
    render.png?converged=true of that size; the render events at rest say how many frames
    each image took in (1 + 2, 1 + 8, 1 + 26 for the demo: whole grids of phases)."""
    page = chromium.new_page(viewport=(300, 300))
    try:
        problems = open_viewer(page, served, width=VIEWER_PX)
        ours = decode_png(base64.b64decode(page.evaluate("() => window.viewerBlob()")))
        rests = page.evaluate(
            "() => window.viewerEvents.filter((e) => e.name === 'render' && e.detail.rest)"
            ".map((e) => e.detail.rest)"
        )
        assert rests == [2, 8, 26], rests
        url = f"{served.url}{served.document_url}/render.png?width={VIEWER_PX}&converged=true"
        png = httpx2.get(url, timeout=120)
        assert png.status_code == 200
        theirs = decode_png(png.content)
        assert ours.shape == theirs.shape == (VIEWER_PX, VIEWER_PX, 4)
        mean, p99 = _difference(ours / 255.0, theirs / 255.0)
        print(f"toBlob vs render.png: mean {mean:.3f}/255, p99 {p99:.2f}/255")  # noqa: T201
        assert mean <= 0.5 and p99 <= 4.0
        problems.check()
    finally:
        page.close()


def test_a_moving_frame_drawn_on_the_canvas_equals_the_kept_frame(
    chromium: Chromium, served: Served
) -> None:
    """A moving light's frame goes straight onto the canvas (no presented texture, no copy);
    toBlob() then draws the same lights into a kept texture: the two are the same image."""
    page = chromium.new_page(viewport=(300, 300))
    try:
        problems = open_viewer(page, served, width=VIEWER_PX, quality="quarter")
        on_screen = page.evaluate(
            """async () => {
          const viewer = document.querySelector('mock3d-viewer');
          const drawn = new Promise((resolve) =>
            viewer.addEventListener('render', (event) => resolve(event.detail), { once: true }));
          // as many lights as before (another count rebuilds the atlases: a kept frame)
          viewer.lights = viewer.lights.map((light) => (light.kind === 'point'
            ? { ...light, position: [30, 60, light.position[2]] }
            : { ...light, direction: [-light.direction[0], light.direction[1], light.direction[2]] }));
          await drawn;
          return viewer._session.relighter('quarter').onScreen;
        }"""
        )
        assert on_screen is True
        shown = _canvas(page)
        kept = decode_png(base64.b64decode(page.evaluate("() => window.viewerBlob()")))
        assert shown.shape == kept.shape == (VIEWER_PX, VIEWER_PX, 4)
        opaque = (shown[..., 3] == 255) & (kept[..., 3] == 255)
        assert opaque.mean() > 0.9
        delta = np.abs(shown.astype(int) - kept.astype(int))[opaque]
        assert delta.max() <= 1 and delta.mean() <= 0.1, (delta.max(), delta.mean())
        problems.check()
    finally:
        page.close()


def test_a_refinement_given_up_mid_pass_hands_back_its_targets(
    chromium: Chromium, served: Served
) -> None:
    """A light that moves while the frame at rest is refined gives up the refinement between
    two draws of one pass (passes.js *Steps), which holds targets of its own (the march's
    tile ceilings, the filtered heights): return() hands them back. Moved away and back at
    twelve points of the refinement, the frame at rest holds the targets it held before.
    Dropping Session.refine's return() fails it (tried: 38 and 60 targets more)."""
    page = chromium.new_page(viewport=(300, 300))
    try:
        problems = open_viewer(page, served, width=VIEWER_PX)
        held = page.evaluate(
            """async () => {
          const viewer = document.querySelector('mock3d-viewer');
          const lent = () => viewer._session.frame._owners.size;
          const frame = () => new Promise((resolve) => requestAnimationFrame(resolve));
          const home = viewer.lights;
          const away = home.map((light) => (light.kind === 'point'
            ? { ...light, position: [light.position[0] + 9, light.position[1], light.position[2]] }
            : light));
          // once away and back whole: every level's relighter then holds a frame
          viewer.lights = away;
          await viewer.renderConverged();
          viewer.lights = home;
          await viewer.renderConverged();
          const before = lent();
          const rested = () => new Promise((resolve) => setTimeout(resolve, 170));  // REST_MS
          for (let k = 1; k <= 12; k += 1) {
            viewer.lights = away;
            await rested();
            for (let i = 0; i < k; i += 1) await frame();  // k slices into the refinement
            viewer.lights = home;
            await rested();
            for (let i = 0; i < k; i += 1) await frame();
          }
          await viewer.renderConverged();
          return [before, lent()];
        }"""
        )
        assert held[0] > 0 and held[1] == held[0], held
        problems.check()
    finally:
        page.close()


def test_context_loss_recovers_and_renders_the_same_frame(
    chromium: Chromium, served: Served
) -> None:
    """A forced WEBGL_lose_context loss and restore: the viewer rebuilds and draws the same frame."""
    page = chromium.new_page(viewport=(300, 300))
    try:
        problems = open_viewer(page, served, width=VIEWER_PX)
        before = base64.b64decode(page.evaluate("() => window.viewerBlob()"))
        page.evaluate(
            """async () => {
          const { sharedRenderer } = await import('/static/viewer/renderer.js');
          const renderer = await sharedRenderer(location.href);
          const lose = renderer.loseContextExtension();
          const viewer = document.querySelector('mock3d-viewer');
          const lost = new Promise((resolve) => viewer.addEventListener('error', resolve, { once: true }));
          lose.loseContext();
          const event = await lost;
          if (event.detail.type !== 'webglcontextlost') throw new Error(event.detail.type);
          // restoring is allowed once the lost event's dispatch is over (a task later)
          await new Promise((resolve) => setTimeout(resolve, 0));
          lose.restoreContext();
          await new Promise((resolve) => setTimeout(resolve, 100));
        }"""
        )
        after = base64.b64decode(page.evaluate("() => window.viewerBlob()"))
        a, b = decode_png(before), decode_png(after)
        assert np.array_equal(a, b)
        problems.check()
    finally:
        page.close()


@pytest.fixture(scope="module")
def artifacts() -> Path:
    """Where screenshots go (git-ignored; CI keeps the folder)."""
    folder = Path(__file__).resolve().parents[2] / "artifacts" / "browser"
    folder.mkdir(parents=True, exist_ok=True)
    return folder
