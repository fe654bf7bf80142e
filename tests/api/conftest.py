"""API fixtures: the real app on a temporary data folder, through TestClient, on each
metadata back end (``database_url``: SQLite in the folder, or a PostgreSQL schema)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings


@pytest.fixture
def settings(tmp_path: Path, database_url: str | None) -> Settings:
    """Settings on a fresh data folder and database; numpy renders (tiny canvases), no demo."""
    return Settings(
        data_dir=tmp_path / "data", database_url=database_url, render_backend="numpy", demo=False
    )


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    """A client of ``create_app(settings)``, lifespan started."""
    with TestClient(create_app(settings)) as test_client:
        yield test_client
