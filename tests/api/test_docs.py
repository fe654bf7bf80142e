"""/api/v1/docs works offline: Swagger UI's files come from this server, not a CDN."""

from __future__ import annotations

import re

import pytest
from swagger_ui_bundle import swagger_ui_path

from tests.api.helpers import API, assert_problem


@pytest.fixture
def database_url() -> None:
    """SQLite only: these routes never read the store (docs/conventions.md, "Tests on
    both back ends")."""
    return None


MEDIA = {".js": "text/javascript", ".css": "text/css", ".png": "image/png"}


def test_docs_page_references_nothing_off_this_server(client):
    """The page names no http(s) URL, and every file it names is served here."""
    page = client.get(f"{API}/docs")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert not re.search(r"https?://", page.text), page.text
    assert "cdn" not in page.text.lower()
    urls = re.findall(r'(?:src|href)="([^"]+)"', page.text)
    assert len(urls) == 3 and all(url.startswith(f"{API}/docs/assets/") for url in urls)
    for url in urls:
        response = client.get(url)
        assert response.status_code == 200, url
        media = MEDIA[url[url.rindex(".") :]]
        assert response.headers["content-type"].startswith(media), (url, response.headers)
        assert response.content == (swagger_ui_path / url.rsplit("/", 1)[1]).read_bytes()
    script = client.get(next(url for url in urls if url.endswith(".js"))).text
    assert "SwaggerUIBundle" in script


def test_docs_page_loads_this_servers_openapi(client):
    """The page points Swagger UI at /api/v1/openapi.json, which is OpenAPI 3.1."""
    page = client.get(f"{API}/docs").text
    assert f"url: '{API}/openapi.json'" in page
    assert client.get(f"{API}/openapi.json").json()["openapi"].startswith("3.1")


def test_bundled_swagger_ui_renders_openapi_3_1():
    """The package carries Swagger UI 5 or later: 4.x refuses every openapi but 3.0.x."""
    major = int(re.fullmatch(r"swagger-ui-(\d+)\.\d+\.\d+", swagger_ui_path.name).group(1))
    assert major >= 5


def test_docs_assets_revalidate_and_refuse_other_names(client):
    """Assets carry a strong ETag (304 on If-None-Match); other names are 404 problems."""
    url = f"{API}/docs/assets/swagger-ui.css"
    tag = client.get(url).headers["ETag"]
    again = client.get(url, headers={"If-None-Match": tag})
    assert again.status_code == 304 and again.headers["ETag"] == tag
    for name in ("index.html", "swagger-ui-bundle.js.map", "..%2F__init__.py"):
        assert_problem(client.get(f"{API}/docs/assets/{name}"), 404)
