"""Lights: read and replace the document's list of lights."""

from __future__ import annotations

from fastapi import APIRouter, Response

from server.api.deps import ReadableDep, StoreDep, WritableDep, etag
from server.api.edits import set_lights
from server.api.errors import READ_ERRORS, WRITE_ERRORS
from server.api.schemas import LightsPublic
from server.api.views import commit

router = APIRouter(prefix="/documents/{document_id}/lights", tags=["lights"])


@router.get("", responses=READ_ERRORS)
def read_lights(record: ReadableDep, response: Response) -> LightsPublic:
    """The document's lights."""
    response.headers["ETag"] = etag(record.document.version)
    return LightsPublic(lights=record.document.lights)


@router.put("", responses=WRITE_ERRORS)
def replace_lights(
    body: LightsPublic, record: WritableDep, store: StoreDep, response: Response
) -> LightsPublic:
    """Replace the lights (point lights in canvas pixels; directions toward the light)."""
    stored = commit(store, record, set_lights(record.document, body.lights), response)
    return LightsPublic(lights=stored.document.lights)
