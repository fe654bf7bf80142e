"""Bodies are refused while they stream in: a 100 MB upload is cut short at its limit.

A live server (uvicorn on a real socket) is sent 100 MB bodies from a generator that
counts what the server pulled from it; the server answers 413 problem+json naming the
part or the body and its limit, having pulled little more than that limit (what uvicorn
and the socket buffers hold beyond it).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.storage.images import MAX_UPLOAD_BYTES
from tests.api.helpers import API, add_dome, assert_problem, auth, create_document, shape_png
from tests.api.live import LiveServer

TOTAL = 100 * 1000 * 1000
CHUNK = 256 << 10
#: what may be pulled past the limit: the socket buffers of both ends (a few MB on
#: loopback) and uvicorn's 64 KiB read-ahead
SLACK = 8 << 20
JSON_LIMIT = 1 << 20
BOUNDARY = "mock3dboundary"


class Counted:
    """A body of ``TOTAL`` bytes (``head`` first, then zeros), yielded in chunks; ``pulled``
    is what the client's transport took of it."""

    def __init__(self, head: bytes = b"") -> None:
        self.head = head
        self.pulled = 0

    def __iter__(self) -> Iterator[bytes]:
        yield self.head
        self.pulled += len(self.head)
        left = TOTAL - len(self.head)
        zeros = b"\0" * CHUNK
        while left > 0:
            chunk = zeros[: min(CHUNK, left)]
            yield chunk
            self.pulled += len(chunk)
            left -= len(chunk)


def _one_part_body() -> Counted:
    """A multipart body of ``TOTAL`` bytes whose first and only part is ``shape``."""
    head = (
        f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="shape"; filename="s.png"\r\n'
        "Content-Type: image/png\r\n\r\n"
    ).encode()
    return Counted(head)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[LiveServer, str, str]]:
    """A live server with one document to upload to."""
    with LiveServer(Path(tmp_path_factory.mktemp("limits")) / "data") as server:
        with server.client() as client:
            document_id, token = create_document(client)
        yield server, document_id, token


def _send(server: LiveServer, method: str, url: str, body: Counted, headers: dict[str, str]) -> Any:
    with server.client() as client:
        return client.request(method, url, content=iter(body), headers=headers)


def _report(what: str, body: Counted, limit: int) -> None:
    sys.stderr.write(  # the figures, shown with -s
        f"\n{what}: server pulled {body.pulled / 1e6:.1f} MB of {TOTAL / 1e6:.0f} MB "
        f"(limit {limit / 1e6:.1f} MB)\n"
    )


@pytest.mark.parametrize("chunked", [False, True], ids=["content-length", "chunked"])
def test_a_100mb_part_is_refused_soon_after_its_limit(live, chunked):
    """One 100 MB file part of a layer upload (whose whole body may be 8 parts) is 413
    naming form.shape and its limit, the server having pulled about that limit."""
    server, document_id, token = live
    body = _one_part_body()
    headers = {**auth(token, 1), "Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}
    if not chunked:
        headers["Content-Length"] = str(TOTAL)
    answer = _send(server, "POST", f"{API}/documents/{document_id}/layers", body, headers)
    problem = assert_problem(answer, 413, "form.shape")
    assert problem["type"].endswith("upload-too-large")
    assert str(MAX_UPLOAD_BYTES) in problem["detail"]
    _report(f"100 MB part ({'chunked' if chunked else 'Content-Length'})", body, MAX_UPLOAD_BYTES)
    assert MAX_UPLOAD_BYTES < body.pulled < MAX_UPLOAD_BYTES + SLACK


def test_a_100mb_chunked_body_is_refused_soon_after_the_limit(live):
    """100 MB of JSON with no Content-Length is 413 naming the body and the 1 MiB limit,
    the server having pulled about that much."""
    server, document_id, token = live
    body = Counted()
    headers = {**auth(token, 1), "Content-Type": "application/json"}
    answer = _send(server, "PATCH", f"{API}/documents/{document_id}", body, headers)
    problem = assert_problem(answer, 413, "body")
    assert str(JSON_LIMIT) in problem["detail"]
    _report("100 MB chunked JSON body", body, JSON_LIMIT)
    assert body.pulled < JSON_LIMIT + SLACK


PART_LIMIT = 64 << 10


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, str, str]]:
    """An app with 64 KiB parts (images, imports), one document with a dome layer."""
    settings = Settings(
        data_dir=tmp_path_factory.mktemp("small") / "data",
        render_backend="numpy",
        demo=False,
        max_upload_bytes=PART_LIMIT,
        max_import_bytes=PART_LIMIT,
    )
    with TestClient(create_app(settings)) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        yield client, document_id, token


ROUTES = {
    "layer": ("POST", "/documents/{id}/layers", "shape", "form.shape"),
    "channel": ("POST", "/documents/{id}/layers/dome/channels", "depth", "form.depth"),
    "background": ("PUT", "/documents/{id}/background", "image", "form.image"),
    "environment": ("PUT", "/documents/{id}/environment", "image", "form.image"),
    "builder": ("POST", "/shape-maps/height", "images", "form.images.1"),
    "builder-into-layer": (
        "POST",
        "/documents/{id}/layers/dome/shape-maps/normal",
        "images",
        "form.images.0",
    ),
    "import": ("POST", "/documents/import", "file", "form.file"),
    "mesh": ("POST", "/shape-maps/mesh", "mesh", "form.mesh"),
}


@pytest.mark.parametrize("route", ROUTES)
def test_every_upload_route_refuses_a_part_as_it_streams(small, route):
    """A file part past its limit is 413 upload-too-large naming it, answered while the
    body streams (the connection is closed: the rest is never read)."""
    client, document_id, token = small
    method, path, name, field = ROUTES[route]
    files = [(name, ("a.png", shape_png(8)))] if field.endswith(".1") else []
    files.append((name, ("big.bin", b"\0" * (PART_LIMIT + 1))))
    url = API + path.format(id=document_id)
    answer = client.request(method, url, files=files, headers=auth(token, 2))
    problem = assert_problem(answer, 413, field)
    assert problem["type"].endswith("upload-too-large") and str(PART_LIMIT) in problem["detail"]
    assert answer.headers["connection"] == "close"
