"""The shaders for the browser: every program the renderer uses, assembled for WebGL2."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from server.api.assets import shader_asset
from server.api.errors import Responses, problems
from server.api.routes.static import NOT_MODIFIED, IfNoneMatch, conditional

router = APIRouter(tags=["shaders"])

PROGRAMS: Responses = {
    200: {"description": "the programs", "content": {"application/json": {}}},
    **NOT_MODIFIED,
    **problems(422),
}


@router.get("/shaders", response_class=Response, responses=PROGRAMS)
def shaders(if_none_match: IfNoneMatch = None) -> Response:
    """Every program's vertex and fragment text for ``webgl2``, its source files, uniforms
    and the vertices a draw takes: ``{"programs": {name: {"vertex", "fragment", "files",
    "uniforms", "vertices"}}}`` (strong ETag)."""
    return conditional(shader_asset(), if_none_match)
