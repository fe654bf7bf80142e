"""The share page ``/d/{id}``: the server's render of a document, in HTML."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import HTMLResponse

from server.api.deps import ReadableDep, RendererDep, SettingsDep, StoreDep
from server.api.errors import READ_ERRORS
from server.api.pages import data_uri, share_page
from server.api.routes.renders import render_size

router = APIRouter(tags=["pages"])


@router.get("/d/{document_id}", response_class=HTMLResponse, responses=READ_ERRORS)
def share(
    record: ReadableDep, store: StoreDep, renderer: RendererDep, settings: SettingsDep
) -> HTMLResponse:
    """A document's share page (a private one only with its token)."""
    document = record.document
    api_path = f"/api/v1/documents/{document.id}"
    size = render_size(document, None, min(settings.max_render_px, 1024))
    if record.visibility == "private":
        # a browser would not send the token with an <img> request: inline the render
        key = (document.id, document.version, size, None)
        png = renderer.render_png(key, document, store.images(document), None, size)
        source = data_uri(png)
    else:
        source = f"{api_path}/render.png?width={size[0]}"
    headers = {"Cache-Control": "private, no-cache", "Referrer-Policy": "no-referrer"}
    return HTMLResponse(share_page(document, source, api_path), headers=headers)
