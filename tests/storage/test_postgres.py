"""PostgreSQL's own behaviour (server/storage/postgres.py): URLs, start-up errors that
name the database, migrations from processes starting together; the contract is
tests/storage/test_metadata.py."""

from __future__ import annotations

import socket
import threading

import pytest

from server.storage.base import DatabaseUnavailableError
from server.storage.migrations import MIGRATIONS
from server.storage.postgres import DatabaseUrlError, PostgresMetadataStore, parse_database_url


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("mysql://db.example/mock3d", "must start with postgresql://"),
        ("sqlite:///data/mock3d.sqlite3", "must start with postgresql://"),
        ("postgresql://db.example:54x2/mock3d", "port '54x2' is not a number"),
        ("postgresql://db.example:0/mock3d", "port '0' is not a number"),
        ("postgresql://db.example/mock3d?colour=blue", 'invalid URI query parameter: "colour"'),
        ("postgresql://[::1/mock3d", "IPv6 host address"),
    ],
)
def test_postgres_bad_url_says_what_is_wrong(url, message):
    """A malformed URL is refused before any connection, with the reason."""
    with pytest.raises(DatabaseUrlError, match=message.replace("[", r"\[")):
        parse_database_url(url)


def test_postgres_url_forms_accepted():
    """postgres:// and postgresql:// with host, port, user, password and options parse."""
    params = parse_database_url("postgres://u:pw@db.example:6543/mock3d?sslmode=require")
    assert params["host"] == "db.example" and params["port"] == "6543"
    assert params["dbname"] == "mock3d" and params["sslmode"] == "require"


def test_postgres_unreachable_names_the_database_not_the_password():
    """Nothing listening: the error names host, port and database, never the password."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # bound, not listening: connections are refused
        url = f"postgresql://someone:s3cret@127.0.0.1:{port}/mock3d?connect_timeout=5"
        with pytest.raises(DatabaseUnavailableError) as error:
            PostgresMetadataStore(url)
    message = str(error.value)
    assert f"127.0.0.1:{port}" in message and "'mock3d'" in message and "someone" in message
    assert "s3cret" not in message


def test_postgres_unknown_database_is_named(postgres):
    """A server that answers but has no such database: the error names it."""
    with pytest.raises(DatabaseUnavailableError, match="nosuchdb"):
        PostgresMetadataStore(postgres.url("nosuchdb"))


def test_postgres_processes_starting_together_migrate_once(postgres):
    """Four stores migrating one fresh schema at once all end at the latest version, with
    one version row (the advisory lock orders them; without it CREATE TABLE would clash)."""
    url = postgres.fresh_url()
    stores = [PostgresMetadataStore(url, pool_size=1) for _ in range(4)]
    barrier, versions, errors = threading.Barrier(4), [], []

    def migrate(store: PostgresMetadataStore) -> None:
        barrier.wait(30)
        try:
            versions.append(store.migrate())
        except Exception as error:
            errors.append(error)

    threads = [threading.Thread(target=migrate, args=(store,)) for store in stores]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    try:
        assert errors == [] and versions == [len(MIGRATIONS)] * 4
        with stores[0]._transaction(read_only=True) as db:
            assert db.execute("SELECT count(*) FROM schema_migrations").fetchone()[0] == 1
    finally:
        for store in stores:
            store.close()
