"""Limits that protect an instance: the render queue and the memory budget."""

from __future__ import annotations

import io
import sys
import threading
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from PIL import Image

import server.api.rendering as rendering
from server.api.app import create_app
from server.api.settings import Settings
from tests.api.helpers import API, add_dome, assert_problem, auth, create_document

BOMB_SIDE = 6300


@pytest.fixture
def gated(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """render_with blocks while ``gate`` is clear and counts the renders that entered."""
    real = rendering.render_with
    state: dict[str, Any] = {"gate": threading.Event(), "entered": 0}
    state["gate"].set()
    lock = threading.Lock()

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with lock:
            state["entered"] += 1
        assert state["gate"].wait(30)
        return real(*args, **kwargs)

    monkeypatch.setattr(rendering, "render_with", wrapper)
    return state


def _app(tmp_path: Path, **fields: Any) -> TestClient:
    settings = Settings(data_dir=tmp_path / "d", render_backend="numpy", demo=False, **fields)
    return TestClient(create_app(settings))


def _wait_for(condition: Any, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def test_render_queue_full_is_503_then_drains(tmp_path, gated):
    """One running and two waiting: a fourth render is 503 with Retry-After; a cached one
    is still served; once drained every render succeeds."""
    with _app(tmp_path, render_workers=1, render_queue=2, retry_after_s=3) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        url = f"{API}/documents/{document_id}/render.png"
        assert client.get(f"{url}?width=8").status_code == 200  # cached from now on
        gated["gate"].clear()
        statuses: dict[int, int] = {}
        threads = [
            threading.Thread(
                target=lambda w=w: statuses.update({w: client.get(f"{url}?width={w}").status_code})
            )
            for w in (9, 10, 11)
        ]
        for thread in threads:
            thread.start()
        renderer = client.app.state.renderer  # type: ignore[attr-defined]
        _wait_for(lambda: renderer.queue.admitted == 3 and gated["entered"] == 2)
        busy = client.get(f"{url}?width=12")
        cached = client.get(f"{url}?width=8")
        gated["gate"].set()
        for thread in threads:
            thread.join(30)
        body = assert_problem(busy, 503)
        assert busy.headers["retry-after"] == "3" and body["type"].endswith("renderer-busy")
        assert cached.status_code == 200
        assert statuses == {9: 200, 10: 200, 11: 200}
        assert gated["entered"] == 4  # one render only ever ran at once: no more entered
        assert client.get(f"{url}?width=12").status_code == 200


def test_limit_settings_are_validated(tmp_path):
    """A bad worker or queue count, or a budget under 64 MiB, is an error naming it."""
    for field, value in (
        ("render_workers", 0),
        ("render_queue", -1),
        ("memory_budget_bytes", 1 << 20),
    ):
        with pytest.raises(ValueError, match=field):
            Settings(data_dir=tmp_path, **{field: value})


def _bomb_of(side: int) -> bytes:
    """A ``side``² all-zero RGBA PNG (a zlib bomb)."""
    buffer = io.BytesIO()
    Image.new("RGBA", (side, side)).save(buffer, format="PNG")
    return buffer.getvalue()


def _bomb() -> bytes:
    """A 6300×6300 all-zero RGBA PNG: about 154 KB that decode to 159 MB."""
    return _bomb_of(BOMB_SIDE)


@pytest.fixture(scope="module")
def bomb() -> bytes:
    return _bomb()


def _upload(client: TestClient, document_id: str, token: str, data: bytes, name: str) -> Any:
    return client.post(
        f"{API}/documents/{document_id}/layers",
        headers=auth(token, 1),
        files={"shape": ("bomb.png", data)},
        data={"id": name},
    )


def test_bomb_render_past_the_budget_is_refused_cleanly(tmp_path, bomb):
    """The bomb is accepted as a shape map; rendering it needs more than a 1 GiB budget:
    413 naming the budget, and the process goes on serving."""
    with _app(tmp_path, memory_budget_bytes=1 << 30) as client:
        document_id, token = create_document(client)
        assert _upload(client, document_id, token, bomb, "bomb").status_code == 201
        refused = client.get(f"{API}/documents/{document_id}/render.png?width=16")
        body = assert_problem(refused, 413)
        assert "MOCK3D_MEMORY_BUDGET_BYTES" in body["detail"]
        assert client.app.state.memory.reserved == 0  # type: ignore[attr-defined]


@pytest.fixture
def sampled_rss() -> Iterator[dict[str, int]]:
    """The process's resident bytes, sampled every 5 ms while the test runs."""
    page = 4096
    state = {"start": 0, "peak": 0}
    stop = threading.Event()

    def rss() -> int:
        return int(Path("/proc/self/statm").read_text().split()[1]) * page

    def sample() -> None:
        while not stop.is_set():
            state["peak"] = max(state["peak"], rss())
            time.sleep(0.005)

    state["start"] = state["peak"] = rss()
    thread = threading.Thread(target=sample)
    thread.start()
    yield state
    stop.set()
    thread.join(5)


def test_concurrent_bombs_stay_within_the_budget(tmp_path, bomb, sampled_rss, capsys):
    """Four bombs at once against a 1.1 GB budget: those admitted decode, the others are
    503 with Retry-After, and memory never grows past the budget."""
    budget = 1_100_000_000
    with _app(tmp_path, memory_budget_bytes=budget, retry_after_s=2) as client:
        ids = [create_document(client) for _ in range(4)]
        answers: list[Any] = []
        tracemalloc.start()
        try:
            threads = [
                threading.Thread(
                    target=lambda i=i, t=t: answers.append(_upload(client, i, t, bomb, "b"))
                )
                for i, t in ids
            ]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join(60)
            traced_peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        statuses = sorted(answer.status_code for answer in answers)
        for answer in answers:
            if answer.status_code == 503:
                assert answer.headers["retry-after"] == "2"
                assert assert_problem(answer, 503)["type"].endswith("memory-busy")
        rss_growth = sampled_rss["peak"] - sampled_rss["start"]
        with capsys.disabled():
            sys.stderr.write(  # the figures the issue asks for, shown with -s
                f"\nbombs {statuses}: tracemalloc peak {traced_peak / 1e6:.0f} MB, "
                f"RSS growth {rss_growth / 1e6:.0f} MB, budget {budget / 1e6:.0f} MB\n"
            )
        assert 201 in statuses and 503 in statuses and len(statuses) == 4
        assert set(statuses) <= {201, 503}
        assert traced_peak < budget and rss_growth < budget
        assert client.app.state.memory.reserved == 0  # type: ignore[attr-defined]


def test_build_past_the_budget_is_503(tmp_path):
    """An inflation whose estimate does not fit beside what other work holds is 503 with
    Retry-After, and releases what the request held."""
    artwork = io.BytesIO()
    Image.new("RGBA", (512, 512), (200, 100, 50, 255)).save(artwork, format="PNG")
    with _app(tmp_path, memory_budget_bytes=80_000_000) as client:
        document_id, token = create_document(client, canvas={"width": 512, "height": 512})
        memory = client.app.state.memory  # type: ignore[attr-defined]
        with memory.reserve(20_000_000, "other work"):
            response = client.post(
                f"{API}/documents/{document_id}/layers",
                headers=auth(token, 1),
                files={"artwork": ("art.png", artwork.getvalue())},
            )
        body = assert_problem(response, 503)
        assert body["type"].endswith("memory-busy") and "inflating form.artwork" in body["detail"]
        assert memory.reserved == 0


def test_request_past_its_deadline_is_503_and_its_work_ends_later(tmp_path, gated):
    """A render still running at the deadline is answered 503 request-timeout with
    Retry-After; the render goes on, keeps its queue place and memory until it ends, and
    its PNG is then served from the cache."""
    with _app(tmp_path, request_timeout_s=0.5, retry_after_s=4) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        url = f"{API}/documents/{document_id}/render.png?width=9"
        gated["gate"].clear()
        late = client.get(url)
        body = assert_problem(late, 503)
        assert body["type"].endswith("request-timeout") and late.headers["retry-after"] == "4"
        renderer = client.app.state.renderer  # type: ignore[attr-defined]
        memory = client.app.state.memory  # type: ignore[attr-defined]
        assert renderer.queue.admitted == 1 and memory.reserved > 0
        gated["gate"].set()
        _wait_for(lambda: renderer.queue.admitted == 0 and memory.reserved == 0)
        assert client.get(url).status_code == 200 and gated["entered"] == 1


def test_request_timeout_setting_is_validated(tmp_path):
    """A deadline of zero or less is an error naming the setting."""
    with pytest.raises(ValueError, match="request_timeout_s"):
        Settings(data_dir=tmp_path, request_timeout_s=0)


def test_bundle_import_decodes_within_the_budget(tmp_path):
    """A .mock3d import decodes each image against the budget: with it all held
    elsewhere the import is 503 memory-busy and creates nothing; freed, it passes."""
    with _app(tmp_path, memory_budget_bytes=80_000_000) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        bundle = client.get(f"{API}/documents/{document_id}/export.mock3d").content
        memory = client.app.state.memory  # type: ignore[attr-defined]
        files = {"file": ("d.mock3d", bundle)}
        with memory.reserve(memory.total_bytes - 100, "other work"):
            refused = client.post(f"{API}/documents/import", files=files, headers=auth(token))
        body = assert_problem(refused, 503)
        assert body["type"].endswith("memory-busy") and "form.file" in body["detail"]
        assert client.get(f"{API}/documents", headers=auth(token)).json()["count"] == 1
        imported = client.post(f"{API}/documents/import", files=files, headers=auth(token))
        assert imported.status_code == 201 and memory.reserved == 0
        assert client.get(f"{API}/documents", headers=auth(token)).json()["count"] == 2


def test_decoding_a_stored_image_is_admitted_against_the_budget(tmp_path):
    """A render whose image is not in the decoded-image cache (a fresh process) holds the
    decode's estimate first: with the budget all held elsewhere it is 503 memory-busy
    naming the decode, before anything is decoded; freed, it renders."""
    with _app(tmp_path, memory_budget_bytes=400_000_000) as client:
        document_id, token = create_document(client)
        assert _upload(client, document_id, token, _bomb_of(2000), "b").status_code == 201
    with _app(tmp_path, memory_budget_bytes=400_000_000) as client:  # an empty image cache
        memory = client.app.state.memory  # type: ignore[attr-defined]
        url = f"{API}/documents/{document_id}/render.png?width=16"
        with memory.reserve(memory.total_bytes - 1_000_000, "other work"):
            refused = client.get(url)
        body = assert_problem(refused, 503)
        assert "decoding a stored image" in body["detail"] and memory.reserved == 0
        assert client.get(url).status_code == 200 and memory.reserved == 0
