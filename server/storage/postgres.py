"""Document metadata in PostgreSQL: the :class:`MetadataStore` for several processes.

Chosen by a ``postgresql://`` URL (``MOCK3D_DATABASE_URL``). Connections come from a
pool (psycopg 3, ``psycopg_pool``), each checked before it is handed out. The rows and
their SQL are SQLite's (:mod:`server.storage.rows`); what differs is how transactions
are opened:

- writes run at ``READ COMMITTED``, and the version-guarded ``UPDATE`` / ``DELETE`` on
  the document's row comes first: it takes the row lock, so a concurrent write of the
  same document, in any process, waits, then re-checks ``version = expected`` against
  the committed row and finds it stale (0 rows: 412). That makes the ``If-Match`` check
  and the write one atomic step;
- reads run at ``REPEATABLE READ, READ ONLY``: a document's rows are read in several
  statements, and they must all see one snapshot.

Migrations (:mod:`server.storage.migrations`, the same list as SQLite's) run under a
transaction-level advisory lock, so processes starting together migrate once; the
version is kept in the one-row table ``schema_migrations``.

A database server that goes away fails requests at once (:class:`DatabaseUnavailableError`,
the API's 503), not after the pool's wait: a request waits for a pooled connection in
slices of :data:`CHECKOUT_SLICE_S`, and after a slice in vain, or a connection lost
mid-transaction, one thread tries a connection of its own (at most every
:data:`PROBE_INTERVAL_S`). While that fails every request is refused without waiting;
once it succeeds the pool is made anew, since the old one's reconnection attempts back
off for seconds.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import psycopg
from psycopg.conninfo import conninfo_to_dict
from psycopg.types.string import TextLoader
from psycopg_pool import ConnectionPool, PoolTimeout

from server.storage import rows
from server.storage.base import DatabaseUnavailableError
from server.storage.migrations import MIGRATIONS, check_known, statements

SCHEMES = ("postgresql://", "postgres://")
CONNECT_TIMEOUT_S = 10
POOL_TIMEOUT_S = 30.0
PING_TIMEOUT_S = 2.0
#: a request waits for a pooled connection this long before it asks whether the
#: database server is there at all
CHECKOUT_SLICE_S = 1.0
#: the least time between two connection attempts that check whether it is there
PROBE_INTERVAL_S = 1.0
#: libpq's least connect_timeout
PROBE_TIMEOUT_S = 2
#: pg_advisory_xact_lock key of migrations: "mock3d" in ASCII
MIGRATION_LOCK = 0x6D6F636B3364


class DatabaseUrlError(ValueError):
    """A ``MOCK3D_DATABASE_URL`` that is no PostgreSQL URL; the message says what is wrong."""


def parse_database_url(url: str) -> dict[str, str]:
    """The connection parameters of ``url``; raises :class:`DatabaseUrlError`.

    libpq accepts what it can parse and defers the rest to connect time; the port is
    checked here, so that a typo fails at start-up with its name.
    """
    if not url.startswith(SCHEMES):
        raise DatabaseUrlError(
            "must start with postgresql:// (e.g. postgresql://user:password@host:5432/mock3d);"
            " leave it unset for SQLite in the data folder"
        )
    try:
        params = {key: str(value) for key, value in conninfo_to_dict(url).items()}
    except psycopg.ProgrammingError as error:
        raise DatabaseUrlError(_first_line(error)) from error
    for port in params.get("port", "5432").split(","):
        if not (port.isdigit() and 1 <= int(port) <= 65535):
            raise DatabaseUrlError(f"port {port!r} is not a number from 1 to 65535")
    return params


def describe(params: dict[str, str]) -> str:
    """Which database ``params`` name, for messages (never the password)."""
    where = f"{params.get('host', 'the local socket')}:{params.get('port', '5432')}"
    user = f", user {params['user']!r}" if "user" in params else ""
    return f"PostgreSQL at {where}, database {params.get('dbname', '(default)')!r}{user}"


class PostgresMetadataStore(rows.RowStore):
    """Metadata in the PostgreSQL database of ``url``, through a pool of ``pool_size``.

    Connects once at construction, so that a wrong password, host or database name
    fails at start-up (:class:`DatabaseUnavailableError`, naming the database);
    :meth:`migrate` then brings the schema up to date.
    """

    kind = "postgresql"

    def __init__(self, url: str, *, pool_size: int = 10) -> None:
        params = parse_database_url(url)
        self.description = describe(params)
        self._url = url
        self._timeout: dict[str, Any] = {}
        if "connect_timeout" not in params:
            self._timeout["connect_timeout"] = CONNECT_TIMEOUT_S
        try:
            psycopg.connect(url, **self._timeout).close()
        except psycopg.Error as error:
            raise DatabaseUnavailableError(self._cannot(error)) from error
        self._pool_size = pool_size
        self._pool = self._new_pool()
        self._down: str | None = None  # why the server was found unreachable, till it answers
        self._probed = 0.0
        self._probing = threading.Lock()

    def _new_pool(self) -> ConnectionPool:
        pool: ConnectionPool = ConnectionPool(
            self._url,
            kwargs={"autocommit": True, **self._timeout},
            min_size=1,
            max_size=self._pool_size,
            open=False,
            configure=_configure,
            check=ConnectionPool.check_connection,
            timeout=POOL_TIMEOUT_S,
            name="mock3d",
        )
        pool.open()
        return pool

    def _cannot(self, error: psycopg.Error | str) -> str:
        reason = error if isinstance(error, str) else _first_line(error)
        return f"cannot use {self.description}: {reason}"

    @contextlib.contextmanager
    def _transaction(
        self, *, read_only: bool = False, timeout_s: float = POOL_TIMEOUT_S
    ) -> Iterator[_Connection]:
        down = self._unreachable()
        if down is not None:
            raise DatabaseUnavailableError(self._cannot(down))
        try:
            pool = self._pool
            connection = self._checkout(pool, timeout_s)
            try:
                with connection.transaction():
                    if read_only:
                        connection.execute(
                            "SET TRANSACTION ISOLATION LEVEL REPEATABLE READ, READ ONLY"
                        )
                    yield _Connection(connection)
            finally:
                pool.putconn(connection)  # a broken connection is discarded there
        except psycopg.OperationalError as error:
            self._probe()  # a lost server: the next requests are refused at once
            raise DatabaseUnavailableError(self._cannot(error)) from error

    def _checkout(self, pool: ConnectionPool, timeout_s: float) -> psycopg.Connection[Any]:
        """A pooled connection within ``timeout_s``, or PoolTimeout; an OperationalError
        at once where the server is found unreachable meanwhile."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                return pool.getconn(max(min(CHECKOUT_SLICE_S, left), 0.001))
            except PoolTimeout:
                if left <= CHECKOUT_SLICE_S:
                    raise
                down = self._probe()
                if down is not None:
                    raise psycopg.OperationalError(down) from None

    def _unreachable(self) -> str | None:
        """Why the server is unreachable, if it was found so and has not answered since
        (asked again at most every PROBE_INTERVAL_S); None when it is thought there."""
        if self._down is None or time.monotonic() - self._probed < PROBE_INTERVAL_S:
            return self._down
        return self._probe()

    def _probe(self) -> str | None:
        """Try a connection of our own (one thread at a time; the others take the last
        answer): None if it works, else libpq's reason. Back from unreachable, the pool
        is made anew."""
        if not self._probing.acquire(blocking=False):
            return self._down
        try:
            self._probed = time.monotonic()
            try:
                psycopg.connect(self._url, connect_timeout=PROBE_TIMEOUT_S).close()
            except psycopg.Error as error:
                self._down = _first_line(error)
                return self._down
            if self._down is not None:
                old, self._pool = self._pool, self._new_pool()
                # its connections died with the server; closing waits for its workers
                threading.Thread(target=old.close, name="mock3d-old-pool", daemon=True).start()
                self._down = None
            return None
        finally:
            self._probing.release()

    def _writing(self) -> contextlib.AbstractContextManager[_Connection]:
        return self._transaction()

    def _reading(self) -> contextlib.AbstractContextManager[_Connection]:
        return self._transaction(read_only=True)

    def migrate(self) -> int:
        """Bring the database to the latest schema, one migration per transaction."""
        while True:
            with self._transaction() as db:
                db.execute("SELECT pg_advisory_xact_lock(?)", (MIGRATION_LOCK,))
                db.execute("CREATE TABLE IF NOT EXISTS schema_migrations (version BIGINT NOT NULL)")
                row = db.execute("SELECT version FROM schema_migrations").fetchone()
                if row is None:
                    db.execute("INSERT INTO schema_migrations (version) VALUES (0)")
                current = 0 if row is None else int(row[0])
                check_known(current)
                if current == len(MIGRATIONS):
                    return current
                for statement in statements(current + 1, "postgresql"):
                    db.execute(statement)
                db.execute("UPDATE schema_migrations SET version = ?", (current + 1,))

    def ping(self) -> None:
        """``SELECT 1``; raises :class:`DatabaseUnavailableError` (also when no pooled
        connection is had within :data:`PING_TIMEOUT_S`)."""
        with self._transaction(read_only=True, timeout_s=PING_TIMEOUT_S) as db:
            db.execute("SELECT 1")

    def close(self) -> None:
        """Close the pool's connections."""
        self._pool.close()


class _Connection:
    """A pooled connection as :class:`server.storage.rows.Db`: ``?`` becomes ``%s``."""

    def __init__(self, connection: psycopg.Connection[Any]) -> None:
        self._connection = connection

    def execute(self, query: str, parameters: Sequence[Any] = ()) -> psycopg.Cursor[Any]:
        return self._connection.execute(_pyformat(query), parameters)

    def executemany(self, query: str, rows: Iterable[Sequence[Any]]) -> None:
        with self._connection.cursor() as cursor:
            cursor.executemany(_pyformat(query), rows)


def _pyformat(query: str) -> Any:
    # Any: psycopg types queries as LiteralString, which a built query cannot be
    return query.replace("?", "%s")


def _configure(connection: psycopg.Connection[Any]) -> None:
    # JSONB as its text, as SQLite gives it: rows.py parses settings itself
    connection.adapters.register_loader("jsonb", TextLoader)


def _first_line(error: Exception) -> str:
    return str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
