"""The editor's pages: the start page ``/`` (new document, this browser's documents) and the
editor ``/edit/{id}``. Both are static shells around ES modules of ``web/editor/`` that talk
to the REST API with the edit token the browser keeps (``localStorage``); the server holds no
session, so the pages need no token to load and say so when the browser has none.
"""

from __future__ import annotations

from fastapi import APIRouter, Path
from fastapi.responses import HTMLResponse

from server.api.deps import ID_PATTERN
from server.api.errors import problems
from server.api.pages import editor_page, start_page

router = APIRouter(tags=["pages"])
HEADERS = {"Cache-Control": "no-cache", "Referrer-Policy": "no-referrer"}


@router.get("/", response_class=HTMLResponse)
def start() -> HTMLResponse:
    """The start page: "New document" and the documents this browser created."""
    return HTMLResponse(start_page(), headers=HEADERS)


@router.get("/edit/{document_id}", response_class=HTMLResponse, responses=problems(422))
def edit(document_id: str = Path(pattern=ID_PATTERN, max_length=64)) -> HTMLResponse:
    """The editor of one document (its edit token comes from the browser's storage)."""
    return HTMLResponse(editor_page(document_id), headers=HEADERS)
