"""Twenty writers on one document with If-Match, against a live server."""

from __future__ import annotations

import threading
import time
from collections import Counter

from server.storage.sqlite import SQLiteMetadataStore
from tests.api.helpers import API, auth
from tests.api.live import LiveServer

WRITERS = 20
DEADLINE_S = 90.0
MAX_TRIES = 200


def _writer(server, document_id, token, mark, barrier, log, lock) -> None:
    """Read, append ``mark`` to the title, write with If-Match; retry on 412 until it wins."""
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
                log.append((version, mark, response.status_code))
            if response.status_code == 200 or time.time() > deadline:
                return
            assert response.status_code == 412, response.text


def test_twenty_writers_one_winner_per_version(tmp_path):
    """Exactly one write wins per version, no update is lost, the rows stay sound."""
    data_dir = tmp_path / "data"
    with LiveServer(data_dir) as server:
        with server.client() as client:
            created = client.post(f"{API}/documents", json={"title": "start"}).json()
        document_id, token = created["id"], created["edit_token"]
        barrier, lock, log = threading.Barrier(WRITERS), threading.Lock(), []
        threads = [
            threading.Thread(
                target=_writer, args=(server, document_id, token, f"w{i}", barrier, log, lock)
            )
            for i in range(WRITERS)
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(DEADLINE_S + 30)
        with server.client() as client:
            final = client.get(f"{API}/documents/{document_id}").json()
    wins = Counter(version for version, _, status in log if status == 200)
    assert sorted(wins) == list(range(1, WRITERS + 1)) and set(wins.values()) == {1}
    first_round = [status for version, _, status in log if version == 1]
    assert first_round.count(200) == 1 and first_round.count(412) == WRITERS - 1
    assert {status for _, _, status in log} <= {200, 412}
    marks = final["document"]["title"].split(",")
    assert marks[0] == "start" and sorted(marks[1:]) == sorted(f"w{i}" for i in range(WRITERS))
    assert final["version"] == WRITERS + 1
    metadata = SQLiteMetadataStore(data_dir / "mock3d.sqlite3")
    assert metadata.integrity_check() == "ok"
    assert metadata.get(document_id).document.title == final["document"]["title"]
