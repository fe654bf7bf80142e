"""The share page /d/{id} and the offline HTML export: the viewer, its controls, escaping."""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.assets import import_map, shader_programs
from server.api.esm import PREFIX, import_specifiers
from server.api.pages import EXPORT_CSP
from tests.api.helpers import API, add_dome, auth, create_document, painting_png

HOSTILE = "</script><script>alert(1)</script><b onmouseover=x>&'\""


class _Page(HTMLParser):
    """Every tag with its attributes, each script's text by its type, the text of textareas."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.scripts: list[tuple[dict[str, str | None], str]] = []
        self.textareas: list[str] = []
        self._open: tuple[str, dict[str, str | None]] | None = None
        self._text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        if tag in ("script", "textarea"):
            self._open, self._text = (tag, dict(attrs)), []

    def handle_data(self, data: str) -> None:
        if self._open is not None:
            self._text.append(data)

    def handle_endtag(self, tag: str) -> None:
        if self._open is not None and tag == self._open[0]:
            text = "".join(self._text)
            if tag == "script":
                self.scripts.append((self._open[1], text))
            else:
                self.textareas.append(text)
            self._open = None

    def all(self, tag: str, **attrs: str) -> list[dict[str, str | None]]:
        return [
            a for t, a in self.tags if t == tag and all(a.get(k) == v for k, v in attrs.items())
        ]

    def script(self, kind: str, id: str | None = None) -> str:
        found = [
            text
            for attrs, text in self.scripts
            if attrs.get("type") == kind and (id is None or attrs.get("id") == id)
        ]
        assert len(found) == 1, (kind, id, len(found))
        return found[0]


def _parse(html: str) -> _Page:
    page = _Page()
    page.feed(html)
    return page


@pytest.fixture
def document(client: TestClient) -> tuple[str, str]:
    """An unlisted document: a dome layer with a dark and a light painting, one light."""
    document_id, token = create_document(client, title="Dome")
    paintings = {
        "dark": painting_png(32, 32, (20, 20, 60)),
        "light": painting_png(32, 32, (250, 200, 90)),
    }
    assert add_dome(client, document_id, token, 1, **paintings).status_code == 201
    lights = {"lights": [{"kind": "point", "position": [6.0, 5.0, 40.0]}]}
    assert (
        client.put(
            f"{API}/documents/{document_id}/lights", headers=auth(token, 2), json=lights
        ).status_code
        == 200
    )
    return document_id, token


def _share(client: TestClient, document_id: str, **headers: str) -> _Page:
    response = client.get(f"/d/{document_id}", headers=headers)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    return _parse(response.text)


def test_share_page_has_the_viewer_with_src_and_poster(client, document):
    """The page is a <mock3d-viewer> of the document's URL whose poster is the server's render."""
    document_id, _ = document
    page = _share(client, document_id)
    [viewer] = page.all("mock3d-viewer")
    assert viewer["src"] == f"{API}/documents/{document_id}"
    poster = str(viewer["poster"])
    assert poster.startswith(f"{API}/documents/{document_id}/render.png?width=")
    render = client.get(poster)
    assert render.status_code == 200 and render.headers["content-type"] == "image/png"
    assert page.all("img", **{"class": "render", "src": poster})  # shown before the element runs


def test_share_page_import_map_and_modules(client, document):
    """An inline import map (the viewer's) comes first; the module script loads the element,
    the page's wiring and its "make an editable copy" from /static, and those are served."""
    page = _share(client, document[0])
    assert json.loads(page.script("importmap")) == import_map()
    boot = page.script("module")
    modules = re.findall(r"from '([^']+)'|import '([^']+)'", boot)
    paths = sorted(a or b for a, b in modules)
    assert paths == [
        "/static/editor/copy.js",
        "/static/viewer/element.js",
        "/static/viewer/share.js",
    ]
    for path in [*paths, "/static/viewer/share.css", "/static/viewer/fragment.js"]:
        assert client.get(path).status_code == 200, path
    assert page.all("link", rel="stylesheet", href="/static/viewer/share.css")
    kinds = [attrs.get("type") for attrs, _ in page.scripts]
    assert kinds.index("importmap") < kinds.index("module")


def test_share_page_effect_toggles_are_labelled_checkboxes(client, document):
    """Five effect checkboxes, each inside its label, start as the document's settings."""
    page = _share(client, document[0])
    boxes = page.all("input", name="effect")
    assert [box["value"] for box in boxes] == [
        "shadows",
        "ao",
        "specular",
        "reflection",
        "refraction",
    ]
    assert all(box["type"] == "checkbox" for box in boxes)
    checked = {box["value"]: "checked" in box for box in boxes}
    assert checked == {
        "shadows": True,
        "ao": False,
        "specular": True,
        "reflection": True,
        "refraction": True,
    }
    html = client.get(f"/d/{document[0]}").text
    for label in [
        "Shadows",
        "Ambient occlusion",
        "Specular highlights",
        "Reflection",
        "Refraction",
    ]:
        assert re.search(
            rf'<label><input type="checkbox" name="effect"[^>]*> {label}</label>', html
        ), label


def test_share_page_inspect_menu_lists_views_and_channels(client, document):
    """The labelled "Inspect" select offers each view and each channel of each layer."""
    document_id, _ = document
    html = client.get(f"/d/{document_id}").text
    assert '<label for="inspect">Inspect</label>' in html
    values = re.findall(r'<option value="([^"]+)">', html)
    assert values == [
        "none",
        "field",
        "arrows",
        "heights",
        "shadows",
        "ao",
        "channel:dome:dark",
        "channel:dome:light",
        "channel:dome:shape",
    ]
    assert '<optgroup label="Layer Dome">' in html


def test_share_page_light_readout(client, document):
    """Each light has a row with a labelled checkbox and where it is."""
    html = client.get(f"/d/{document[0]}").text
    assert 'id="lights"' in html and "Light 1 (point)" in html
    assert "x 6, y 5, z 40 px" in html


def test_share_page_embed_snippet(client, document):
    """The embed code names this server's element module, its import map and the element."""
    document_id, _ = document
    page = _share(client, document_id)
    [snippet] = page.textareas
    [area] = page.all("textarea", id="embed-code")
    assert "readonly" in area
    assert page.all("button", id="copy-embed")
    origin = "http://testserver"
    assert f'<script type="module" src="{origin}/static/viewer/element.js"></script>' in snippet
    imports = json.loads(snippet.split('<script type="importmap">')[1].split("</script>")[0])
    assert imports == {"imports": {k: origin + v for k, v in import_map()["imports"].items()}}
    [element] = _parse(snippet).all("mock3d-viewer")
    assert element["src"] == f"{origin}{API}/documents/{document_id}"
    assert str(element["poster"]).startswith(f"{origin}{API}/documents/{document_id}/render.png")


def test_share_page_download_links(client, document):
    """The bundle, the offline HTML and the PNG render are linked, and each downloads."""
    document_id, _ = document
    page = _share(client, document_id)
    links = {str(a["href"]) for a in page.all("a") if a.get("download")}
    base = f"{API}/documents/{document_id}"
    assert {f"{base}/export.mock3d", f"{base}/export.html"} <= links
    assert any(link.startswith(f"{base}/render.png") for link in links)
    for link in links:
        assert client.get(link).status_code == 200, link


def test_share_page_escapes_the_title(client, document):
    """A title with markup shows as text: in the heading, the alt text and the embed code."""
    document_id, token = document
    patched = client.patch(
        f"{API}/documents/{document_id}", headers=auth(token, 3), json={"title": HOSTILE}
    )
    assert patched.status_code == 200
    html = client.get(f"/d/{document_id}").text
    assert "<script>alert(1)" not in html and "<b onmouseover" not in html
    assert "&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert html.count("</script>") == len(re.findall(r"<script[ >]", html))
    page = _parse(html)
    assert page.all("mock3d-viewer")[0]["alt"] == f"{HOSTILE}: a relightable image"
    [element] = _parse(page.textareas[0]).all("mock3d-viewer")  # escaped twice: once per page
    assert element["alt"] == f"{HOSTILE}: a relightable image"


def test_private_share_page_inlines_the_document(client):
    """A private page has no src (a browser sends no token): it carries the document and
    every image (base64 PNG) for viewer.load, offers no embed and links no download."""
    document_id, token = create_document(client, visibility="private")
    assert add_dome(client, document_id, token, 1).status_code == 201
    page = _share(client, document_id, Authorization=f"Bearer {token}")
    [viewer] = page.all("mock3d-viewer")
    assert "src" not in viewer and str(viewer["poster"]).startswith("data:image/png;base64,")
    payload = json.loads(page.script("application/json", "mock3d-payload"))
    shape = client.get(
        f"{API}/documents/{document_id}/layers/dome/channels/shape", headers=auth(token)
    )
    key = payload["document"]["layers"][0]["channels"]["shape"]
    assert base64.b64decode(payload["images"][key]) == shape.content
    assert page.textareas == [] and not [a for a in page.all("a") if a.get("download")]


def _export(client: TestClient, document_id: str) -> tuple[str, _Page]:
    response = client.get(f"{API}/documents/{document_id}/export.html")
    assert response.status_code == 200
    return response.text, _parse(response.text)


def _modules(page: _Page) -> dict[str, str]:
    imports: dict[str, str] = json.loads(page.script("importmap"))["imports"]
    assert imports and all(url.startswith("data:text/javascript;") for url in imports.values())
    return {key: base64.b64decode(url.split(",", 1)[1]).decode() for key, url in imports.items()}


def test_export_is_one_file_with_no_url_but_data(client, document):
    """Nothing in the export refers to another file: every src/href is data: (or #in-page)."""
    html, page = _export(client, document[0])
    urls = [v for _, attrs in page.tags for k, v in attrs.items() if k in ("src", "href", "poster")]
    assert urls and all(str(url).startswith(("data:", "#")) for url in urls), urls
    assert not re.search(r"\b(?:src|href)=\"?(?:https?:|//|/|\.)", html)
    assert page.all("meta", **{"http-equiv": "Content-Security-Policy", "content": EXPORT_CSP})
    assert "connect-src 'none'" in EXPORT_CSP and "default-src 'none'" in EXPORT_CSP


def test_export_carries_every_image_and_the_shaders(client, document):
    """The payload holds the document and each of its images; the shaders are inlined for
    window.MOCK3D_SHADERS."""
    document_id, _ = document
    _, page = _export(client, document_id)
    payload = json.loads(page.script("application/json", "mock3d-payload"))
    channels = payload["document"]["layers"][0]["channels"]
    assert sorted(channels) == ["dark", "light", "shape"]
    for kind, key in channels.items():
        stored = client.get(f"{API}/documents/{document_id}/layers/dome/channels/{kind}")
        assert base64.b64decode(payload["images"][key]) == stored.content, kind
    assert json.loads(page.script("application/json", "mock3d-shaders")) == shader_programs()
    classic = [text for attrs, text in page.scripts if "type" not in attrs]
    assert classic == [
        "window.MOCK3D_SHADERS = JSON.parse(document.getElementById('mock3d-shaders').textContent);"
    ]


def test_export_import_map_closes_over_the_viewer(client, document):
    """The import map holds the element and its whole module graph: every specifier of every
    inlined module is a key of the map (nothing relative, nothing fetched)."""
    _, page = _export(client, document[0])
    modules = _modules(page)
    for entry in (
        "viewer/element.js",
        "viewer/share.js",
        "viewer/inspect.js",
        "viewer/fragment.js",
    ):
        assert f"{PREFIX}web/{entry}" in modules, entry
    for name, text in modules.items():
        for _, _, specifier in import_specifiers(text):
            assert specifier in modules, (name, specifier)
            assert specifier.startswith(PREFIX), (name, specifier)
    boot = page.script("module")
    assert "import '@mock3d/web/viewer/element.js';" in boot


def test_export_escapes_the_title(client, document):
    """A title that tries to close the script and open another stays text everywhere."""
    document_id, token = document
    patched = client.patch(
        f"{API}/documents/{document_id}", headers=auth(token, 3), json={"title": HOSTILE}
    )
    assert patched.status_code == 200
    html, page = _export(client, document_id)
    assert "<script>alert(1)" not in html and "<b onmouseover" not in html
    assert html.count("</script>") == len(re.findall(r"<script[ >]", html))
    payload: dict[str, Any] = json.loads(page.script("application/json", "mock3d-payload"))
    assert payload["document"]["title"] == HOSTILE  # intact inside the JSON, as \u003c escapes
    assert '<h1 id="title">&lt;/script&gt;&lt;script&gt;alert(1)' in html
