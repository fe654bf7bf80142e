"""PUT/DELETE …/background and …/environment: images and colours, as every write."""

from __future__ import annotations

import numpy as np
import pytest

from server.storage.codecs import decode_png, encode_png
from tests.api.helpers import (
    API,
    SIZE,
    add_dome,
    assert_problem,
    auth,
    bomb_png,
    create_document,
    stored,
)

GREEN = (10, 200, 30)


def _solid(rgb: tuple[int, int, int], rows: int = 6, cols: int = 10) -> bytes:
    return encode_png(np.full((rows, cols, 3), rgb, np.uint8))


@pytest.fixture
def doc(client):
    """A document with a dome layer (its corners lie outside the dome), at version 2."""
    document_id, token = create_document(client)
    assert add_dome(client, document_id, token, 1).status_code == 201
    return client, document_id, token


def _render(client, document_id: str) -> np.ndarray:
    response = client.get(f"{API}/documents/{document_id}/render.png")
    assert response.status_code == 200, response.text
    return decode_png(response.content)


def _put_image(client, document_id, token, version, which="background", data=None):
    return client.put(
        f"{API}/documents/{document_id}/{which}",
        headers=auth(token, version),
        files={"image": ("bg.png", data if data is not None else _solid(GREEN))},
    )


def test_background_image_shows_outside_the_layers(doc):
    """A set background image changes render.png's pixels outside the layers to its colour."""
    client, document_id, token = doc
    before = _render(client, document_id)
    np.testing.assert_array_equal(before[0, 0], [255, 255, 255, 255])  # the white default
    response = _put_image(client, document_id, token, 2)
    assert response.status_code == 200, response.text
    assert response.headers["ETag"] == '"3"'
    key = response.json()["image"]
    assert response.json()["color"] == [1.0, 1.0, 1.0, 1.0] and key
    assert stored(client, document_id)["document"]["background"]["image"] == key
    after = _render(client, document_id)
    for corner in (after[0, 0], after[-1, -1], after[0, -1]):
        np.testing.assert_allclose(corner, [*GREEN, 255], atol=1)
    centre = SIZE // 2
    np.testing.assert_array_equal(after[centre, centre], before[centre, centre])
    image = client.get(f"{API}/documents/{document_id}/background/image")
    assert image.status_code == 200 and image.headers["content-type"] == "image/png"
    np.testing.assert_array_equal(decode_png(image.content), decode_png(_solid(GREEN)))


def test_background_color_keeps_the_image_and_delete_brings_it_back(doc):
    """JSON sets the colour (the image stays); DELETE …/image leaves the colour alone."""
    client, document_id, token = doc
    key = _put_image(client, document_id, token, 2).json()["image"]
    response = client.put(
        f"{API}/documents/{document_id}/background",
        headers=auth(token, 3),
        json={"color": [0.0, 0.0, 1.0, 1.0]},
    )
    assert response.status_code == 200, response.text
    assert response.json() == {"color": [0.0, 0.0, 1.0, 1.0], "image": key}
    response = client.delete(
        f"{API}/documents/{document_id}/background/image", headers=auth(token, 4)
    )
    assert response.status_code == 200 and response.headers["ETag"] == '"5"'
    assert response.json() == {"color": [0.0, 0.0, 1.0, 1.0], "image": None}
    np.testing.assert_array_equal(_render(client, document_id)[0, 0], [0, 0, 255, 255])
    missing = client.get(f"{API}/documents/{document_id}/background/image")
    assert_problem(missing, 404)


def test_environment_image_and_colour_are_set_and_removed(doc):
    """The environment takes an image, an RGB colour, and loses its image on DELETE."""
    client, document_id, token = doc
    response = _put_image(client, document_id, token, 2, "environment")
    assert response.status_code == 200, response.text
    key = response.json()["image"]
    response = client.put(
        f"{API}/documents/{document_id}/environment",
        headers=auth(token, 3),
        json={"color": [0.2, 0.3, 0.4]},
    )
    assert response.json() == {"color": [0.2, 0.3, 0.4], "image": key}
    read = client.get(f"{API}/documents/{document_id}/environment")
    assert read.status_code == 200 and read.headers["ETag"] == '"4"'
    response = client.delete(
        f"{API}/documents/{document_id}/environment/image", headers=auth(token, 4)
    )
    assert response.json() == {"color": [0.2, 0.3, 0.4], "image": None}


