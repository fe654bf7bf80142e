"""Documents: create, list your own, read, change, delete."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Response, status

from server.api.deps import (
    OwnerDep,
    ReadableDep,
    StoreDep,
    TokenDep,
    WritableDep,
    check_api_key,
    etag,
    require_owner,
)
from server.api.edits import update_document
from server.api.errors import READ_ERRORS, WRITE_ERRORS, problems
from server.api.schemas import (
    DocumentCreate,
    DocumentCreated,
    DocumentPublic,
    DocumentsPublic,
    DocumentUpdate,
)
from server.api.security import new_document_id, new_token, token_digest
from server.api.views import commit, public, summary
from server.scene.model import Document
from server.storage.base import Visibility
from server.storage.store import DocumentStore

router = APIRouter(prefix="/documents", tags=["documents"])


def issue(
    store: DocumentStore,
    document: Document,
    visibility: Visibility,
    token: str | None,
    response: Response,
) -> DocumentCreated:
    """Store a new document for the holder of ``token`` (a fresh token if None)."""
    token = token or new_token()
    record = store.create(document, visibility, token_digest(token))
    response.headers["ETag"] = etag(record.document.version)
    response.headers["Location"] = f"/api/v1/documents/{record.document.id}"
    return DocumentCreated(**public(record).model_dump(), edit_token=token)


def optional_owner(token: TokenDep, store: StoreDep) -> str | None:
    """The caller's edit token if they sent one (it must be valid), else None."""
    if token is None:
        return None
    require_owner(token, store)
    return token


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    dependencies=[Depends(check_api_key)],
    responses=problems(401, 403, 422),
)
def create_document(
    body: DocumentCreate,
    store: StoreDep,
    response: Response,
    token: Annotated[str | None, Depends(optional_owner)],
) -> DocumentCreated:
    """Create a document; the edit token is in this response only (send a token to reuse it)."""
    fields = body.model_dump(exclude={"visibility"})
    document = Document.model_validate({**fields, "id": new_document_id()})
    return issue(store, document, body.visibility, token, response)


@router.get("", responses=problems(401, 422))
def list_documents(
    owner: OwnerDep,
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=100)] = 20,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> DocumentsPublic:
    """The documents of the edit token sent, newest first."""
    records, count = store.list_owned(owner, limit, offset)
    return DocumentsPublic(data=[summary(r) for r in records], count=count)


@router.get("/{document_id}", responses=READ_ERRORS)
def read_document(record: ReadableDep, response: Response) -> DocumentPublic:
    """A document; its ETag is its version."""
    response.headers["ETag"] = etag(record.document.version)
    return public(record)


@router.patch("/{document_id}", responses=WRITE_ERRORS)
def update(
    body: DocumentUpdate, record: WritableDep, store: StoreDep, response: Response
) -> DocumentPublic:
    """Change the fields given (nested settings merge field by field)."""
    document = update_document(record.document, body)
    visibility = body.visibility or record.visibility
    return public(commit(store, record, document, response, visibility))


@router.delete("/{document_id}", status_code=status.HTTP_204_NO_CONTENT, responses=WRITE_ERRORS)
def delete_document(record: WritableDep, store: StoreDep) -> Response:
    """Delete a document and, once no document uses them, its images."""
    store.delete(record.document.id, record.document.version)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
