"""Storage fixtures: a document store on each metadata back end, and raw SQL beside it."""

from __future__ import annotations

import contextlib
import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import psycopg
import pytest

from server.storage.store import DATABASE_NAME, DocumentStore, open_store

Sql = Callable[..., list[Any]]


@pytest.fixture
def store(tmp_path: Path, database_url: str | None) -> Iterator[DocumentStore]:
    """A migrated store on a fresh data folder, on each back end."""
    opened = open_store(tmp_path / "data", database_url=database_url)
    opened.prepare()
    try:
        yield opened
    finally:
        opened.close()


@pytest.fixture
def sql(store: DocumentStore, tmp_path: Path, database_url: str | None) -> Iterator[Sql]:
    """``sql(query, *parameters)``: one statement on the store's database, outside the
    store (autocommit, ``?`` placeholders, foreign keys on); the rows it returns."""
    with contextlib.ExitStack() as stack:
        if database_url is None:
            sqlite = sqlite3.connect(tmp_path / "data" / DATABASE_NAME, isolation_level=None)
            stack.callback(sqlite.close)
            sqlite.execute("PRAGMA foreign_keys = ON")
            yield lambda query, *parameters: sqlite.execute(query, parameters).fetchall()
        else:
            pg = stack.enter_context(psycopg.connect(database_url, autocommit=True))

            def run(query: str, *parameters: Any) -> list[Any]:
                cursor = pg.execute(query.replace("?", "%s"), parameters)
                return cursor.fetchall() if cursor.description else []

            yield run
