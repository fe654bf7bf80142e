"""The share page ``/d/{id}``: the browser viewer of a document, around the server's render."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

from server.api.deps import ReadableDep, RendererDep, SettingsDep, StoreDep
from server.api.errors import READ_ERRORS
from server.api.pages import Share, data_uri, share_page
from server.api.routes.renders import render_size

router = APIRouter(tags=["pages"])


@router.get("/d/{document_id}", response_class=HTMLResponse, responses=READ_ERRORS)
def share(
    request: Request,
    record: ReadableDep,
    store: StoreDep,
    renderer: RendererDep,
    settings: SettingsDep,
) -> HTMLResponse:
    """A document's share page (a private one only with its token)."""
    document = record.document
    api_path = f"/api/v1/documents/{document.id}"
    size = render_size(document, None, min(settings.max_render_px, 1024))
    private = record.visibility == "private"
    images = None
    if private:
        # a browser sends no token with an <img> or the viewer's fetch: inline the render,
        # the document and its images
        key = (document.id, document.version, size, None)
        poster = data_uri(renderer.render_png(key, document, store.images(document), None, size))
        images = {key: store.image_bytes(key) for key in sorted(document.image_keys())}
    else:
        poster = f"{api_path}/render.png?width={size[0]}"
    origin = str(request.base_url).rstrip("/")
    page = share_page(document, Share(api_path, poster, origin, private), images)
    headers = {"Cache-Control": "private, no-cache", "Referrer-Policy": "no-referrer"}
    return HTMLResponse(page, headers=headers)