def test_background_and_environment_survive_export_and_import(doc):
    """Export → import keeps both images: the imported document renders the same pixels."""
    client, document_id, token = doc
    _put_image(client, document_id, token, 2)
    _put_image(client, document_id, token, 3, "environment", _solid((200, 100, 0), 4, 4))
    bundle = client.get(f"{API}/documents/{document_id}/export.mock3d")
    assert bundle.status_code == 200
    imported = client.post(f"{API}/documents/import", files={"file": ("d.mock3d", bundle.content)})
    assert imported.status_code == 201, imported.text
    copy = imported.json()["document"]
    original = stored(client, document_id)["document"]
    assert copy["background"] == original["background"]
    assert copy["environment"] == original["environment"]
    np.testing.assert_array_equal(_render(client, copy["id"]), _render(client, document_id))


def _state(client, document_id):
    return stored(client, document_id)["document"]


@pytest.mark.parametrize("which", ["background", "environment"])
@pytest.mark.parametrize(
    ("request_kwargs", "status", "field"),
    [
        ({"files": {"image": ("x.png", b"plain text, named .png")}}, 415, "form.image"),
        ({"files": {"image": ("x.png", bomb_png())}}, 413, "form.image"),
        ({"files": {"picture": ("x.png", _solid(GREEN))}}, 422, "form.picture"),
        ({"files": {"image": (None, "not a file")}}, 422, "form.image"),
        ({"data": {"color": "red"}}, 415, "header.Content-Type"),
        ({"json": {"colour": [0.0, 0.0, 0.0]}}, 422, "body.color"),
        ({"content": b"{not json", "headers": {"Content-Type": "application/json"}}, 400, "body"),
        (
            {"content": b"\x89PNG", "headers": {"Content-Type": "image/png"}},
            415,
            "header.Content-Type",
        ),
    ],
    ids=[
        "text",
        "bomb",
        "unknown-field",
        "image-not-a-file",
        "urlencoded",
        "no-color",
        "malformed",
        "raw-png",
    ],
)
def test_bad_backdrop_writes_change_nothing(doc, which, request_kwargs, status, field):
    """Each bad write is a problem naming its field, and the document stays as it was."""
    client, document_id, token = doc
    before = _state(client, document_id)
    kwargs = dict(request_kwargs)
    headers = {**auth(token, 2), **kwargs.pop("headers", {})}
    response = client.put(f"{API}/documents/{document_id}/{which}", headers=headers, **kwargs)
    assert_problem(response, status, field)
    assert _state(client, document_id) == before


@pytest.mark.parametrize(
    ("which", "color"),
    [("background", [0.0, 2.0, 0.0, 1.0]), ("environment", [0.0, 2.0, 0.0])],
)
def test_colour_out_of_range_names_its_component(doc, which, color):
    """A colour component outside [0, 1] is a 422 naming it; nothing changes."""
    client, document_id, token = doc
    before = _state(client, document_id)
    url = f"{API}/documents/{document_id}/{which}"
    assert_problem(
        client.put(url, headers=auth(token, 2), json={"color": color}), 422, "body.color.1"
    )
    assert _state(client, document_id) == before


@pytest.mark.parametrize(
    ("headers", "status"),
    [("none", 401), ("token-only", 428), ("stale", 412)],
    ids=["no-token", "no-if-match", "stale"],
)
def test_backdrop_writes_need_the_token_and_if_match(doc, headers, status):
    """PUT and DELETE are writes: token and a current If-Match, or nothing changes."""
    client, document_id, token = doc
    sent = {"none": {}, "token-only": auth(token), "stale": auth(token, 1)}[headers]
    before = _state(client, document_id)
    for response in (
        client.put(
            f"{API}/documents/{document_id}/background",
            headers=sent,
            files={"image": ("b.png", _solid(GREEN))},
        ),
        client.put(
            f"{API}/documents/{document_id}/environment", headers=sent, json={"color": [0, 0, 0]}
        ),
        client.delete(f"{API}/documents/{document_id}/background/image", headers=sent),
    ):
        assert_problem(response, status)
    assert _state(client, document_id) == before


def test_openapi_documents_both_bodies_of_put_background(client):
    """PUT …/background documents a JSON body (with an example) and a multipart image."""
    spec = client.get(f"{API}/openapi.json").json()
    content = spec["paths"][f"{API}/documents/{{document_id}}/background"]["put"]["requestBody"][
        "content"
    ]
    assert content["application/json"]["schema"]["examples"]
    assert content["multipart/form-data"]["schema"]["required"] == ["image"]
