"""Shared fixtures: strict floating point for every test; the two metadata back ends."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from tests.postgres import PostgresServer, server_binaries

BACKENDS = ("sqlite", "postgresql")


@pytest.fixture(autouse=True)
def _strict_floats() -> Iterator[None]:
    """Turn numpy's silent NaN/inf production into errors (underflow to 0 is benign)."""
    old = np.seterr(all="raise", under="ignore")
    try:
        yield
    finally:
        np.seterr(**old)


@pytest.fixture(scope="session")
def postgres() -> Iterator[PostgresServer]:
    """A PostgreSQL server of this test session, started on first use, stopped at the end
    (also when tests fail)."""
    binaries = server_binaries()
    if binaries is None:
        pytest.skip("no PostgreSQL server (initdb) here: scripts/system-deps.sh installs it")
    server = PostgresServer(binaries)
    try:
        yield server.start()
    finally:
        server.stop()


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest) -> str | None:
    """Each back end in turn: None (SQLite in the data folder) or a fresh PostgreSQL
    schema's URL."""
    if request.param == "sqlite":
        return None
    server: PostgresServer = request.getfixturevalue("postgres")
    return server.fresh_url()
