"""The API docs page, ``/api/v1/docs``: Swagger UI served from this server, so it works offline.

Its script, stylesheet and icon come from the ``swagger-ui-bundle-v2`` package (Swagger UI
5, which renders the OpenAPI 3.1 that FastAPI writes; the ``swagger-ui-bundle`` package
still ships Swagger UI 4, which refuses any ``openapi`` but 3.0.x) under
``/api/v1/docs/assets/``, never from a CDN.
"""

from __future__ import annotations

import functools
import hashlib
from typing import Annotated

from fastapi import APIRouter, Header, Request, Response
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from swagger_ui_bundle import swagger_ui_path

from server.api.assets import JAVASCRIPT, Asset
from server.api.errors import ApiProblem
from server.api.routes.static import conditional

router = APIRouter(include_in_schema=False)

#: the files of the package the page uses, by name, with their media types
DOCS_ASSETS = {
    "swagger-ui-bundle.js": JAVASCRIPT,
    "swagger-ui.css": "text/css; charset=utf-8",
    "favicon-32x32.png": "image/png",
}


@functools.cache
def docs_asset(name: str) -> Asset:
    """One of :data:`DOCS_ASSETS` as served (read and hashed once)."""
    body = (swagger_ui_path / name).read_bytes()
    return Asset(body, DOCS_ASSETS[name], f'"{hashlib.sha256(body).hexdigest()[:32]}"')


@router.get("/docs")
def docs_page(request: Request) -> HTMLResponse:
    """Swagger UI on this API's OpenAPI document, every asset from this server."""
    root = request.scope.get("root_path", "").rstrip("/")

    def asset(name: str) -> str:
        return request.url_for("docs_file", name=name).path  # a path: no host in the page

    return get_swagger_ui_html(
        openapi_url=f"{root}{request.app.openapi_url}",
        title=f"{request.app.title} – API",
        swagger_js_url=asset("swagger-ui-bundle.js"),
        swagger_css_url=asset("swagger-ui.css"),
        swagger_favicon_url=asset("favicon-32x32.png"),
    )


@router.get("/docs/assets/{name}")
def docs_file(
    name: str,
    if_none_match: Annotated[str | None, Header(alias="If-None-Match")] = None,
) -> Response:
    """A Swagger UI file of :data:`DOCS_ASSETS` (strong ETag, revalidated)."""
    if name not in DOCS_ASSETS:
        raise ApiProblem(404, "not-found", f"no docs file {name!r}", field="path.name")
    return conditional(docs_asset(name), if_none_match)
