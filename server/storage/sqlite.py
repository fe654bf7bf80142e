"""Document metadata in SQLite: the embedded default :class:`MetadataStore`.

The database runs in WAL mode with foreign keys on and ``synchronous = FULL``; every
write is one ``BEGIN IMMEDIATE`` transaction, so readers never see half a document and a
killed process loses at most the transaction in flight. A document is spread over rows
(document, layers, channels, images, lights) and reassembled and validated on read.
Writes are compare-and-swap on the version: ``UPDATE … WHERE version = expected``.

Each call opens its own connection: connections are cheap for SQLite, and this keeps the
store safe to call from any thread of the web server's pool.
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import time
from collections.abc import Iterator
from typing import Any, cast

from pydantic import ValidationError

from server.scene.model import Document
from server.storage.base import (
    DocumentNotFoundError,
    StaleVersionError,
    StorageError,
    StoredDocument,
    Visibility,
)
from server.storage.migrations import migrate

BUSY_TIMEOUT_S = 30.0
_TOP_LEVEL = ("id", "title", "version", "schema_version", "layers", "lights")
_IMAGE_ROLES = ("background", "environment")


class SQLiteMetadataStore:
    """Metadata in the SQLite file ``path`` (created and migrated on first use)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        with self._connect() as connection:
            migrate(connection)

    @contextlib.contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        connection = sqlite3.connect(
            self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None, check_same_thread=False
        )
        try:
            connection.execute("PRAGMA foreign_keys = ON")
            connection.execute("PRAGMA synchronous = FULL")
            yield connection
        finally:
            connection.close()

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._connect() as connection:
            connection.execute("BEGIN IMMEDIATE")
            try:
                yield connection
            except BaseException:
                connection.execute("ROLLBACK")
                raise
            connection.execute("COMMIT")

    def create(self, record: StoredDocument) -> None:
        """Insert a new document; its owner row is created if new."""
        document = record.document
        with self._transaction() as db:
            db.execute(
                "INSERT OR IGNORE INTO owners (token_hash, created_at) VALUES (?, ?)",
                (record.owner, record.created_at),
            )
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

    def get(self, document_id: str) -> StoredDocument:
        """The current document with its access fields."""
        with self._connect() as db:
            db.execute("BEGIN")  # one snapshot for the document and all its rows
            try:
                return _load(db, document_id)
            finally:
                db.execute("COMMIT")

    def replace(
        self, document: Document, expected_version: int, visibility: Visibility
    ) -> StoredDocument:
        """Store ``document`` as version ``expected_version + 1``, or raise if stale."""
        version = expected_version + 1
        stored = document.model_copy(update={"version": version})
        with self._transaction() as db:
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
            return _load(db, document.id)

    def delete(self, document_id: str, expected_version: int) -> None:
        """Delete the document (its rows cascade) if it is at ``expected_version``."""
        with self._transaction() as db:
            cursor = db.execute(
                "DELETE FROM documents WHERE id = ? AND version = ?",
                (document_id, expected_version),
            )
            if cursor.rowcount != 1:
                raise _missing_or_stale(db, document_id, expected_version)

    def list_owned(self, owner: str, limit: int, offset: int) -> tuple[list[StoredDocument], int]:
        """One page of the owner's documents, newest first, and their total count."""
        query = (
            " FROM documents JOIN owners ON owners.id = documents.owner_id"
            " WHERE owners.token_hash = ?"
        )
        with self._connect() as db:
            db.execute("BEGIN")
            try:
                total = int(db.execute("SELECT count(*)" + query, (owner,)).fetchone()[0])
                ids = db.execute(
                    "SELECT documents.id" + query + " ORDER BY documents.created_at DESC,"
                    " documents.id LIMIT ? OFFSET ?",
                    (owner, limit, offset),
                ).fetchall()
                return [_load(db, row[0]) for row in ids], total
            finally:
                db.execute("COMMIT")

    def owner_exists(self, owner: str) -> bool:
        """Whether an edit token with this digest was issued here."""
        with self._connect() as db:
            row = db.execute("SELECT 1 FROM owners WHERE token_hash = ?", (owner,)).fetchone()
            return row is not None

    def referenced_blobs(self) -> set[str]:
        """Every blob key referenced by a channel or a document image."""
        with self._connect() as db:
            rows = db.execute(
                "SELECT blob FROM channels UNION SELECT blob FROM document_images"
            ).fetchall()
            return {str(row[0]) for row in rows}

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` (``'ok'`` when the file is sound)."""
        with self._connect() as db:
            return str(db.execute("PRAGMA integrity_check").fetchone()[0])

    def close(self) -> None:
        """Nothing to release: every call closes its own connection."""


def _settings_json(document: Document) -> str:
    data = document.model_dump(mode="json")
    for key in _TOP_LEVEL:
        data.pop(key)
    for role in _IMAGE_ROLES:
        data[role]["image"] = None  # kept in document_images, the one place blobs are listed
    return json.dumps(data, sort_keys=True)


def _insert_children(db: sqlite3.Connection, document: Document) -> None:
    for position, layer in enumerate(document.layers):
        settings = layer.model_dump(mode="json", exclude={"id", "channels"})
        db.execute(
            "INSERT INTO layers (document_id, id, position, settings) VALUES (?, ?, ?, ?)",
            (document.id, layer.id, position, json.dumps(settings, sort_keys=True)),
        )
        db.executemany(
            "INSERT INTO channels (document_id, layer_id, kind, blob) VALUES (?, ?, ?, ?)",
            [(document.id, layer.id, kind, key) for kind, key in sorted(layer.channels.items())],
        )
    for role in _IMAGE_ROLES:
        key = getattr(document, role).image
        if key is not None:
            db.execute(
                "INSERT INTO document_images (document_id, role, blob) VALUES (?, ?, ?)",
                (document.id, role, key),
            )
    db.executemany(
        "INSERT INTO lights (document_id, position, settings) VALUES (?, ?, ?)",
        [
            (document.id, position, json.dumps(light.model_dump(mode="json"), sort_keys=True))
            for position, light in enumerate(document.lights)
        ],
    )


def _missing_or_stale(db: sqlite3.Connection, document_id: str, expected: int) -> Exception:
    row = db.execute("SELECT version FROM documents WHERE id = ?", (document_id,)).fetchone()
    if row is None:
        return DocumentNotFoundError(document_id)
    return StaleVersionError(document_id, expected, int(row[0]))


def _load(db: sqlite3.Connection, document_id: str) -> StoredDocument:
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
    ):
        data[role]["image"] = key
    data["layers"] = _load_layers(db, document_id)
    data["lights"] = [
        json.loads(settings)
        for (settings,) in db.execute(
            "SELECT settings FROM lights WHERE document_id = ? ORDER BY position", (document_id,)
        )
    ]
    try:
        document = Document.model_validate(data)
    except ValidationError as error:
        raise StorageError(f"stored document {document_id!r} is invalid: {error}") from error
    visibility = cast(Visibility, row[5])
    return StoredDocument(document, visibility, str(row[6]), float(row[7]), float(row[8]))


def _load_layers(db: sqlite3.Connection, document_id: str) -> list[dict[str, Any]]:
    channels: dict[str, dict[str, str]] = {}
    for layer_id, kind, key in db.execute(
        "SELECT layer_id, kind, blob FROM channels WHERE document_id = ?", (document_id,)
    ):
        channels.setdefault(layer_id, {})[kind] = key
    layers = []
    for layer_id, settings in db.execute(
        "SELECT id, settings FROM layers WHERE document_id = ? ORDER BY position", (document_id,)
    ):
        layer = json.loads(settings)
        layer.update(id=layer_id, channels=channels.get(layer_id, {}))
        layers.append(layer)
    return layers
