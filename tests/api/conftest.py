"""API fixtures: the real app on a temporary data folder, through TestClient."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    """Settings on a fresh data folder; numpy renders (tiny canvases), no demo."""
    return Settings(data_dir=tmp_path / "data", render_backend="numpy", demo=False)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    """A client of ``create_app(settings)``, lifespan started."""
    with TestClient(create_app(settings)) as test_client:
        yield test_client
