"""POST …/layers with an artwork alone: the shape map inflated, the artwork as albedo."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.artwork import inflated_shape
from server.storage.codecs import decode_png, encode_png
from tests.api.helpers import API, assert_problem, auth, bomb_png, create_document, shape_png

SIZE = 24


def artwork(rows: int = SIZE, cols: int = SIZE, alpha: int = 255) -> np.ndarray:
    """An RGBA disk with a colour gradient, transparent around it."""
    r, c = np.mgrid[0:rows, 0:cols]
    inside = (r - rows / 2 + 0.5) ** 2 + (c - cols / 2 + 0.5) ** 2 <= (0.4 * min(rows, cols)) ** 2
    image = np.zeros((rows, cols, 4), np.uint8)
    image[..., 0] = np.linspace(0, 255, cols, dtype=np.uint8)[None, :]
    image[..., 1] = 90
    image[..., 2] = np.linspace(255, 0, rows, dtype=np.uint8)[:, None]
    image[..., 3] = np.where(inside, alpha, 0)
    return image


class Doc:
    """A fresh document of the app, at version 1, and what its data folder holds."""

    def __init__(self, client: TestClient, folder: Path) -> None:
        self.client, self.folder = client, folder
        self.id, self.token = create_document(client)
        self.url = f"{API}/documents/{self.id}"

    def add(self, files: dict[str, bytes], **data: str) -> Any:
        uploads = {kind: (f"{kind}.png", body) for kind, body in files.items()}
        return self.client.post(
            f"{self.url}/layers", headers=auth(self.token, 1), files=uploads, data=data
        )

    def channel(self, layer_id: str, kind: str) -> np.ndarray:
        response = self.client.get(f"{self.url}/layers/{layer_id}/channels/{kind}")
        assert response.status_code == 200, response.text
        return decode_png(response.content)

    def state(self) -> tuple[Any, list[Path]]:
        document = self.client.get(self.url).json()["document"]
        return document, sorted(p for p in (self.folder / "blobs").rglob("*") if p.is_file())


@pytest.fixture
def doc(settings: Settings) -> Iterator[Doc]:
    """A document on an app whose builds take at most 40² pixels."""
    limited = settings.model_copy(update={"max_build_pixels": 40 * 40, "max_pixels": 1_000_000})
    with TestClient(create_app(limited)) as client:
        yield Doc(client, settings.data_dir)


def test_artwork_alone_makes_an_inflated_layer_with_the_artwork_as_albedo(doc):
    """The shape map is the inflate builder's at its defaults; the albedo is the artwork."""
    art = artwork()
    response = doc.add({"artwork": encode_png(art)}, id="art", name="Disk")
    assert response.status_code == 201, response.text
    layer = response.json()
    assert sorted(layer["channels"]) == ["albedo", "shape"]
    assert response.headers["ETag"] == '"2"'
    np.testing.assert_array_equal(doc.channel("art", "albedo"), art)
    np.testing.assert_array_equal(doc.channel("art", "shape"), inflated_shape(art))
    shape = doc.channel("art", "shape")
    assert shape.dtype == np.uint16 and shape[SIZE // 2, SIZE // 2, 3] == 65535
    assert shape[0, 0, 3] == 0


def test_shape_and_artwork_together_keep_the_given_shape(doc):
    """With a shape map sent too, that shape map is stored and the artwork is the albedo."""
    art = artwork()
    given = shape_png(SIZE)
    response = doc.add({"shape": given, "artwork": encode_png(art)}, id="both")
    assert response.status_code == 201, response.text
    np.testing.assert_array_equal(doc.channel("both", "shape"), decode_png(given))
    np.testing.assert_array_equal(doc.channel("both", "albedo"), art)


def test_artwork_with_other_channels_fits_them_to_the_inflated_shape(doc):
    """A specular mask sent with an artwork alone is kept beside the inflated shape map."""
    mask = encode_png(np.full((SIZE // 2, SIZE // 2), 200, np.uint8))
    response = doc.add({"artwork": encode_png(artwork()), "specular": mask}, id="spec")
    assert response.status_code == 201, response.text
    assert sorted(response.json()["channels"]) == ["albedo", "shape", "specular"]


def test_neither_shape_nor_artwork_is_422_naming_form_shape(doc):
    """A layer without a shape map or an artwork is refused and nothing is stored."""
    before = doc.state()
    response = doc.add({"specular": encode_png(np.zeros((4, 4), np.uint8))})
    body = assert_problem(response, 422, "form.shape")
    assert body["type"].endswith(":missing-shape") and "or an artwork" in body["detail"]
    assert doc.state() == before


@pytest.mark.parametrize(
    ("files", "status", "slug"),
    [
        ({"artwork": b"not an image, named .png"}, 415, "unsupported-format"),
        ({"artwork": encode_png(np.zeros((8, 8, 4), np.uint8))}, 422, "unbuildable"),
        ({"artwork": encode_png(artwork(3, 3))}, 422, "unbuildable"),
        ({"artwork": encode_png(artwork(48, 48))}, 413, "too-many-pixels"),
        ({"artwork": bomb_png()}, 413, "too-many-pixels"),
        (
            {"artwork": encode_png(artwork()), "albedo": encode_png(artwork())},
            422,
            "artwork-conflict",
        ),
        (
            {"artwork": encode_png(artwork(SIZE, 2 * SIZE)), "shape": shape_png(SIZE)},
            422,
            "channel-mismatch",
        ),
    ],
    ids=["text", "transparent", "tiny", "over-build-limit", "bomb", "with-albedo", "other-aspect"],
)
def test_bad_artwork_is_refused_naming_form_artwork(doc, files, status, slug):
    """Each bad artwork gets its problem naming form.artwork, and nothing is stored."""
    before = doc.state()
    body = assert_problem(doc.add(files), status, "form.artwork")
    assert body["type"].endswith(f":{slug}"), body
    assert doc.state() == before


def test_channel_uploads_take_no_artwork(doc):
    """POST …/channels names an artwork field as unknown: only new layers take one."""
    assert doc.add({"shape": shape_png(SIZE)}, id="dome").status_code == 201
    response = doc.client.post(
        f"{doc.url}/layers/dome/channels",
        headers=auth(doc.token, 2),
        files={"artwork": ("a.png", io.BytesIO(encode_png(artwork())))},
    )
    assert_problem(response, 422, "form.artwork")


def test_openapi_documents_the_artwork_field(doc):
    """The layer route's multipart schema has an artwork file field, described."""
    spec = doc.client.get(f"{API}/openapi.json").json()
    operation = spec["paths"][f"{API}/documents/{{document_id}}/layers"]["post"]
    ref = operation["requestBody"]["content"]["multipart/form-data"]["schema"]["$ref"]
    schema = spec["components"]["schemas"][ref.rsplit("/", 1)[1]]
    assert "inflate" in schema["properties"]["artwork"]["description"]
    assert "artwork" in operation["description"]
