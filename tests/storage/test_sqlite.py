"""SQLite's own behaviour (server/storage/sqlite.py): WAL, integrity; the contract is
tests/storage/test_metadata.py."""

from __future__ import annotations

import sqlite3

import pytest

from server.storage.sqlite import SQLiteMetadataStore


def test_sqlite_creates_a_wal_database(tmp_path):
    """A migrated database is in WAL mode (readers never block the writer) and sound."""
    metadata = SQLiteMetadataStore(tmp_path / "m.sqlite3")
    metadata.migrate()
    connection = sqlite3.connect(tmp_path / "m.sqlite3")
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    connection.close()
    assert metadata.integrity_check() == "ok"


def test_a_write_that_waits_past_the_lock_fails_as_unavailable(tmp_path, monkeypatch):
    """A writer that cannot take the write lock within the busy timeout raises
    DatabaseUnavailableError (503, retried later), not sqlite3's OperationalError (500), and
    writes nothing; once the lock is free the same write goes through."""
    from server.scene.model import Canvas, Document
    from server.storage import sqlite as module
    from server.storage.base import DatabaseUnavailableError, StoredDocument

    path = tmp_path / "m.sqlite3"
    metadata = SQLiteMetadataStore(path)
    metadata.migrate()
    monkeypatch.setattr(module, "BUSY_TIMEOUT_S", 0.2)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")  # another process's writer, holding the lock
    document = Document(id="d1", version=1, canvas=Canvas(width=8, height=8))
    record = StoredDocument(document, "unlisted", "a" * 64, 0.0, 0.0)
    try:
        with pytest.raises(DatabaseUnavailableError, match="locked by another writer"):
            metadata.create(record)
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert metadata.list_owned("a" * 64, 10, 0)[1] == 0
    metadata.create(record)
    assert metadata.get("d1").document == document
