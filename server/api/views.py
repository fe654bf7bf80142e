"""What routes share: turning stored records into responses, and committing edits."""

from __future__ import annotations

from fastapi import Response

from server.api.deps import etag
from server.api.schemas import DocumentPublic, DocumentSummary
from server.scene.model import Document
from server.storage.base import StoredDocument, Visibility
from server.storage.store import DocumentStore


def share_path(document_id: str) -> str:
    """The path of the document's share page."""
    return f"/d/{document_id}"


def public(record: StoredDocument) -> DocumentPublic:
    """The public view of a stored document (never its token digest)."""
    document = record.document
    return DocumentPublic(
        id=document.id,
        visibility=record.visibility,
        version=document.version,
        created_at=record.created_at,
        updated_at=record.updated_at,
        share_path=share_path(document.id),
        document=document,
    )


def summary(record: StoredDocument) -> DocumentSummary:
    """One line of a document list."""
    document = record.document
    return DocumentSummary(
        id=document.id,
        title=document.title,
        visibility=record.visibility,
        version=document.version,
        canvas=document.canvas,
        layers=len(document.layers),
        created_at=record.created_at,
        updated_at=record.updated_at,
    )


def commit(
    store: DocumentStore,
    record: StoredDocument,
    document: Document,
    response: Response,
    visibility: Visibility | None = None,
) -> StoredDocument:
    """Store ``document`` as the version after ``record``'s (412 if another write won)
    and put the new ETag on ``response``."""
    stored = store.replace(document, record.document.version, visibility or record.visibility)
    response.headers["ETag"] = etag(stored.document.version)
    return stored
