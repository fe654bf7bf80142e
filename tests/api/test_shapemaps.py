"""Shape-map builders over HTTP: listed, built to a PNG or into a layer, bad input 4xx."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.builders.base import as_rgba
from server.scene.builders.registry import BUILDERS
from server.scene.fields import disk_alpha
from server.scene.shapemap import decode_shape_map, encode_shape_map
from server.storage.codecs import decode_image, encode_png
from tests.api.helpers import API, add_dome, assert_problem, auth, create_document, stored

SIZE = 32


def _bump_png(size: int = SIZE) -> bytes:
    """A grey height map: a smooth bump, 0 at the border."""
    y, x = np.mgrid[0:size, 0:size] + 0.5
    r2 = ((x - size / 2) ** 2 + (y - size / 2) ** 2) / (0.35 * size) ** 2
    bump = np.clip(1.0 - r2, 0.0, 1.0) ** 2
    return encode_png(np.rint(bump * 65535).astype(np.uint16))


def _silhouette_png(size: int = SIZE) -> bytes:
    alpha = disk_alpha(size, size, (size / 2, size / 2), 0.4 * size)
    rgba = np.concatenate([np.full((size, size, 3), 0.6), alpha[..., None]], axis=2)
    return encode_png(np.rint(rgba * 255).astype(np.uint8))


def _build(client: TestClient, name: str, images: list[bytes], params: object = None, **query):
    files = [("images", (f"{i}.png", data, "image/png")) for i, data in enumerate(images)]
    data = {"params": json.dumps(params)} if params is not None else {}
    return client.post(f"{API}/shape-maps/{name}", files=files, data=data, params=query)


def test_builders_are_listed_with_their_parameters(client: TestClient) -> None:
    body = client.get(f"{API}/shape-maps").json()
    names = {item["name"] for item in body["data"]}
    assert names == {*BUILDERS, "mesh"}
    height = next(item for item in body["data"] if item["name"] == "height")
    assert "strength" in height["params"]["properties"]
    spec = client.get(f"{API}/openapi.json").json()
    for name in BUILDERS:
        operation = spec["paths"][f"{API}/shape-maps/{name}"]["post"]
        assert "params" in operation["description"]
        for field in BUILDERS[name].params.model_fields:
            assert f"`{field}`" in operation["description"], (name, field)


def test_a_height_map_builds_the_same_shape_map_as_the_function(client: TestClient) -> None:
    response = _build(client, "height", [_bump_png()], {"strength": 6.0})
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "image/png"
    served = decode_image(response.content)
    assert served.shape == (SIZE, SIZE, 4) and served.dtype == np.uint16
    builder = BUILDERS["height"]
    direct = builder.build(
        [as_rgba(decode_image(_bump_png()))], builder.params.model_validate({"strength": 6.0})
    ).shape
    expected = encode_shape_map(direct.field, direct.thickness, direct.alpha, bits=16)
    np.testing.assert_array_equal(served, expected)


def test_an_artwork_inflates_into_a_shape_map_keeping_its_transparent_pixels(
    client: TestClient,
) -> None:
    response = _build(client, "inflate", [_silhouette_png()])
    assert response.status_code == 200, response.text
    shape = decode_shape_map(decode_image(response.content))
    source = decode_image(_silhouette_png())
    assert np.all(shape.alpha[source[..., 3] == 0] == 0.0)
    assert shape.thickness.max() > 0.5


def test_bad_parameters_name_the_field(client: TestClient) -> None:
    assert_problem(
        _build(client, "height", [_bump_png()], {"strength": -1}), 422, "form.params.strength"
    )
    assert_problem(_build(client, "height", [_bump_png()], {"bogus": 1}), 422, "form.params.bogus")
    response = client.post(
        f"{API}/shape-maps/height",
        files=[("images", ("h.png", _bump_png(), "image/png"))],
        data={"params": "{not json"},
    )
    assert_problem(response, 422, "form.params")
    assert_problem(_build(client, "height", [_bump_png()], [1, 2]), 422, "form.params")


def test_bad_image_sets_name_the_image(client: TestClient) -> None:
    photos = [_silhouette_png()] * 2
    body = assert_problem(
        _build(client, "photometric", photos, {"light_dirs": [[1, 0, 1]] * 2}), 422
    )
    assert "3" in body["detail"]
    mismatched = [_bump_png(SIZE), _bump_png(SIZE + 4)]
    assert_problem(_build(client, "photo-pair", mismatched), 422, "form.images.1")
    assert_problem(_build(client, "height", [b"not an image"]), 415, "form.images.0")
    tiny = encode_png(np.zeros((2, 2), np.uint8))
    assert_problem(_build(client, "height", [tiny]), 422, "form.images.0")


def test_an_empty_silhouette_is_refused(client: TestClient) -> None:
    empty = encode_png(np.zeros((SIZE, SIZE, 4), np.uint8))
    body = assert_problem(_build(client, "inflate", [empty]), 422, "form.images.0")
    assert "opaque" in body["detail"]


def test_images_beyond_the_build_limit_are_refused(tmp_path) -> None:
    settings = Settings(data_dir=tmp_path / "data", render_backend="numpy", demo=False)
    settings = settings.model_copy(update={"max_build_pixels": 16 * 16})
    with TestClient(create_app(settings)) as small:
        assert_problem(_build(small, "height", [_bump_png()]), 413, "form.images.0")


@pytest.mark.parametrize("output", ["dark", "light"])
def test_an_output_the_builder_does_not_give_is_refused(client: TestClient, output: str) -> None:
    assert_problem(_build(client, "height", [_bump_png()], output=output), 422, "query.output")


def test_a_build_into_a_layer_stores_its_shape_map(client: TestClient) -> None:
    document_id, token = create_document(client)
    assert add_dome(client, document_id, token, 1).status_code == 201
    response = client.post(
        f"{API}/documents/{document_id}/layers/dome/shape-maps/height",
        headers=auth(token, 2),
        files=[("images", ("h.png", _bump_png(), "image/png"))],
        data={"params": json.dumps({"strength": 6.0})},
    )
    assert response.status_code == 200, response.text
    assert response.headers["ETag"] == '"3"'
    layer = next(
        item for item in stored(client, document_id)["document"]["layers"] if item["id"] == "dome"
    )
    channel = client.get(f"{API}/documents/{document_id}/layers/dome/channels/shape")
    built = _build(client, "height", [_bump_png()], {"strength": 6.0})
    np.testing.assert_array_equal(decode_image(channel.content), decode_image(built.content))
    assert layer["shape_import"] == {"convention": "normal_gl", "blue": "thickness"}


def test_a_build_into_a_layer_needs_the_token_and_the_version(client: TestClient) -> None:
    document_id, token = create_document(client)
    assert add_dome(client, document_id, token, 1).status_code == 201
    url = f"{API}/documents/{document_id}/layers/dome/shape-maps/height"
    files = [("images", ("h.png", _bump_png(), "image/png"))]
    assert_problem(client.post(url, files=files), 401)
    assert_problem(client.post(url, files=files, headers=auth(token, 1)), 412)
    assert stored(client, document_id)["document"]["version"] == 2
