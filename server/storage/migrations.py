"""The SQLite schema, as migrations numbered by ``PRAGMA user_version``.

Migration ``n`` (1-based) takes a database from ``user_version = n - 1`` to ``n``. Each
runs in one transaction together with the version bump, so a crash leaves the database
at the old version or the new one. Never edit a released migration: append one.

Tables: ``owners`` (edit-token digests), ``documents`` (one row per document: access,
version and the document-level settings as JSON), ``layers`` (ordered, their settings as
JSON), ``channels`` (one row per layer image, a blob key), ``document_images`` (the
background and environment images), ``lights`` (ordered, as JSON).
"""

from __future__ import annotations

import sqlite3

MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE owners (
        id INTEGER PRIMARY KEY,
        token_hash TEXT NOT NULL UNIQUE CHECK (length(token_hash) = 64),
        created_at REAL NOT NULL
    );
    CREATE TABLE documents (
        id TEXT PRIMARY KEY,
        owner_id INTEGER NOT NULL REFERENCES owners(id) ON DELETE RESTRICT,
        visibility TEXT NOT NULL CHECK (visibility IN ('unlisted', 'private')),
        version INTEGER NOT NULL CHECK (version >= 1),
        schema_version INTEGER NOT NULL,
        title TEXT NOT NULL,
        settings TEXT NOT NULL CHECK (json_valid(settings)),
        created_at REAL NOT NULL,
        updated_at REAL NOT NULL
    );
    CREATE INDEX documents_by_owner ON documents(owner_id, created_at);
    CREATE TABLE layers (
        document_id TEXT NOT NULL REFERENCES documents(id) ON DELETE CASCADE,
        id TEXT NOT NULL,
        position INTEGER NOT NULL CHECK (position >= 0),
        settings TEXT NOT NULL CHECK (json_valid(settings)),
        PRIMARY KEY (document_id, id),
        UNIQUE (document_id, position)
    );
    CREATE TABLE channels (
        document_id TEXT NOT NULL,
        layer_id TEXT NOT NULL,
        kind TEXT NOT NULL CHECK (kind IN
            ('shape', 'dark', 'light', 'albedo', 'specular', 'transparency', 'depth')),
        blob TEXT NOT NULL CHECK (length(blob) = 64),
        PRIMARY KEY (document_id, layer_id, kind),
        FOREIGN KEY (document_id, layer_id) REFERENCES layers(document_id, id)
            ON DELETE CASCADE
    );
    CREATE INDEX channels_by_blob ON channels(blob);
    CREATE TABLE document_images (
        document_id TEXT NOT NULL REFERENCES documents(id) ON DELETE CASCADE,
        role TEXT NOT NULL CHECK (role IN ('background', 'environment')),
        blob TEXT NOT NULL CHECK (length(blob) = 64),
        PRIMARY KEY (document_id, role)
    );
    CREATE TABLE lights (
        document_id TEXT NOT NULL REFERENCES documents(id) ON DELETE CASCADE,
        position INTEGER NOT NULL CHECK (position >= 0),
        settings TEXT NOT NULL CHECK (json_valid(settings)),
        PRIMARY KEY (document_id, position)
    );
    """,
)


class SchemaTooNewError(RuntimeError):
    """The database was written by a newer mock3d (its user_version is unknown here)."""


def migrate(connection: sqlite3.Connection) -> int:
    """Bring ``connection``'s database to the latest schema; return the version.

    ``connection`` must be in autocommit mode (``isolation_level=None``).
    """
    connection.execute("PRAGMA journal_mode = WAL")
    while True:
        current = int(connection.execute("PRAGMA user_version").fetchone()[0])
        if current > len(MIGRATIONS):
            raise SchemaTooNewError(
                f"the database is at schema version {current}; this mock3d knows "
                f"{len(MIGRATIONS)}: upgrade mock3d or use another data folder"
            )
        if current == len(MIGRATIONS):
            return current
        _apply(connection, current + 1)


def _apply(connection: sqlite3.Connection, target: int) -> None:
    connection.execute("BEGIN IMMEDIATE")
    try:
        # another process may have migrated while this one waited for the lock
        if int(connection.execute("PRAGMA user_version").fetchone()[0]) == target - 1:
            for statement in _statements(MIGRATIONS[target - 1]):
                connection.execute(statement)
            connection.execute(f"PRAGMA user_version = {int(target)}")
        connection.execute("COMMIT")
    except BaseException:
        connection.execute("ROLLBACK")
        raise


def _statements(script: str) -> list[str]:
    # executescript would commit on its own; running statement by statement keeps one
    # transaction (the migrations hold no ';' inside a statement)
    return [part.strip() for part in script.split(";") if part.strip()]
