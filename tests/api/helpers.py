"""Shared pieces of the API tests: images, requests, the stored state to compare."""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np

from server.scene.fields import dome_shape
from server.storage.codecs import encode_png

SIZE = 32
API = "/api/v1"


def shape_png(size: int = SIZE, radius: float | None = None) -> bytes:
    """An 8-bit RGBA dome shape map, ``size`` square."""
    dome = dome_shape(size, size, radius or 0.4 * size)
    return encode_png(np.rint(dome * 255.0).astype(np.uint8))


def painting_png(rows: int, cols: int, rgb: tuple[int, int, int]) -> bytes:
    """A flat RGB painting with a gradient, so resampling shows."""
    image = np.empty((rows, cols, 3), np.uint8)
    image[...] = rgb
    image[:, :, 0] = np.linspace(0, 255, cols, dtype=np.uint8)[None, :]
    return encode_png(image)


def bomb_png(width: int = 30_000, height: int = 30_000) -> bytes:
    """A small PNG whose header declares ``width × height`` pixels (a decompression bomb)."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body)
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    # one zlib stream of zeros: a few hundred bytes that inflate to gigabytes
    idat = zlib.compress(b"\x00" * (1 << 20), 9)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    )


def auth(token: str, version: int | None = None) -> dict[str, str]:
    """Headers of a write: the bearer token and, if given, If-Match on ``version``."""
    headers = {"Authorization": f"Bearer {token}"}
    if version is not None:
        headers["If-Match"] = f'"{version}"'
    return headers


def create_document(client: Any, **fields: Any) -> tuple[str, str]:
    """Create a small document (AO off, for speed); return its id and edit token."""
    body = {"title": "test", "canvas": {"width": SIZE, "height": SIZE}, "render": {"ao": "off"}}
    body.update(fields)
    response = client.post(f"{API}/documents", json=body)
    assert response.status_code == 201, response.text
    return response.json()["id"], response.json()["edit_token"]


def add_dome(
    client: Any,
    document_id: str,
    token: str,
    version: int,
    *,
    layer_id: str = "dome",
    **files: bytes,
) -> Any:
    """Add a layer ``layer_id`` with a dome shape map (and any other channel files)."""
    uploads = {"shape": ("shape.png", shape_png())}
    uploads.update({kind: (f"{kind}.png", data) for kind, data in files.items()})
    return client.post(
        f"{API}/documents/{document_id}/layers",
        headers=auth(token, version),
        files=uploads,
        data={"id": layer_id, "name": layer_id.title()},
    )


def stored(client: Any, document_id: str, token: str | None = None) -> dict[str, Any]:
    """The document as the API returns it now (with the token for private ones)."""
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    response = client.get(f"{API}/documents/{document_id}", headers=headers)
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def assert_problem(response: Any, status: int, field: str | None = None) -> dict[str, Any]:
    """The response is an RFC 9457 problem with ``status`` naming ``field``."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    body: dict[str, Any] = response.json()
    assert body["status"] == status and body["title"] and body["detail"]
    if field is not None:
        assert field in [error["field"] for error in body["errors"]], body
    return body
