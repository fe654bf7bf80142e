"""The storage interfaces: metadata and blobs, each replaceable on its own.

The embedded default keeps metadata in SQLite (:mod:`server.storage.sqlite`) and images
in a content-addressed folder (:mod:`server.storage.blobs`); metadata can live in
PostgreSQL instead (:mod:`server.storage.postgres`). A deployment can put blobs in
S3-compatible object storage by implementing :class:`BlobStore`;
:class:`~server.storage.store.DocumentStore` only ever talks to these two protocols.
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


class QuotaExceededError(StorageError):
    """A write that would pass one of the instance's :class:`Quotas` (``quota`` names the
    field, ``limit`` its value); nothing was written."""

    def __init__(self, quota: str, limit: int, detail: str) -> None:
        super().__init__(detail)
        self.quota = quota
        self.limit = limit


@dataclass(frozen=True)
class Quotas:
    """What one instance allows (None: no limit): documents per edit token, the bytes of
    a document's stored images (each distinct blob once), and layers per document."""

    max_documents_per_token: int | None = None
    max_document_bytes: int | None = None
    max_layers: int | None = None


class BlobNotFoundError(StorageError, KeyError):
    """No blob is stored under this key."""


class DatabaseUnavailableError(StorageError):
    """The database cannot be reached or refused the connection (the message says which
    database and why, never a password)."""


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

    def size(self, key: str) -> int:
        """The byte length of the blob under ``key``; raises :class:`BlobNotFoundError`."""
        ...

    def keys_older_than(self, age_s: float) -> Iterator[str]:
        """Keys last put at least ``age_s`` seconds ago (candidates for collection)."""
        ...

    def delete_if_older(self, key: str, age_s: float) -> bool:
        """Delete ``key`` if it was last put at least ``age_s`` seconds ago, atomically
        with respect to :meth:`put` in any process; return whether it was deleted."""
        ...

    def clear_temporary(self, age_s: float) -> int:
        """Remove what interrupted writes left, once ``age_s`` old; return how many."""
        ...


class MetadataStore(Protocol):
    """Documents, layers, channels and lights, with optimistic concurrency on versions.

    ``replace`` and ``delete`` compare and swap the version atomically, across every
    process that shares the database: no process trusts a version it read earlier.
    """

    kind: str  # "sqlite" or "postgresql": what /health reports

    def migrate(self) -> int:
        """Bring the schema to the latest version (waiting for another process that is
        migrating); return it. Raises ``SchemaTooNewError`` for a newer database."""
        ...

    def ping(self) -> None:
        """Raise if the database cannot answer a query now."""
        ...

    def create(self, record: StoredDocument, max_documents: int | None = None) -> None:
        """Insert a new document (its owner is created if new); raises
        :class:`QuotaExceededError` if the owner already has ``max_documents``, counted
        in the insert's own transaction under a lock on the owner's row."""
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
