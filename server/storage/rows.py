"""A document as rows and back: the SQL both metadata stores share.

A document is spread over rows (document, layers, channels, images, lights) and
reassembled and validated on read. Writes are compare-and-swap on the version,
``UPDATE … WHERE id = ? AND version = ?``: the row count says whether this write won.
The functions here run inside a transaction the caller opened; how transactions are
opened, and how they are isolated, is each back end's own business
(:mod:`server.storage.sqlite`, :mod:`server.storage.postgres`).

Queries use ``?`` placeholders (SQLite's); the PostgreSQL store turns them into ``%s``.
No query holds a literal ``?`` or ``%``.
"""

from __future__ import annotations

import abc
import contextlib
import json
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, Protocol, cast

from pydantic import ValidationError

from server.scene.model import Document
from server.storage.base import (
    DocumentNotFoundError,
    QuotaExceededError,
    StaleVersionError,
    StorageError,
    StoredDocument,
    Visibility,
)

_TOP_LEVEL = ("id", "title", "version", "schema_version", "layers", "lights")
_IMAGE_ROLES = ("background", "environment")
_OWNED = " FROM documents JOIN owners ON owners.id = documents.owner_id WHERE owners.token_hash = ?"


class Cursor(Protocol):
    """What both drivers' cursors offer."""

    @property
    def rowcount(self) -> int: ...

    def fetchone(self) -> Any: ...

    def fetchall(self) -> list[Any]: ...

    def __iter__(self) -> Iterator[Any]: ...


class Db(Protocol):
    """A connection inside an open transaction (``sqlite3.Connection`` is one)."""

    def execute(self, query: str, parameters: Sequence[Any] = ..., /) -> Cursor: ...

    def executemany(self, query: str, rows: Iterable[Sequence[Any]], /) -> Any: ...


class RowStore(abc.ABC):
    """The :class:`~server.storage.base.MetadataStore` methods over these rows, for a store
    that says how it opens a write (:meth:`_writing`: the version-guarded statements are
    atomic in it across processes) and a read (:meth:`_reading`: one snapshot)."""

    @abc.abstractmethod
    def _writing(self) -> contextlib.AbstractContextManager[Db]: ...

    @abc.abstractmethod
    def _reading(self) -> contextlib.AbstractContextManager[Db]: ...

    def create(self, record: StoredDocument, max_documents: int | None = None) -> None:
        """Insert a new document; its owner row is created if new; at most
        ``max_documents`` per owner."""
        with self._writing() as db:
            insert(db, record, max_documents)

    def get(self, document_id: str) -> StoredDocument:
        """The current document with its access fields."""
        with self._reading() as db:
            return load(db, document_id)

    def replace(
        self, document: Document, expected_version: int, visibility: Visibility
    ) -> StoredDocument:
        """Store ``document`` as version ``expected_version + 1``, or raise if stale."""
        with self._writing() as db:
            return replace(db, document, expected_version, visibility)

    def delete(self, document_id: str, expected_version: int) -> None:
        """Delete the document (its rows cascade) if it is at ``expected_version``."""
        with self._writing() as db:
            delete(db, document_id, expected_version)

    def list_owned(self, owner: str, limit: int, offset: int) -> tuple[list[StoredDocument], int]:
        """One page of the owner's documents, newest first, and their total count."""
        with self._reading() as db:
            return list_owned(db, owner, limit, offset)

    def owner_exists(self, owner: str) -> bool:
        """Whether an edit token with this digest was issued here."""
        with self._reading() as db:
            return owner_exists(db, owner)

    def referenced_blobs(self) -> set[str]:
        """Every blob key referenced by a channel or a document image."""
        with self._reading() as db:
            return referenced_blobs(db)


