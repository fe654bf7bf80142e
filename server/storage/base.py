"""The storage interfaces: metadata and blobs, each replaceable on its own.

The embedded default keeps metadata in SQLite (:mod:`server.storage.sqlite`) and images
in a content-addressed folder (:mod:`server.storage.blobs`). A deployment can put blobs
in S3-compatible object storage and metadata in PostgreSQL by implementing these two
protocols; :class:`~server.storage.store.DocumentStore` only ever talks to them.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal, Protocol

from server.scene.model import Document

Visibility = Literal["unlisted", "private"]
VISIBILITIES: tuple[str, ...] = ("unlisted", "private")


class StorageError(Exception):
    """Base class of the store's own errors (never a user's bad input)."""


class DocumentNotFoundError(StorageError, KeyError):
    """No document has this id (or it was deleted)."""


class StaleVersionError(StorageError):
    """A write expected a version that is no longer the document's current one."""

    def __init__(self, document_id: str, expected: int, current: int) -> None:
        super().__init__(f"document {document_id!r} is at version {current}, not {expected}")
        self.expected = expected
        self.current = current


class BlobNotFoundError(StorageError, KeyError):
    """No blob is stored under this key."""


@dataclass(frozen=True)
class StoredDocument:
    """A document as stored: the model (its ``version`` is the stored one) and its access.

    ``owner`` is the SHA-256 hex digest of the edit token, never the token itself.
    Times are seconds since the epoch.
    """

    document: Document
    visibility: Visibility
    owner: str
    created_at: float
    updated_at: float


class BlobStore(Protocol):
    """Immutable bytes addressed by the SHA-256 hex digest of their content."""

    def put(self, data: bytes) -> str:
        """Store ``data`` durably (once, however often it is put); return its key."""
        ...

    def get(self, key: str) -> bytes:
        """The bytes under ``key``; raises :class:`BlobNotFoundError`."""
        ...

    def exists(self, key: str) -> bool:
        """Whether ``key`` is stored."""
        ...

    def keys_older_than(self, age_s: float) -> Iterator[str]:
        """Keys last put at least ``age_s`` seconds ago (candidates for collection)."""
        ...

    def delete_if_older(self, key: str, age_s: float) -> bool:
        """Delete ``key`` if it was last put at least ``age_s`` seconds ago, atomically
        with respect to :meth:`put`; return whether it was deleted."""
        ...


class MetadataStore(Protocol):
    """Documents, layers, channels and lights, with optimistic concurrency on versions."""

    def create(self, record: StoredDocument) -> None:
        """Insert a new document (its owner is created if new)."""
        ...

    def get(self, document_id: str) -> StoredDocument:
        """The current document; raises :class:`DocumentNotFoundError`."""
        ...

    def replace(
        self, document: Document, expected_version: int, visibility: Visibility
    ) -> StoredDocument:
        """Store ``document`` at ``expected_version + 1`` if the current version is
        ``expected_version``, all or nothing; raises :class:`StaleVersionError` or
        :class:`DocumentNotFoundError`."""
        ...

    def delete(self, document_id: str, expected_version: int) -> None:
        """Delete the document if its version is ``expected_version``."""
        ...

    def list_owned(self, owner: str, limit: int, offset: int) -> tuple[list[StoredDocument], int]:
        """One page of the owner's documents, newest first, and the owner's total count."""
        ...

    def owner_exists(self, owner: str) -> bool:
        """Whether an edit token with this digest was ever issued here."""
        ...

    def referenced_blobs(self) -> set[str]:
        """Every blob key any stored document references."""
        ...

    def close(self) -> None:
        """Release connections."""
        ...
