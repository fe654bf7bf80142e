"""Renders through the API: bounded queue (503 + Retry-After), cache, light overrides."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient

import server.api.rendering as rendering
from server.api.app import create_app
from server.api.settings import Settings
from server.storage.codecs import decode_png
from tests.api.helpers import API, add_dome, assert_problem, create_document


@pytest.fixture
def counted(monkeypatch):
    """render_with wrapped: counts calls, and blocks while ``gate`` is clear."""
    real = rendering.render_with
    state = {"calls": 0, "gate": threading.Event(), "entered": threading.Event()}
    state["gate"].set()

    def wrapper(*args, **kwargs):
        state["calls"] += 1
        state["entered"].set()
        assert state["gate"].wait(30)
        return real(*args, **kwargs)

    monkeypatch.setattr(rendering, "render_with", wrapper)
    return state


@pytest.fixture
def one_slot(tmp_path):
    """An app whose numpy renderer takes one job at a time, Retry-After 7."""
    settings = Settings(
        data_dir=tmp_path / "d",
        render_backend="numpy",
        demo=False,
        render_workers=1,
        render_queue=0,
        retry_after_s=7,
    )
    with TestClient(create_app(settings)) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        yield client, f"{API}/documents/{document_id}"


def test_full_render_queue_is_503_with_retry_after(one_slot, counted):
    """While the one render slot is busy another render is refused at once: 503, Retry-After."""
    client, url = one_slot
    counted["gate"].clear()
    first: dict[str, int] = {}
    worker = threading.Thread(
        target=lambda: first.update(status=client.get(f"{url}/render.png").status_code)
    )
    worker.start()
    assert counted["entered"].wait(30)
    busy = client.get(f"{url}/render.png?width=16")
    counted["gate"].set()
    worker.join(30)
    body = assert_problem(busy, 503)
    assert busy.headers["retry-after"] == "7" and body["type"].endswith("renderer-busy")
    assert first["status"] == 200
    assert client.get(f"{url}/render.png?width=16").status_code == 200  # free again


def test_render_is_cached_by_version_and_parameters(one_slot, counted):
    """The same version and parameters render once; other parameters render anew."""
    client, url = one_slot
    a = client.get(f"{url}/render.png")
    b = client.get(f"{url}/render.png")
    assert a.content == b.content and a.headers["etag"] == b.headers["etag"]
    assert counted["calls"] == 1
    c = client.get(f"{url}/render.png?light=point:30,30,20")
    assert counted["calls"] == 2 and c.headers["etag"] != a.headers["etag"]
    assert not np.array_equal(decode_png(a.content), decode_png(c.content))
    # the image at rest (the dense reference's settings on numpy) is another render
    d = client.get(f"{url}/render.png?converged=true")
    assert d.status_code == 200 and counted["calls"] == 3
    assert d.headers["etag"] not in (a.headers["etag"], c.headers["etag"])
    assert client.get(f"{url}/render.png?converged=maybe").status_code == 422


def test_render_width_keeps_aspect(client):
    """width=W renders W × round(H·W/W0) pixels."""
    document_id, token = create_document(client, canvas={"width": 32, "height": 16})
    assert add_dome(client, document_id, token, 1).status_code == 201
    response = client.get(f"{API}/documents/{document_id}/render.png?width=20")
    assert response.status_code == 200
    assert decode_png(response.content).shape == (10, 20, 4)
