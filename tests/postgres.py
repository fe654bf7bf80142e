"""A real PostgreSQL server for the tests: ``initdb`` and ``pg_ctl`` in a temporary folder.

The server listens on 127.0.0.1 on a free port (and a Unix socket in its folder), runs
without fsync (a test database need not survive a power cut), and is stopped and
removed by :meth:`PostgresServer.stop`. ``initdb`` refuses to run as root, so as root
every server command runs as the ``postgres`` user (``runuser``), which owns the folder.
Each test gets a schema of its own (:meth:`PostgresServer.fresh_url`): the URL's
``search_path`` points there, so the store's migrations run afresh and tests never see
each other's rows.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path
from urllib.parse import quote

import psycopg

BIN_DIRS = sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True)
USER = "mock3d"
DATABASE = "mock3d"
START_TIMEOUT_S = 60
_schemas = itertools.count()


def server_binaries() -> Path | None:
    """The folder of ``initdb`` and ``pg_ctl``: ``$PG_BIN``, Debian's newest, or PATH."""
    candidates = [Path(os.environ["PG_BIN"])] if "PG_BIN" in os.environ else BIN_DIRS
    for folder in candidates:
        if (folder / "initdb").is_file() and (folder / "pg_ctl").is_file():
            return folder
    found = shutil.which("initdb")
    return Path(found).parent if found else None


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class PostgresServer:
    """One PostgreSQL cluster in a fresh temporary folder; :meth:`start`, :meth:`stop`."""

    def __init__(self, binaries: Path) -> None:
        self.binaries = binaries
        self.root = Path(tempfile.mkdtemp(prefix="mock3d-pg-"))
        self.data = self.root / "data"
        self.port = 0
        self._as_postgres = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        if self._as_postgres:
            shutil.chown(self.root, "postgres", "postgres")

    def _run(self, *command: str) -> None:
        subprocess.run(
            [*self._as_postgres, *command],
            check=True,
            capture_output=True,
            timeout=START_TIMEOUT_S,
            cwd=self.root,
        )

    def start(self) -> PostgresServer:
        """initdb, then start the server and wait until it takes connections."""
        initdb = str(self.binaries / "initdb")
        self._run(
            initdb,
            "-D",
            str(self.data),
            "-A",
            "trust",
            "-U",
            USER,
            "-E",
            "UTF8",
            "--no-sync",
            "--no-instructions",
        )
        self.port = _free_port()
        self._launch()
        with psycopg.connect(self.url("postgres"), autocommit=True) as connection:
            connection.execute(f"CREATE DATABASE {DATABASE}")
        return self

    def _launch(self) -> None:
        options = (
            f"-p {self.port} -c listen_addresses=127.0.0.1 -k {self.root} -c fsync=off"
            " -c synchronous_commit=off -c full_page_writes=off -c max_connections=200"
        )
        pg_ctl = str(self.binaries / "pg_ctl")
        log = str(self.root / "server.log")
        try:
            self._run(
                pg_ctl,
                "-D",
                str(self.data),
                "-o",
                options,
                "-l",
                log,
                "-w",
                "-t",
                str(START_TIMEOUT_S),
                "start",
            )
        except subprocess.CalledProcessError as error:
            text = Path(log).read_text(errors="replace") if Path(log).exists() else ""
            raise RuntimeError(f"PostgreSQL did not start: {error.stderr!r}\n{text}") from error

    def halt(self) -> None:
        """Stop the server (fast shutdown: sessions are ended, transactions in flight
        roll back), keeping its data for :meth:`resume`."""
        self._run(str(self.binaries / "pg_ctl"), "-D", str(self.data), "-m", "fast", "-w", "stop")

    def resume(self) -> None:
        """Start a :meth:`halt` ed server again, on the same port."""
        self._launch()

    def url(self, database: str = DATABASE) -> str:
        """A URL of the server's ``database`` as the superuser."""
        return f"postgresql://{USER}@127.0.0.1:{self.port}/{database}"

    def fresh_url(self) -> str:
        """The URL of a new, empty schema (its own ``search_path``)."""
        schema = f"test_{os.getpid()}_{next(_schemas)}"
        with psycopg.connect(self.url(), autocommit=True) as connection:
            connection.execute(f"CREATE SCHEMA {schema}")
        return f"{self.url()}?options={quote(f'-csearch_path={schema}')}"

    def stop(self) -> None:
        """Stop the server (fast shutdown) and remove its folder."""
        if (self.data / "postmaster.pid").exists():
            with contextlib.suppress(subprocess.SubprocessError):
                self._run(
                    str(self.binaries / "pg_ctl"),
                    "-D",
                    str(self.data),
                    "-m",
                    "fast",
                    "-w",
                    "-t",
                    "30",
                    "stop",
                )
        shutil.rmtree(self.root, ignore_errors=True)
