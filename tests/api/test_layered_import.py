"""POST /documents/import with a PSD or an OpenRaster file: one document, a layer per layer."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.artwork import inflated_shape
from server.storage.codecs import decode_png
from tests.api.helpers import API, assert_problem
from tests.layered_files import CANVAS, Painted, blob, ora_bytes, paintings, psd_bytes


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    """An app whose builds (so each imported layer) take at most 32² pixels."""
    limited = settings.model_copy(update={"max_build_pixels": 32 * 32})
    with TestClient(create_app(limited)) as test_client:
        yield test_client


def _import(client: TestClient, data: bytes, name: str):
    return client.post(f"{API}/documents/import", files={"file": (name, data)})


def _channel(client: TestClient, document_id: str, layer_id: str, kind: str) -> np.ndarray:
    url = f"{API}/documents/{document_id}/layers/{layer_id}/channels/{kind}"
    response = client.get(url)
    assert response.status_code == 200, response.text
    return decode_png(response.content)


@pytest.mark.parametrize(
    ("make", "name"),
    [(psd_bytes, "drawing.psd"), (ora_bytes, "drawing.ora"), (psd_bytes, "misnamed.mock3d")],
    ids=["psd", "ora", "psd-named-mock3d"],
)
def test_import_layered_file_makes_one_layer_per_visible_pixel_layer(client, make, name):
    """Layers, order, names, offsets, opacity and pixels are the file's; shapes are inflated."""
    response = _import(client, make(paintings()), name)
    assert response.status_code == 201, response.text
    created = response.json()
    assert created["edit_token"] and created["version"] == 1
    document = created["document"]
    assert document["canvas"] == {"width": CANVAS[0], "height": CANVAS[1]}
    assert document["title"] == Path(name).stem
    visible = [layer for layer in paintings() if layer.visible]
    layers = document["layers"]
    assert [layer["name"] for layer in layers] == [p.name for p in visible]
    assert [(layer["placement"]["x"], layer["placement"]["y"]) for layer in layers] == [
        (p.x, p.y) for p in visible
    ]
    assert [layer["material"]["opacity"] for layer in layers] == pytest.approx(
        [p.opacity for p in visible], abs=0.5 / 255
    )
    for layer, painted in zip(layers, visible, strict=True):
        albedo = _channel(client, created["id"], layer["id"], "albedo")
        np.testing.assert_array_equal(albedo, painted.pixels)
        shape = _channel(client, created["id"], layer["id"], "shape")
        np.testing.assert_array_equal(shape, inflated_shape(painted.pixels))


def test_import_layered_file_renders(client):
    """The imported document renders: the front layer's colour shows where it lies."""
    created = _import(client, psd_bytes(paintings()), "d.psd").json()
    response = client.get(f"{API}/documents/{created['id']}/render.png")
    assert response.status_code == 200, response.text
    image = decode_png(response.content)
    assert image.shape[:2] == (CANVAS[1], CANVAS[0])
    leaf = image[25 + 6, 30 + 7, :3].astype(int)  # the green leaf's centre
    assert leaf[1] > leaf[0] and leaf[1] > leaf[2]


@pytest.mark.parametrize(
    ("data", "status", "slug"),
    [
        (psd_bytes(hidden_group=False), 422, "invalid-layered-file"),
        (ora_bytes(paintings(), stack_xml=""), 422, "invalid-layered-file"),
        (psd_bytes([Painted("big", 0, 0, blob(40, 40, (9, 9, 9)))]), 413, "too-many-pixels"),
        (psd_bytes([Painted("faint", 0, 0, blob(8, 8, (9, 9, 9)) // 4)]), 422, "unbuildable"),
        (b"8BPS garbage", 422, "invalid-layered-file"),
    ],
    ids=["no-pixel-layer", "ora-no-stack", "layer-over-build-limit", "no-opaque-pixel", "garbage"],
)
def test_bad_layered_file_is_refused_naming_form_file(client, data, status, slug, tmp_path):
    """Each bad file gets its problem naming form.file, and no document or image is stored."""
    body = assert_problem(_import(client, data, "x.psd"), status, "form.file")
    assert body["type"].endswith(f":{slug}"), body
    blobs = tmp_path / "data" / "blobs"
    assert not [p for p in blobs.rglob("*") if p.is_file()]
