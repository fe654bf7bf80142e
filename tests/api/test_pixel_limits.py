"""A 30000×30000 image header is refused before decoding, on every route that takes
an image: 413 too-many-pixels naming the field, and nothing decoded: Pillow is never
asked for an image past the pixel limit (decoding, or making one, would fail the test),
and the request's traced memory stays a few MB (the image would take 3.6 GB).
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
import tracemalloc
import zipfile
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from PIL import Image, ImageFile

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.builders.registry import BUILDERS
from server.storage.codecs import MAX_PIXELS
from tests.api.helpers import (
    API,
    add_dome,
    assert_problem,
    auth,
    bomb_png,
    create_document,
    shape_png,
)
from tests.layered_files import CANVAS, Painted, blob, ora_bytes, psd_bytes

SIDE = 30_000
#: what one refused request may allocate (decoding the header's image: 3.6 GB)
TRACED_BYTES = 32 << 20

Files = list[tuple[str, tuple[str, bytes]]]


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, str, str]]:
    """An app with the default pixel limit (40 MP); a document with a dome layer."""
    settings = Settings(
        data_dir=tmp_path_factory.mktemp("px") / "data", render_backend="numpy", demo=False
    )
    with TestClient(create_app(settings)) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        yield client, document_id, token


def _bundle(client: TestClient, document_id: str) -> bytes:
    """The document's .mock3d with its shape map swapped for the bomb (named by its hash)."""
    exported = zipfile.ZipFile(
        io.BytesIO(client.get(f"{API}/documents/{document_id}/export.mock3d").content)
    )
    document = json.loads(exported.read("document.json"))
    bomb = bomb_png(SIDE, SIDE)
    key = hashlib.sha256(bomb).hexdigest()
    document["layers"][0]["channels"]["shape"] = key
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("document.json", json.dumps(document))
        archive.writestr(f"images/{key}.png", bomb)
    return buffer.getvalue()


def _psd() -> bytes:
    """A PSD whose header declares a 30000×30000 canvas."""
    data = bytearray(psd_bytes([Painted("a", 0, 0, blob(8, 8, (9, 9, 9)))]))
    struct.pack_into(">II", data, 14, SIDE, SIDE)  # height, width
    return bytes(data)


def _ora() -> bytes:
    """An OpenRaster file of one layer whose PNG declares 30000×30000 pixels."""
    width, height = CANVAS
    xml = (
        f'<?xml version="1.0"?>\n<image w="{width}" h="{height}"><stack>'
        '<layer name="a" src="data/0.png" x="0" y="0"/></stack></image>'
    )
    return ora_bytes(stack_xml=xml, extra={"data/0.png": bomb_png(SIDE, SIDE)})


def _images(count: int) -> Files:
    """The bomb first, then small images up to ``count``."""
    return [("images", ("bomb.png", bomb_png(SIDE, SIDE)))] + [
        ("images", (f"{i}.png", shape_png(8))) for i in range(1, count)
    ]


Request = Callable[[TestClient, str, str], Any]


def _upload(method: str, path: str, files: Callable[[], Files], data: Any = None) -> Request:
    def send(client: TestClient, document_id: str, token: str) -> Any:
        url = API + path.format(id=document_id)
        return client.request(method, url, files=files(), data=data, headers=auth(token, 2))

    return send


def _import(data: Callable[[], bytes]) -> Request:
    def send(client: TestClient, document_id: str, token: str) -> Any:
        files = {"file": ("x", data())}
        return client.post(f"{API}/documents/import", files=files)

    return send


def _bundle_import(client: TestClient, document_id: str, token: str) -> Any:
    bundle = _bundle(client, document_id)
    return client.post(f"{API}/documents/import", files={"file": ("x.mock3d", bundle)})


def _bomb(name: str) -> Callable[[], Files]:
    return lambda: [(name, ("bomb.png", bomb_png(SIDE, SIDE)))]


ROUTES: dict[str, tuple[Request, str]] = {
    "layer-shape": (_upload("POST", "/documents/{id}/layers", _bomb("shape")), "form.shape"),
    "layer-artwork": (_upload("POST", "/documents/{id}/layers", _bomb("artwork")), "form.artwork"),
    "channel": (
        _upload("POST", "/documents/{id}/layers/dome/channels", _bomb("albedo")),
        "form.albedo",
    ),
    "background": (_upload("PUT", "/documents/{id}/background", _bomb("image")), "form.image"),
    "environment": (_upload("PUT", "/documents/{id}/environment", _bomb("image")), "form.image"),
    "import-bundle": (_bundle_import, "form.file"),
    "import-psd": (_import(_psd), "form.file"),
    "import-ora": (_import(_ora), "form.file"),
}
#: valid parameters where the builder has required ones (they are parsed first)
PARAMS = {
    "photometric": {"light_dirs": [[1, 0, 1], [0, 1, 1], [-1, 0, 1]]},
    "extract": {"light": {"kind": "point", "position": [4, 4, 20]}},
}
for _builder in BUILDERS.values():
    _files = (lambda n: lambda: _images(n))(_builder.at_least)
    _params = {"params": json.dumps(PARAMS.get(_builder.name, {}))}
    ROUTES[f"build-{_builder.name}"] = (
        _upload("POST", f"/shape-maps/{_builder.name}", _files, _params),
        "form.images.0",
    )
    ROUTES[f"build-{_builder.name}-into-layer"] = (
        _upload(
            "POST", f"/documents/{{id}}/layers/dome/shape-maps/{_builder.name}", _files, _params
        ),
        "form.images.0",
    )


@pytest.fixture
def no_big_decode(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pillow's decoding (``ImageFile.load``) and making of images (``Image.new``,
    ``Image.frombytes``, what psd-tools uses) fail on more than the pixel limit."""

    def guarded(real: Callable[..., Any], size_of: Callable[..., tuple[int, int]]) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            width, height = size_of(*args, **kwargs)
            assert width * height <= MAX_PIXELS, f"asked to decode {width}×{height}"
            return real(*args, **kwargs)

        return call

    monkeypatch.setattr(
        ImageFile.ImageFile, "load", guarded(ImageFile.ImageFile.load, lambda image: image.size)
    )
    for name in ("new", "frombytes"):
        real = getattr(Image, name)
        monkeypatch.setattr(Image, name, guarded(real, lambda mode, size, *_, **__: size))


@pytest.mark.usefixtures("no_big_decode")
@pytest.mark.parametrize("route", ROUTES)
def test_a_30000_square_header_is_refused_before_decoding(app, route):
    """413 too-many-pixels naming the field; nothing decoded, a few MB allocated at most."""
    client, document_id, token = app
    send, field = ROUTES[route]
    tracemalloc.start()
    try:
        answer = send(client, document_id, token)
        traced = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    body = assert_problem(answer, 413, field)
    assert body["type"].endswith("too-many-pixels"), body
    assert traced < TRACED_BYTES
    assert client.get(f"{API}/documents/{document_id}").json()["version"] == 2
