"""Twenty writers on one document with If-Match, against live servers: one process, two
processes on one database and blob folder, and one server of two worker processes; and a
write through one process seen through the other (ETag, document, render)."""

from __future__ import annotations

import contextlib
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.storage.sqlite import SQLiteMetadataStore
from server.storage.store import open_store
from tests.api.helpers import API, add_dome, auth
from tests.api.live import LiveServer

WRITERS = 20
DEADLINE_S = 90.0
MAX_TRIES = 200


def _writer(server, document_id, token, mark, barrier, log, lock) -> None:
    """Read, append ``mark`` to the title, write with If-Match; on 412 re-read and retry
    until it wins."""
    with server.client() as client:
        first, deadline = True, time.time() + DEADLINE_S
        for _ in range(MAX_TRIES):
            current = client.get(f"{API}/documents/{document_id}").json()
            if first:
                barrier.wait(30)  # every writer has read the same version before anyone writes
                first = False
            version, title = current["version"], current["document"]["title"]
            response = client.patch(
                f"{API}/documents/{document_id}",
                headers=auth(token, version),
                json={"title": f"{title},{mark}"},
            )
            with lock:
                log.append((version, mark, response.status_code, server.url))
            if response.status_code == 200 or time.time() > deadline:
                return
            assert response.status_code == 412, response.text


def _race(servers: list[LiveServer]) -> tuple[list[tuple[int, str, int, str]], dict]:
    """WRITERS writers on one new document, writer i through ``servers[i % n]``; the log
    of every attempt (version read, mark, status, server) and the final document."""
    with servers[0].client() as client:
        created = client.post(f"{API}/documents", json={"title": "start"}).json()
    document_id, token = created["id"], created["edit_token"]
    barrier, lock, log = threading.Barrier(WRITERS), threading.Lock(), []
    threads = [
        threading.Thread(
            target=_writer,
            args=(servers[i % len(servers)], document_id, token, f"w{i}", barrier, log, lock),
        )
        for i in range(WRITERS)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(DEADLINE_S + 30)
    with servers[-1].client() as client:
        final = client.get(f"{API}/documents/{document_id}").json()
    return log, final


def _assert_no_lost_update(log: list[tuple[int, str, int, str]], final: dict) -> None:
    """One winner per version, every writer's mark in the title, version = writes + 1."""
    wins = Counter(version for version, _, status, _ in log if status == 200)
    assert sorted(wins) == list(range(1, WRITERS + 1)) and set(wins.values()) == {1}
    first_round = [status for version, _, status, _ in log if version == 1]
    assert first_round.count(200) == 1 and first_round.count(412) == WRITERS - 1
    assert {status for _, _, status, _ in log} <= {200, 412}
    marks = final["document"]["title"].split(",")
    assert marks[0] == "start" and sorted(marks[1:]) == sorted(f"w{i}" for i in range(WRITERS))
    assert final["version"] == WRITERS + 1


@contextlib.contextmanager
def _servers(count: int, data_dir: Path, database_url: str | None) -> Iterator[list[LiveServer]]:
    """``count`` separate ``mock3d serve`` processes on one data folder and database."""
    with contextlib.ExitStack() as stack:
        yield [
            stack.enter_context(LiveServer(data_dir, database_url=database_url))
            for _ in range(count)
        ]


def _assert_database_sound(data_dir: Path, database_url: str | None, final: dict) -> None:
    if database_url is None:
        assert SQLiteMetadataStore(data_dir / "mock3d.sqlite3").integrity_check() == "ok"
    store = open_store(data_dir, database_url=database_url)
    try:
        assert store.get(final["id"]).document.title == final["document"]["title"]
    finally:
        store.close()


def test_twenty_writers_one_winner_per_version(tmp_path, database_url):
    """Exactly one write wins per version, no update is lost, the rows stay sound."""
    data_dir = tmp_path / "data"
    with _servers(1, data_dir, database_url) as servers:
        log, final = _race(servers)
    _assert_no_lost_update(log, final)
    _assert_database_sound(data_dir, database_url, final)


def test_two_processes_twenty_writers_lose_no_update(tmp_path, database_url):
    """Two server processes on one database and one blob folder, the writers split between
    them (each retrying on 412): one winner per version, 0 lost updates, version = 21."""
    data_dir = tmp_path / "data"
    with _servers(2, data_dir, database_url) as servers:
        log, final = _race(servers)
    _assert_no_lost_update(log, final)
    won_through = Counter(url for _, _, status, url in log if status == 200)
    assert sorted(won_through.values()) == [WRITERS // 2, WRITERS // 2]
    _assert_database_sound(data_dir, database_url, final)


def _children(pid: int) -> list[int]:
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    return [int(child) for child in text.split()]


def test_workers_twenty_writers_lose_no_update(tmp_path, database_url):
    """mock3d serve --workers 2 runs two worker processes on the one port, and twenty
    writers through it lose no update."""
    data_dir = tmp_path / "data"
    with LiveServer(data_dir, database_url=database_url, args=["--workers", "2"]) as server:
        assert server.process is not None
        workers = [
            pid
            for pid in _children(server.process.pid)
            if "spawn_main" in Path(f"/proc/{pid}/cmdline").read_text(errors="replace")
        ]
        assert len(workers) == 2
        log, final = _race([server])
    _assert_no_lost_update(log, final)
    _assert_database_sound(data_dir, database_url, final)


@pytest.fixture
def two_servers(tmp_path, database_url) -> Iterator[list[LiveServer]]:
    """Two server processes on one data folder and database."""
    with _servers(2, tmp_path / "data", database_url) as servers:
        yield servers


def test_write_through_one_process_is_seen_through_the_other(two_servers):
    """A change through A shows through B at once: B's ETag, document and render are the
    new version's, not a copy B cached before the write."""
    a, b = two_servers
    with a.client() as through_a, b.client() as through_b:
        created = through_a.post(
            f"{API}/documents", json={"title": "seen", "render": {"ao": "off"}}
        )
        document_id, token = created.json()["id"], created.json()["edit_token"]
        assert add_dome(through_a, document_id, token, 1).status_code == 201
        url = f"{API}/documents/{document_id}"
        before = through_b.get(url)
        render_before = through_b.get(f"{url}/render.png")  # now cached in B
        assert before.headers["ETag"] == '"2"' and render_before.status_code == 200
        moved = through_a.put(
            f"{url}/lights",
            headers=auth(token, 2),
            json={"lights": [{"kind": "point", "position": [4, 4, 40]}]},
        )
        assert moved.status_code == 200, moved.text
        after = through_b.get(url)
        assert after.headers["ETag"] == '"3"'
        assert after.json()["document"]["lights"][0]["position"] == [4.0, 4.0, 40.0]
        render_after = through_b.get(f"{url}/render.png")
        assert render_after.headers["ETag"] != render_before.headers["ETag"]
        assert render_after.content != render_before.content
        assert render_after.content == through_a.get(f"{url}/render.png").content
        stale = through_b.patch(url, headers=auth(token, 2), json={"title": "late"})
        assert stale.status_code == 412 and stale.headers["ETag"] == '"3"'
