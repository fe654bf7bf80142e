"""Document metadata in SQLite: the embedded default :class:`MetadataStore`.

The database runs in WAL mode with foreign keys on and ``synchronous = FULL``; every
write is one ``BEGIN IMMEDIATE`` transaction, so readers never see half a document and a
killed process loses at most the transaction in flight. ``BEGIN IMMEDIATE`` takes
SQLite's write lock, a lock on the file, so the compare-and-swap of
:func:`server.storage.rows.replace` is atomic across the processes of one machine too;
a writer that finds the lock taken waits up to :data:`BUSY_TIMEOUT_S`, then fails with
:class:`DatabaseUnavailableError` (503 ``database-unavailable``, to be retried), having
written nothing.

Each call opens its own connection: connections are cheap for SQLite, and this keeps the
store safe to call from any thread of the web server's pool.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
from collections.abc import Iterator

from server.storage import rows
from server.storage.base import DatabaseUnavailableError
from server.storage.migrations import MIGRATIONS, check_known, statements

BUSY_TIMEOUT_S = 30.0
PING_TIMEOUT_S = 2.0


class SQLiteMetadataStore(rows.RowStore):
    """Metadata in the SQLite file ``path`` (created on first use; :meth:`migrate`)."""

    kind = "sqlite"

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)

    @contextlib.contextmanager
    def _connect(self, timeout_s: float | None = None) -> Iterator[sqlite3.Connection]:
        wait_s = BUSY_TIMEOUT_S if timeout_s is None else timeout_s
        connection = sqlite3.connect(
            self.path, timeout=wait_s, isolation_level=None, check_same_thread=False
        )
        try:
            connection.execute("PRAGMA foreign_keys = ON")
            connection.execute("PRAGMA synchronous = FULL")
            yield connection
        except sqlite3.OperationalError as error:
            # SQLITE_BUSY past the wait: another writer holds the lock (a service that
            # is too busy, not a broken request)
            if "locked" not in str(error) and "busy" not in str(error):
                raise
            raise DatabaseUnavailableError(
                f"SQLite at {self.path} stayed locked by another writer for {wait_s:g} s: {error}"
            ) from error
        finally:
            connection.close()

    @contextlib.contextmanager
    def _transaction(self, begin: str = "BEGIN IMMEDIATE") -> Iterator[sqlite3.Connection]:
        # a plain BEGIN for reads: one snapshot for the document and all its rows
        with self._connect() as connection:
            connection.execute(begin)
            try:
                yield connection
            except BaseException:
                connection.execute("ROLLBACK")
                raise
            connection.execute("COMMIT")

    def _writing(self) -> contextlib.AbstractContextManager[sqlite3.Connection]:
        return self._transaction()

    def _reading(self) -> contextlib.AbstractContextManager[sqlite3.Connection]:
        return self._transaction("BEGIN")

    def migrate(self) -> int:
        """Bring the database to the latest schema (WAL on); return the version."""
        with self._connect() as connection:
            connection.execute("PRAGMA journal_mode = WAL")
            while True:
                current = _user_version(connection)
                check_known(current)
                if current == len(MIGRATIONS):
                    return current
                _apply(connection, current + 1)

    def ping(self) -> None:
        """Read the schema version: raises :class:`DatabaseUnavailableError` if the file is
        unusable (or locked for longer than :data:`PING_TIMEOUT_S`)."""
        try:
            with self._connect(PING_TIMEOUT_S) as connection:
                _user_version(connection)
        except sqlite3.Error as error:
            raise DatabaseUnavailableError(f"cannot use SQLite at {self.path}: {error}") from error

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` (``'ok'`` when the file is sound)."""
        with self._connect() as db:
            return str(db.execute("PRAGMA integrity_check").fetchone()[0])

    def close(self) -> None:
        """Nothing to release: every call closes its own connection."""


def _user_version(connection: sqlite3.Connection) -> int:
    return int(connection.execute("PRAGMA user_version").fetchone()[0])


def _apply(connection: sqlite3.Connection, target: int) -> None:
    connection.execute("BEGIN IMMEDIATE")
    try:
        # another process may have migrated while this one waited for the lock
        if _user_version(connection) == target - 1:
            for statement in statements(target, "sqlite"):
                connection.execute(statement)
            connection.execute(f"PRAGMA user_version = {int(target)}")
        connection.execute("COMMIT")
    except BaseException:
        connection.execute("ROLLBACK")
        raise
