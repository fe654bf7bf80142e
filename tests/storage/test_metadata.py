"""The MetadataStore contract, on SQLite and PostgreSQL alike: schema, CAS writes, round
trips, cascades, orphans, owners (server/storage/rows.py and both back ends)."""

from __future__ import annotations

import sqlite3
import threading

import psycopg
import pytest

from server.scene.demo import build_demo
from server.storage.base import DocumentNotFoundError, StaleVersionError, StoredDocument
from server.storage.migrations import MIGRATIONS, SchemaTooNewError

OWNER = "a" * 64
TABLES = ("owners", "documents", "layers", "channels", "document_images", "lights")


@pytest.fixture
def stored_demo(store):
    """The demo document in the store; its images are blobs."""
    document, images = build_demo(32)
    keyed = document.rekeyed(store.put_images(images))
    return store, store.create(keyed, "unlisted", OWNER)


def _schema_version(store, sql) -> int:
    if store.metadata.kind == "sqlite":
        return sql("PRAGMA user_version")[0][0]
    return sql("SELECT version FROM schema_migrations")[0][0]


def test_store_is_migrated_to_the_latest_schema(store, sql):
    """A new database is at schema version len(MIGRATIONS) with every table, and empty."""
    assert _schema_version(store, sql) == len(MIGRATIONS)
    for table in TABLES:
        assert sql(f"SELECT count(*) FROM {table}") == [(0,)]


def test_store_migrate_again_changes_nothing(stored_demo, sql):
    """Migrating a migrated database is a no-op: same version, rows kept."""
    store, record = stored_demo
    assert store.metadata.migrate() == len(MIGRATIONS)
    assert store.get(record.document.id).document == record.document


def test_store_refuses_a_newer_schema(store, sql):
    """A database from a newer mock3d is refused, not silently used."""
    if store.metadata.kind == "sqlite":
        sql(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
    else:
        sql("UPDATE schema_migrations SET version = ?", len(MIGRATIONS) + 1)
    with pytest.raises(SchemaTooNewError, match="newer|knows"):
        store.metadata.migrate()


def test_store_round_trips_the_demo_exactly(stored_demo):
    """A stored document reads back equal, field for field (version 1 on creation)."""
    store, record = stored_demo
    again = store.get(record.document.id)
    assert again.document == record.document and again.document.version == 1
    assert again.visibility == "unlisted" and again.owner == OWNER
    assert again.document.environment.image is not None
    assert store.metadata.referenced_blobs() == again.document.image_keys()


def test_store_reads_channels_in_order_of_kind(stored_demo):
    """A layer's channels come back ordered by kind, whatever order they were given in (the
    viewer's output has depended on that order)."""
    store, record = stored_demo
    layer = record.document.layers[0]
    shuffled = dict(sorted(layer.channels.items(), reverse=True))
    assert len(shuffled) > 1
    changed = record.document.model_copy(
        update={"layers": [layer.model_copy(update={"channels": shuffled})]}
    )
    again = store.replace(changed, 1, "unlisted").document
    assert list(again.layers[0].channels) == sorted(layer.channels)


def test_store_replace_is_compare_and_swap(stored_demo):
    """replace at the current version bumps it; at an old version it raises and changes nothing."""
    store, record = stored_demo
    document = record.document
    renamed = store.replace(document.model_copy(update={"title": "new"}), 1, "private")
    assert renamed.document.version == 2 and renamed.visibility == "private"
    with pytest.raises(StaleVersionError) as stale:
        store.replace(document.model_copy(update={"title": "lost"}), 1, "unlisted")
    assert (stale.value.expected, stale.value.current) == (1, 2)
    assert store.get(document.id).document.title == "new"


def test_store_concurrent_replaces_have_one_winner(stored_demo):
    """Eight threads replacing at the same version at once: exactly one wins, seven are stale."""
    store, record = stored_demo
    barrier, outcomes, lock = threading.Barrier(8), [], threading.Lock()

    def write(index: int) -> None:
        title = record.document.model_copy(update={"title": f"w{index}"})
        barrier.wait(30)
        try:
            store.replace(title, 1, "unlisted")
            outcome = f"w{index}"
        except StaleVersionError as error:
            outcome = f"stale at {error.current}"
        with lock:
            outcomes.append(outcome)

    threads = [threading.Thread(target=write, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    winners = [o for o in outcomes if not o.startswith("stale")]
    assert len(winners) == 1 and outcomes.count("stale at 2") == 7
    assert store.get(record.document.id).document.title == winners[0]


def test_store_replace_of_a_missing_document_is_not_found(stored_demo):
    """replace and delete of an id nobody stored raise DocumentNotFoundError."""
    store, record = stored_demo
    ghost = record.document.model_copy(update={"id": "ghost"})
    with pytest.raises(DocumentNotFoundError):
        store.replace(ghost, 1, "unlisted")
    with pytest.raises(DocumentNotFoundError):
        store.delete("ghost", 1)


def test_store_delete_cascades(stored_demo, sql):
    """Deleting a document removes its layers, channels, images and lights rows."""
    store, record = stored_demo
    with pytest.raises(StaleVersionError):
        store.delete(record.document.id, 7)
    store.delete(record.document.id, 1)
    with pytest.raises(DocumentNotFoundError):
        store.get(record.document.id)
    assert store.metadata.referenced_blobs() == set()
    for table in ("documents", "layers", "channels", "lights", "document_images"):
        assert sql(f"SELECT count(*) FROM {table}") == [(0,)], table


def test_store_foreign_keys_are_enforced(stored_demo, sql):
    """A channel row for a layer that does not exist is refused by the database itself."""
    with pytest.raises((sqlite3.IntegrityError, psycopg.IntegrityError)):
        sql("INSERT INTO channels VALUES ('nope', 'nope', 'shape', ?)", "0" * 64)


def test_store_checks_json_settings(stored_demo, sql):
    """A settings column that is not JSON is refused by the database itself."""
    store, record = stored_demo
    with pytest.raises((sqlite3.IntegrityError, psycopg.DataError)):
        sql("UPDATE documents SET settings = ? WHERE id = ?", "{not json", record.document.id)


def test_store_collects_orphans_only(stored_demo):
    """collect_orphans deletes unreferenced blobs past the grace, never referenced ones."""
    store, record = stored_demo
    orphan = store.blobs.put(b"nobody uses me")
    store.orphan_grace_s = 0.0
    assert store.collect_orphans() == 1
    assert not store.blobs.exists(orphan)
    for key in record.document.image_keys():
        assert store.blobs.exists(key)


def test_store_list_owned(store):
    """list_owned pages an owner's documents, newest first, with the total count."""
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
    assert store.owner_exists(OWNER) and not store.owner_exists("c" * 64)


def test_store_ping_answers(store):
    """ping returns on a reachable database, and kind names the back end."""
    store.metadata.ping()
    assert store.metadata.kind in ("sqlite", "postgresql")