def insert(db: Db, record: StoredDocument, max_documents: int | None = None) -> None:
    """Insert a new document and its child rows; its owner row is created if new.

    With ``max_documents``, the owner's documents are counted first, after a no-op
    ``UPDATE`` of the owner's row: in PostgreSQL that takes the row's lock, so creates by
    one owner in any process count one after the other (SQLite's ``BEGIN IMMEDIATE``
    already serialises every write). The quota is exact.
    """
    document = record.document
    db.execute(
        "INSERT INTO owners (token_hash, created_at) VALUES (?, ?)"
        " ON CONFLICT (token_hash) DO NOTHING",
        (record.owner, record.created_at),
    )
    if max_documents is not None:
        _check_document_quota(db, record.owner, max_documents)
    db.execute(
        "INSERT INTO documents (id, owner_id, visibility, version, schema_version,"
        " title, settings, created_at, updated_at) SELECT ?, id, ?, ?, ?, ?, ?, ?, ?"
        " FROM owners WHERE token_hash = ?",
        (
            document.id,
            record.visibility,
            document.version,
            document.schema_version,
            document.title,
            _settings_json(document),
            record.created_at,
            record.updated_at,
            record.owner,
        ),
    )
    _insert_children(db, document)


def _check_document_quota(db: Db, owner: str, max_documents: int) -> None:
    db.execute("UPDATE owners SET created_at = created_at WHERE token_hash = ?", (owner,))
    count = int(db.execute("SELECT count(*)" + _OWNED, (owner,)).fetchone()[0])
    if count >= max_documents:
        raise QuotaExceededError(
            "max_documents_per_token",
            max_documents,
            f"this edit token has {count} documents; the quota is {max_documents} per token",
        )


def replace(
    db: Db, document: Document, expected_version: int, visibility: Visibility
) -> StoredDocument:
    """Store ``document`` as version ``expected_version + 1``, or raise if it is stale.

    The guarded ``UPDATE`` comes first, so in PostgreSQL it also takes the row lock
    that orders every other write of this document behind this one.
    """
    version = expected_version + 1
    stored = document.model_copy(update={"version": version})
    cursor = db.execute(
        "UPDATE documents SET version = ?, visibility = ?, title = ?, settings = ?,"
        " updated_at = ? WHERE id = ? AND version = ?",
        (
            version,
            visibility,
            stored.title,
            _settings_json(stored),
            time.time(),
            document.id,
            expected_version,
        ),
    )
    if cursor.rowcount != 1:
        raise _missing_or_stale(db, document.id, expected_version)
    for table in ("layers", "document_images", "lights"):
        db.execute(f"DELETE FROM {table} WHERE document_id = ?", (document.id,))
    _insert_children(db, stored)
    return load(db, document.id)


def delete(db: Db, document_id: str, expected_version: int) -> None:
    """Delete the document (its rows cascade) if it is at ``expected_version``."""
    cursor = db.execute(
        "DELETE FROM documents WHERE id = ? AND version = ?", (document_id, expected_version)
    )
    if cursor.rowcount != 1:
        raise _missing_or_stale(db, document_id, expected_version)


def list_owned(db: Db, owner: str, limit: int, offset: int) -> tuple[list[StoredDocument], int]:
    """One page of the owner's documents, newest first, and their total count."""
    total = int(db.execute("SELECT count(*)" + _OWNED, (owner,)).fetchone()[0])
    ids = db.execute(
        "SELECT documents.id" + _OWNED + " ORDER BY documents.created_at DESC,"
        " documents.id LIMIT ? OFFSET ?",
        (owner, limit, offset),
    ).fetchall()
    return [load(db, row[0]) for row in ids], total


def owner_exists(db: Db, owner: str) -> bool:
    """Whether an edit token with this digest was issued here."""
    return db.execute("SELECT 1 FROM owners WHERE token_hash = ?", (owner,)).fetchone() is not None


def referenced_blobs(db: Db) -> set[str]:
    """Every blob key referenced by a channel or a document image."""
    rows = db.execute("SELECT blob FROM channels UNION SELECT blob FROM document_images")
    return {str(row[0]) for row in rows.fetchall()}


