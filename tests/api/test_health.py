"""Health and readiness (server/api/routes/health.py, server/api/startup.py): what
/health reports, and /ready failing while migrations run or after a failed start."""

from __future__ import annotations

import contextlib
import sqlite3
import time
from collections.abc import Callable, Iterator

import psycopg
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.storage.migrations import MIGRATIONS
from server.storage.postgres import MIGRATION_LOCK
from server.storage.store import DATABASE_NAME
from tests.api.helpers import API, assert_problem, create_document

READY_S = 30.0


def _kind(settings: Settings) -> str:
    return "sqlite" if settings.database_url is None else "postgresql"


@contextlib.contextmanager
def _database(settings: Settings) -> Iterator[Callable]:
    """``run(sql)`` on the settings' database, outside the app (autocommit)."""
    if settings.database_url is None:
        settings.data_dir.mkdir(parents=True)
        connection = sqlite3.connect(settings.data_dir / DATABASE_NAME, isolation_level=None)
        try:
            yield connection.execute
        finally:
            connection.close()
    else:
        with psycopg.connect(settings.database_url.get_secret_value(), autocommit=True) as pg:
            yield pg.execute


def _lock_migrations(settings: Settings, run: Callable, *, held: bool) -> None:
    """Take (or give back) what a migrating process holds: SQLite's exclusive lock on the
    new file, or PostgreSQL's migration advisory lock."""
    if settings.database_url is None:
        run("BEGIN EXCLUSIVE" if held else "COMMIT")
    else:
        run(f"SELECT pg_advisory_{'' if held else 'un'}lock({MIGRATION_LOCK})")


def _wait_ready(client: TestClient) -> None:
    deadline = time.monotonic() + READY_S
    while client.get(f"{API}/ready").status_code != 200:
        assert time.monotonic() < deadline, "never became ready"
        time.sleep(0.05)


def test_health_reports_the_database(client, settings):
    """/health keeps status, schema version and renderer, and adds the database: its kind
    and that it answers."""
    response = client.get(f"{API}/health")
    assert response.status_code == 200
    assert response.json() == {
        "status": "ok",
        "schema_version": 1,
        "renderer": "not yet used",
        "database": {"kind": _kind(settings), "reachable": True},
        "gl_worker": {"state": "off", "detail": None},
        "render_queue": {"admitted": 0, "workers": 1, "waiting": 8},
        "memory": {"budget_bytes": settings.memory_budget_bytes, "reserved_bytes": 0},
    }


def test_ready_once_started(client, settings):
    """/ready is 200 once the start-up work is done, naming the database."""
    _wait_ready(client)
    response = client.get(f"{API}/ready")
    assert response.json() == {
        "ready": True,
        "database": {"kind": _kind(settings), "reachable": True},
    }


def test_ready_fails_while_migrations_run(settings):
    """While another process holds the migration lock, /ready is 503 (not-ready) and
    /health still answers; once the lock is released the migrations run and /ready is 200."""
    with _database(settings) as run:
        _lock_migrations(settings, run, held=True)
        with TestClient(create_app(settings)) as client:
            for _ in range(3):
                problem = assert_problem(client.get(f"{API}/ready"), 503)
                assert problem["type"].endswith(":not-ready") and "migrated" in problem["detail"]
            assert client.get(f"{API}/health").status_code == 200
            _lock_migrations(settings, run, held=False)
            _wait_ready(client)
            assert client.get(f"{API}/documents/nothing-here").status_code == 404


def test_ready_fails_after_a_failed_start(settings):
    """A database from a newer mock3d: the start-up fails, /ready and the store's routes
    answer 503 naming why, /health stays 200."""
    with _database(settings) as run:
        if settings.database_url is None:
            run(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
        else:
            run("CREATE TABLE schema_migrations (version BIGINT NOT NULL)")
            run(f"INSERT INTO schema_migrations VALUES ({len(MIGRATIONS) + 1})")
    with TestClient(create_app(settings)) as client:
        deadline = time.monotonic() + READY_S
        while "failed" not in (problem := client.get(f"{API}/ready").json())["detail"]:
            assert time.monotonic() < deadline, problem
            time.sleep(0.05)
        assert problem["status"] == 503 and "SchemaTooNewError" in problem["detail"]
        document = assert_problem(client.get(f"{API}/documents/any"), 503)
        assert "SchemaTooNewError" in document["detail"]
        assert client.get(f"{API}/health").status_code == 200


def test_health_and_ready_when_the_database_stops_answering(tmp_path):
    """A database file that turns unreadable (SQLite: overwritten): /health says it is not
    reachable, /ready answers 503 database-unavailable naming the file."""
    settings = Settings(data_dir=tmp_path / "data", render_backend="numpy", demo=False)
    with TestClient(create_app(settings)) as client:
        _wait_ready(client)
        for suffix in ("-wal", "-shm"):
            (settings.data_dir / f"{DATABASE_NAME}{suffix}").unlink(missing_ok=True)
        (settings.data_dir / DATABASE_NAME).write_bytes(b"no database here " * 512)
        health = client.get(f"{API}/health")
        assert health.status_code == 200
        assert health.json()["database"] == {"kind": "sqlite", "reachable": False}
        problem = assert_problem(client.get(f"{API}/ready"), 503)
        assert problem["type"].endswith(":database-unavailable")
        assert DATABASE_NAME in problem["detail"]


def test_a_stopped_postgresql_is_503_at_once_then_served_again(postgres, tmp_path):
    """While the PostgreSQL server is stopped (pg_ctl stop -m fast), a read is 503
    database-unavailable with Retry-After within seconds, not after the pool's 30 s
    wait, and /health says unreachable; once it is started again the read is 200."""
    settings = Settings(
        data_dir=tmp_path / "data",
        database_url=postgres.fresh_url(),
        render_backend="numpy",
        demo=False,
    )
    with TestClient(create_app(settings)) as client:
        _wait_ready(client)
        document_id, _ = create_document(client)
        url = f"{API}/documents/{document_id}"
        postgres.halt()
        try:
            for _ in range(3):  # the first finds the server gone, the next are refused at once
                started = time.monotonic()
                response = client.get(url)
                assert time.monotonic() - started < 10.0
                problem = assert_problem(response, 503)
                assert problem["type"].endswith(":database-unavailable")
                assert response.headers["retry-after"] == str(settings.retry_after_s)
            health = client.get(f"{API}/health")
            assert health.json()["database"] == {"kind": "postgresql", "reachable": False}
        finally:
            postgres.resume()
        deadline = time.monotonic() + READY_S
        while (response := client.get(url)).status_code != 200:
            assert response.status_code == 503 and time.monotonic() < deadline, response.text
            time.sleep(0.2)
        assert response.json()["id"] == document_id
