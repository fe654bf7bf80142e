"""The user story of issue 5, end to end against the real app and a temporary folder."""

from __future__ import annotations

import io
import re
import zipfile
from html.parser import HTMLParser

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.storage.bundle import read_bundle
from server.storage.codecs import decode_png
from tests.api.helpers import API, auth, painting_png, shape_png

LIGHTS = {
    "lights": [
        {"kind": "point", "position": [6.0, 5.0, 40.0], "color": [1.0, 0.9, 0.8]},
        {"kind": "directional", "direction": [0.8, 0.1, 0.6], "intensity": 0.4},
    ]
}


class _Links(HTMLParser):
    """Every URL-valued attribute of every tag."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        names = {"src", "href", "action", "srcset", "poster", "data"}
        self.urls += [value or "" for name, value in attrs if name in names]


def _urls(html: str) -> list[str]:
    parser = _Links()
    parser.feed(html)
    return parser.urls


def _story(client: TestClient) -> tuple[str, str, bytes]:
    """create → shape map → two paintings → lights → render; return id, token, PNG."""
    created = client.post(
        f"{API}/documents",
        json={"title": "Story", "canvas": {"width": 48, "height": 40}, "ambient": 0.1},
    )
    assert created.status_code == 201
    document_id, token = created.json()["id"], created.json()["edit_token"]
    assert created.headers["etag"] == '"1"'
    layer = client.post(
        f"{API}/documents/{document_id}/layers",
        headers=auth(token, 1),
        files={"shape": ("dome.png", shape_png(32))},
        data={"id": "dome", "name": "Dome"},
    )
    assert layer.status_code == 201, layer.text
    paintings = client.post(
        f"{API}/documents/{document_id}/layers/dome/channels",
        headers=auth(token, 2),
        files={
            "dark": ("dark.png", painting_png(16, 16, (30, 20, 60))),
            "light": ("light.png", painting_png(64, 64, (250, 200, 120))),
        },
    )
    assert paintings.status_code == 200, paintings.text
    assert sorted(paintings.json()["channels"]) == ["dark", "light", "shape"]
    placed = client.patch(
        f"{API}/documents/{document_id}/layers/dome",
        headers=auth(token, 3),
        json={"placement": {"x": 8.0, "y": 4.0}, "material": {"specular": 0.3}},
    )
    assert placed.status_code == 200, placed.text
    lit = client.put(f"{API}/documents/{document_id}/lights", headers=auth(token, 4), json=LIGHTS)
    assert lit.status_code == 200 and lit.headers["etag"] == '"5"'
    render = client.get(f"{API}/documents/{document_id}/render.png")
    assert render.status_code == 200 and render.headers["content-type"] == "image/png"
    return document_id, token, render.content


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_story_export_import_renders_the_same_pixels(settings, backend):
    """Create, upload, light, render, export .mock3d, import: both render the same pixels."""
    with TestClient(create_app(settings.model_copy(update={"render_backend": backend}))) as client:
        document_id, _, original = _story(client)
        pixels = decode_png(original)
        assert pixels.shape == (40, 48, 4) and pixels.dtype == np.uint8
        assert len(np.unique(pixels.reshape(-1, 4), axis=0)) > 10  # lit, shaded, not blank
        bundle = client.get(f"{API}/documents/{document_id}/export.mock3d")
        assert bundle.status_code == 200 and bundle.headers["content-type"] == "application/zip"
        imported = client.post(
            f"{API}/documents/import", files={"file": ("story.mock3d", bundle.content)}
        )
        assert imported.status_code == 201, imported.text
        new_id = imported.json()["id"]
        assert new_id != document_id and imported.json()["edit_token"]
        again = client.get(f"{API}/documents/{new_id}/render.png")
        assert again.status_code == 200
        np.testing.assert_array_equal(decode_png(again.content), pixels)


def test_story_export_is_lossless(client):
    """The exported bundle holds the document and its images exactly (16-bit stays 16-bit)."""
    document_id, _, _ = _story(client)
    document = client.get(f"{API}/documents/{document_id}").json()["document"]
    bundle = client.get(f"{API}/documents/{document_id}/export.mock3d").content
    read, images = read_bundle(bundle)
    assert read.model_dump(mode="json") == document
    shape_key = read.layers[0].channels["shape"]
    download = client.get(f"{API}/documents/{document_id}/layers/dome/channels/shape")
    assert download.status_code == 200
    np.testing.assert_array_equal(decode_png(download.content), images[shape_key])
    assert zipfile.ZipFile(io.BytesIO(bundle)).namelist()[0] == "document.json"


def test_story_html_export_is_offline_and_escaped(client):
    """The HTML export inlines everything (no URL but data:) and escapes the title."""
    document_id, token, _ = _story(client)
    hostile = '</script><img src=x onerror=alert(1)>"&'
    patched = client.patch(
        f"{API}/documents/{document_id}", headers=auth(token, 5), json={"title": hostile}
    )
    assert patched.status_code == 200
    page = client.get(f"{API}/documents/{document_id}/export.html")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    html = page.text
    assert hostile not in html and "<img src=x" not in html
    assert "&lt;/script&gt;&lt;img src=x onerror=alert(1)&gt;" in html  # the <h1>, escaped
    assert html.count("</script>") == len(re.findall(r"<script[ >]", html))  # none injected
    urls = _urls(html)
    # data: URIs, and in-page links (#controls), which request nothing
    assert urls and all(url.startswith(("data:", "#")) for url in urls), urls
    assert "default-src 'none'" in html
    assert not re.search(r"(?:https?|wss?|ftp):", html)  # base64 has no colon


def test_story_share_page_shows_the_render(client):
    """/d/{id} is an HTML page whose image is the server's render of the document."""
    document_id, _, _ = _story(client)
    page = client.get(f"/d/{document_id}")
    assert page.status_code == 200 and "Story" in page.text
    source = re.search(r'<img class="render" src="([^"]+)"', page.text)
    assert source is not None
    image = client.get(source.group(1).replace("&amp;", "&"))
    assert image.status_code == 200 and image.headers["content-type"] == "image/png"