def load(db: Db, document_id: str) -> StoredDocument:
    """The stored document ``document_id``; raises :class:`DocumentNotFoundError`."""
    row = db.execute(
        "SELECT documents.id, title, version, schema_version, settings, visibility,"
        " owners.token_hash, documents.created_at, updated_at FROM documents"
        " JOIN owners ON owners.id = documents.owner_id WHERE documents.id = ?",
        (document_id,),
    ).fetchone()
    if row is None:
        raise DocumentNotFoundError(document_id)
    data: dict[str, Any] = json.loads(row[4])
    data.update(id=row[0], title=row[1], version=row[2], schema_version=row[3])
    for role, key in db.execute(
        "SELECT role, blob FROM document_images WHERE document_id = ?", (document_id,)
    ).fetchall():
        data[role]["image"] = key
    data["layers"] = _load_layers(db, document_id)
    data["lights"] = [
        json.loads(settings)
        for (settings,) in db.execute(
            "SELECT settings FROM lights WHERE document_id = ? ORDER BY position", (document_id,)
        ).fetchall()
    ]
    try:
        document = Document.model_validate(data)
    except ValidationError as error:
        raise StorageError(f"stored document {document_id!r} is invalid: {error}") from error
    visibility = cast(Visibility, row[5])
    return StoredDocument(document, visibility, str(row[6]), float(row[7]), float(row[8]))


def _settings_json(document: Document) -> str:
    data = document.model_dump(mode="json")
    for key in _TOP_LEVEL:
        data.pop(key)
    for role in _IMAGE_ROLES:
        data[role]["image"] = None  # kept in document_images, the one place blobs are listed
    return json.dumps(data, sort_keys=True)


def _insert_children(db: Db, document: Document) -> None:
    layers, channels = [], []
    for position, layer in enumerate(document.layers):
        settings = layer.model_dump(mode="json", exclude={"id", "channels"})
        layers.append((document.id, layer.id, position, json.dumps(settings, sort_keys=True)))
        channels += [(document.id, layer.id, k, key) for k, key in sorted(layer.channels.items())]
    images = [
        (document.id, role, getattr(document, role).image)
        for role in _IMAGE_ROLES
        if getattr(document, role).image is not None
    ]
    lights = [
        (document.id, position, json.dumps(light.model_dump(mode="json"), sort_keys=True))
        for position, light in enumerate(document.lights)
    ]
    for query, rows in (
        ("INSERT INTO layers (document_id, id, position, settings) VALUES (?, ?, ?, ?)", layers),
        ("INSERT INTO channels (document_id, layer_id, kind, blob) VALUES (?, ?, ?, ?)", channels),
        ("INSERT INTO document_images (document_id, role, blob) VALUES (?, ?, ?)", images),
        ("INSERT INTO lights (document_id, position, settings) VALUES (?, ?, ?)", lights),
    ):
        if rows:
            db.executemany(query, rows)


def _missing_or_stale(db: Db, document_id: str, expected: int) -> Exception:
    row = db.execute("SELECT version FROM documents WHERE id = ?", (document_id,)).fetchone()
    if row is None:
        return DocumentNotFoundError(document_id)
    return StaleVersionError(document_id, expected, int(row[0]))


def _load_layers(db: Db, document_id: str) -> list[dict[str, Any]]:
    channels: dict[str, dict[str, str]] = {}
    for layer_id, kind, key in db.execute(
        # in order of kind: a layer's channels read back in one order whatever the database
        "SELECT layer_id, kind, blob FROM channels WHERE document_id = ? ORDER BY kind",
        (document_id,),
    ).fetchall():
        channels.setdefault(layer_id, {})[kind] = key
    layers = []
    for layer_id, settings in db.execute(
        "SELECT id, settings FROM layers WHERE document_id = ? ORDER BY position", (document_id,)
    ).fetchall():
        layer = json.loads(settings)
        layer.update(id=layer_id, channels=channels.get(layer_id, {}))
        layers.append(layer)
    return layers
