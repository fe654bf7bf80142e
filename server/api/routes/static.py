"""Static files on the API's origin: the viewer (``web/``) and the npm modules it imports."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Header
from fastapi.responses import Response

from server.api.assets import CONTENT_TYPES, Asset, not_modified, static_asset, vendor_asset
from server.api.errors import ApiProblem, Responses, problems

router = APIRouter(prefix="/static", tags=["static"])

IfNoneMatch = Annotated[
    str | None, Header(alias="If-None-Match", description="an ETag of an earlier answer")
]
NOT_MODIFIED: Responses = {304: {"description": "not modified: If-None-Match names the ETag"}}
FILE: Responses = {
    200: {
        "description": "the file",
        "content": {t: {} for t in sorted(set(CONTENT_TYPES.values()))},
    },
    **NOT_MODIFIED,
    **problems(404, 422),
}


def conditional(asset: Asset, if_none_match: str | None) -> Response:
    """``asset`` with its ETag, or a 304 when ``If-None-Match`` already names it; browsers
    revalidate every time (the URLs carry no version)."""
    headers = {"ETag": asset.etag, "Cache-Control": "no-cache"}
    if not_modified(if_none_match, asset.etag):
        return Response(status_code=304, headers=headers)
    return Response(asset.body, media_type=asset.media_type, headers=headers)


def _missing(path: str) -> ApiProblem:
    return ApiProblem(404, "not-found", f"no static file {path!r}", field="path.path")


@router.get("/vendor/{path:path}", response_class=Response, responses=FILE)
def vendor_module(path: str, if_none_match: IfNoneMatch = None) -> Response:
    """An ES module of an npm package the viewer imports (``/static/vendor/fflate/...``)."""
    asset = vendor_asset(path)
    if asset is None:
        raise _missing(f"vendor/{path}")
    return conditional(asset, if_none_match)


@router.get("/{path:path}", response_class=Response, responses=FILE)
def static_file(path: str, if_none_match: IfNoneMatch = None) -> Response:
    """A file of the viewer (``web/``; not its shaders, which ``/api/v1/shaders`` serves)."""
    asset = static_asset(path)
    if asset is None:
        raise _missing(path)
    return conditional(asset, if_none_match)
