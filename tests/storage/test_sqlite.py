"""Tests for server/storage/sqlite.py and migrations.py: schema, CAS writes, round trips."""

from __future__ import annotations

import sqlite3

import pytest

from server.scene.demo import build_demo
from server.storage.base import DocumentNotFoundError, StaleVersionError, StoredDocument
from server.storage.migrations import MIGRATIONS, SchemaTooNewError
from server.storage.sqlite import SQLiteMetadataStore
from server.storage.store import open_embedded

OWNER = "a" * 64


@pytest.fixture
def stored_demo(tmp_path):
    """The demo document in an embedded store; its images are blobs."""
    store = open_embedded(tmp_path / "data")
    document, images = build_demo(32)
    keyed = document.rekeyed(store.put_images(images))
    record = store.create(keyed, "unlisted", OWNER)
    return store, record


def test_sqlite_creates_wal_database_at_latest_schema(tmp_path):
    """A new database is in WAL mode at user_version = len(MIGRATIONS), foreign keys on."""
    SQLiteMetadataStore(tmp_path / "m.sqlite3")
    connection = sqlite3.connect(tmp_path / "m.sqlite3")
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert connection.execute("PRAGMA user_version").fetchone()[0] == len(MIGRATIONS)
    tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
    assert {"documents", "layers", "channels", "lights", "owners"} <= tables
    connection.close()


def test_sqlite_refuses_a_newer_schema(tmp_path):
    """A database from a newer mock3d is refused, not silently used."""
    path = tmp_path / "m.sqlite3"
    SQLiteMetadataStore(path)
    connection = sqlite3.connect(path)
    connection.execute(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
    connection.close()
    with pytest.raises(SchemaTooNewError, match="newer|knows"):
        SQLiteMetadataStore(path)


def test_sqlite_round_trips_the_demo_exactly(stored_demo):
    """A stored document reads back equal, field for field (version 1 on creation)."""
    store, record = stored_demo
    again = store.get(record.document.id)
    assert again.document == record.document and again.document.version == 1
    assert again.visibility == "unlisted" and again.owner == OWNER
    assert again.document.environment.image is not None
    assert store.metadata.referenced_blobs() == again.document.image_keys()


def test_sqlite_replace_is_compare_and_swap(stored_demo):
    """replace at the current version bumps it; at an old version it raises and changes nothing."""
    store, record = stored_demo
    document = record.document
    renamed = store.replace(document.model_copy(update={"title": "new"}), 1, "private")
    assert renamed.document.version == 2 and renamed.visibility == "private"
    with pytest.raises(StaleVersionError) as stale:
        store.replace(document.model_copy(update={"title": "lost"}), 1, "unlisted")
    assert (stale.value.expected, stale.value.current) == (1, 2)
    assert store.get(document.id).document.title == "new"


def test_sqlite_delete_cascades(stored_demo):
    """Deleting a document removes its layers, channels and lights rows."""
    store, record = stored_demo
    with pytest.raises(StaleVersionError):
        store.delete(record.document.id, 7)
    store.delete(record.document.id, 1)
    with pytest.raises(DocumentNotFoundError):
        store.get(record.document.id)
    assert store.metadata.referenced_blobs() == set()
    connection = sqlite3.connect(store.metadata.path)
    for table in ("layers", "channels", "lights", "document_images"):
        assert connection.execute(f"SELECT count(*) FROM {table}").fetchone()[0] == 0
    connection.close()


def test_sqlite_foreign_keys_are_enforced(stored_demo):
    """A channel row for a layer that does not exist is refused by SQLite itself."""
    store, _ = stored_demo
    connection = sqlite3.connect(store.metadata.path)
    connection.execute("PRAGMA foreign_keys = ON")
    with pytest.raises(sqlite3.IntegrityError):
        connection.execute("INSERT INTO channels VALUES ('nope', 'nope', 'shape', ?)", ("0" * 64,))
    connection.close()


def test_store_collects_orphans_only(stored_demo):
    """collect_orphans deletes unreferenced blobs past the grace, never referenced ones."""
    store, record = stored_demo
    orphan = store.blobs.put(b"nobody uses me")
    store.orphan_grace_s = 0.0
    assert store.collect_orphans() == 1
    assert not store.blobs.exists(orphan)
    for key in record.document.image_keys():
        assert store.blobs.exists(key)


def test_store_list_owned(tmp_path):
    """list_owned pages an owner's documents, newest first, with the total count."""
    store = open_embedded(tmp_path / "data")
    document, _ = build_demo(32)
    plain = document.model_copy(
        update={
            "layers": [],
            "environment": document.environment.model_copy(update={"image": None}),
        }
    )
    for index in range(3):
        store.create(plain.model_copy(update={"id": f"d{index}"}), "unlisted", OWNER)
    store.create(plain.model_copy(update={"id": "other"}), "unlisted", "b" * 64)
    page, total = store.list_owned(OWNER, 2, 0)
    assert total == 3 and len(page) == 2
    assert isinstance(page[0], StoredDocument)
    assert {r.document.id for r in store.list_owned(OWNER, 10, 0)[0]} == {"d0", "d1", "d2"}
