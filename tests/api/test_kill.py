"""A server killed with SIGKILL during an upload restarts with every document intact."""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx2
import pytest

from server.storage.codecs import decode_png
from server.storage.sqlite import SQLiteMetadataStore
from tests.api.helpers import API, auth, painting_png, shape_png
from tests.api.live import LiveServer

KILLABLE = Path(__file__).with_name("killable_server.py")
#: a restart removes temporary files only once older than the orphan grace (they may be
#: another process's writes in progress); these restarts follow the kill at once
RESTART = {"MOCK3D_ORPHAN_GRACE_S": "0"}


def _populate(server: LiveServer) -> list[tuple[str, str]]:
    """Three documents with a layer each; their ids and tokens."""
    made = []
    with server.client() as client:
        for index in range(3):
            created = client.post(f"{API}/documents", json={"title": f"doc {index}"})
            document_id, token = created.json()["id"], created.json()["edit_token"]
            layer = client.post(
                f"{API}/documents/{document_id}/layers",
                headers=auth(token, 1),
                files={"shape": ("s.png", shape_png(16 + index))},
                data={"id": "base"},
            )
            assert layer.status_code == 201, layer.text
            made.append((document_id, token))
    return made


def _snapshot(server: LiveServer, made: list[tuple[str, str]]) -> dict[str, object]:
    with server.client() as client:
        return {i: client.get(f"{API}/documents/{i}").json()["document"] for i, _ in made}


def _upload(server: LiveServer, document_id: str, token: str, content: object) -> None:
    headers = auth(token, 2)
    with server.client() as client:
        client.post(
            f"{API}/documents/{document_id}/layers/base/channels",
            headers=headers,
            files={"albedo": ("big.png", content)},
        )


def assert_store_sound(data_dir: Path, documents: dict[str, object]) -> None:
    """No temporary file, every blob hashes to its name, every reference resolves."""
    blobs = data_dir / "blobs"
    assert not list(blobs.glob("*/.*")), "a temporary blob file is still there"
    for path in blobs.glob("*/*"):
        assert hashlib.sha256(path.read_bytes()).hexdigest() == path.name, path
    metadata = SQLiteMetadataStore(data_dir / "mock3d.sqlite3")
    assert metadata.integrity_check() == "ok"
    for key in metadata.referenced_blobs():
        decode_png((blobs / key[:2] / key).read_bytes())
    for document_id, document in documents.items():
        assert metadata.get(document_id).document.model_dump(mode="json") == document


@pytest.fixture
def populated(tmp_path: Path) -> Iterator[tuple[Path, list[tuple[str, str]], dict[str, object]]]:
    """A data folder with three documents, written by a server that is stopped again."""
    data_dir = tmp_path / "data"
    with LiveServer(data_dir) as server:
        made = _populate(server)
        before = _snapshot(server, made)
    yield data_dir, made, before


def test_kill_in_the_middle_of_a_blob_write(populated):
    """SIGKILL between a blob's write and its rename: restart, all intact, no partial blob."""
    data_dir, made, before = populated
    server = LiveServer(data_dir, launcher=KILLABLE).start()
    document_id, token = made[0]
    with pytest.raises(httpx2.TransportError):
        _upload(server, document_id, token, painting_png(300, 300, (1, 2, 3)))
    assert server.wait() == -9
    assert list((data_dir / "blobs").glob("*/.*.tmp")), "the kill did not hit a blob write"
    with LiveServer(data_dir, env=RESTART) as again:
        assert _snapshot(again, made) == before
        assert_store_sound(data_dir, before)
        _upload(again, document_id, token, painting_png(16, 16, (4, 5, 6)))
        assert _snapshot(again, made)[document_id] != before[document_id]


def _slow_multipart(sent: threading.Event) -> Iterator[bytes]:
    """A chunked multipart body with one large file part that arrives slowly."""
    yield b'--B\r\nContent-Disposition: form-data; name="albedo"; filename="a.png"\r\n\r\n'
    yield painting_png(64, 64, (7, 8, 9))
    for _ in range(300):
        sent.set()
        time.sleep(0.01)
        yield b"\0" * (32 << 10)
    yield b"\r\n--B--\r\n"


def test_kill_while_the_upload_streams_in(populated):
    """SIGKILL while a large multipart body is still arriving: restart, all intact."""
    data_dir, made, before = populated
    server = LiveServer(data_dir).start()
    document_id, token = made[1]
    sent, failures = threading.Event(), []

    def upload() -> None:
        headers = {**auth(token, 2), "Content-Type": "multipart/form-data; boundary=B"}
        url = f"{API}/documents/{document_id}/layers/base/channels"
        try:
            with server.client() as client:
                client.post(url, headers=headers, content=_slow_multipart(sent))
        except httpx2.TransportError as error:
            failures.append(error)

    worker = threading.Thread(target=upload)
    worker.start()
    assert sent.wait(30)
    time.sleep(0.3)
    server.kill()
    worker.join(30)
    assert failures, "the upload finished before the kill"
    with LiveServer(data_dir, env=RESTART) as again:
        assert _snapshot(again, made) == before
    assert_store_sound(data_dir, before)
