"""SQLite's own behaviour (server/storage/sqlite.py): WAL, integrity; the contract is
tests/storage/test_metadata.py."""

from __future__ import annotations

import sqlite3

from server.storage.sqlite import SQLiteMetadataStore


def test_sqlite_creates_a_wal_database(tmp_path):
    """A migrated database is in WAL mode (readers never block the writer) and sound."""
    metadata = SQLiteMetadataStore(tmp_path / "m.sqlite3")
    metadata.migrate()
    connection = sqlite3.connect(tmp_path / "m.sqlite3")
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    connection.close()
    assert metadata.integrity_check() == "ok"
