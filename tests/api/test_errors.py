"""Every error path of issue 5: a problem+json naming the field, and nothing changed."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.storage.codecs import encode_png
from tests.api.helpers import (
    API,
    add_dome,
    assert_problem,
    auth,
    bomb_png,
    create_document,
    painting_png,
    shape_png,
    stored,
)

UPLOAD_LIMIT = 64 << 10


@dataclass
class Doc:
    """A document with one dome layer and two paintings, at version 2."""

    client: TestClient
    id: str
    token: str
    folder: Path

    @property
    def url(self) -> str:
        return f"{API}/documents/{self.id}"

    def state(self) -> tuple[dict[str, Any], list[str]]:
        """The stored document and every file in the data folder's blob store."""
        files = sorted(
            str(p.relative_to(self.folder)) for p in self.folder.rglob("*") if p.is_file()
        )
        return stored(self.client, self.id), [f for f in files if f.startswith("blobs")]


@pytest.fixture
def doc(settings: Settings) -> Iterator[Doc]:
    """A small document on an app with a 64 KiB upload limit and a 1 MP pixel limit."""
    folder = settings.data_dir
    limited = settings.model_copy(
        update={"max_upload_bytes": UPLOAD_LIMIT, "max_pixels": 1_000_000}
    )
    with TestClient(create_app(limited)) as client:
        document_id, token = create_document(client)
        paintings = {"dark": painting_png(8, 8, (0, 0, 0)), "light": painting_png(8, 8, (9, 9, 9))}
        assert add_dome(client, document_id, token, 1, **paintings).status_code == 201
        yield Doc(client, document_id, token, folder)


@pytest.fixture
def unchanged(doc: Doc) -> Iterator[None]:
    """The test's request leaves the stored document and the blob store as they were."""
    before = doc.state()
    yield
    assert doc.state() == before


def _title(doc: Doc, headers: dict[str, str]) -> Any:
    return doc.client.patch(doc.url, headers=headers, json={"title": "changed"})


def _upload(doc: Doc, files: dict[str, Any], version: int = 2) -> Any:
    return doc.client.post(
        f"{doc.url}/layers/dome/channels", headers=auth(doc.token, version), files=files
    )


@pytest.mark.usefixtures("unchanged")
def test_write_without_token_is_401(doc):
    """A write without Authorization is 401 with WWW-Authenticate, naming the header."""
    response = _title(doc, {"If-Match": '"2"'})
    assert_problem(response, 401, "header.Authorization")
    assert response.headers["www-authenticate"] == "Bearer"


@pytest.mark.usefixtures("unchanged")
def test_write_with_malformed_authorization_is_401(doc):
    """'Authorization: Basic …' is no bearer token: 401."""
    assert_problem(_title(doc, {"Authorization": "Basic eDp5", "If-Match": '"2"'}), 401)


@pytest.mark.usefixtures("unchanged")
def test_write_with_another_token_is_403(doc):
    """Another document's edit token cannot write here: 403."""
    _, other = create_document(doc.client)
    assert_problem(_title(doc, auth(other, 2)), 403, "header.Authorization")


@pytest.mark.usefixtures("unchanged")
def test_write_with_invalid_token_is_403(doc):
    """A token nobody was given is 403 too (the document exists and is unlisted)."""
    assert_problem(_title(doc, auth("not-a-token", 2)), 403, "header.Authorization")


@pytest.mark.usefixtures("unchanged")
def test_stale_if_match_is_412(doc):
    """If-Match on an old version is 412 and the answer carries the current ETag."""
    response = _title(doc, auth(doc.token, 1))
    assert_problem(response, 412, "header.If-Match")
    assert response.headers["etag"] == '"2"'


@pytest.mark.usefixtures("unchanged")
def test_garbage_if_match_is_412(doc):
    """An If-Match that names no version of the document is 412."""
    headers = {**auth(doc.token), "If-Match": 'W/"2", banana'}
    assert_problem(_title(doc, headers), 412, "header.If-Match")


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize("method", ["patch", "delete", "put-lights", "layer", "channel"])
def test_missing_if_match_is_428(doc, method):
    """Every kind of write without If-Match is 428, naming the header."""
    headers = auth(doc.token)
    client, url = doc.client, doc.url
    response = {
        "patch": lambda: client.patch(url, headers=headers, json={"title": "x"}),
        "delete": lambda: client.delete(url, headers=headers),
        "put-lights": lambda: client.put(f"{url}/lights", headers=headers, json={"lights": []}),
        "layer": lambda: client.delete(f"{url}/layers/dome", headers=headers),
        "channel": lambda: client.post(
            f"{url}/layers/dome/channels", headers=headers, files={"shape": ("s", shape_png())}
        ),
    }[method]()
    assert_problem(response, 428, "header.If-Match")


@pytest.mark.usefixtures("unchanged")
def test_oversize_upload_is_413(doc):
    """A file over the upload limit is 413 naming the form field."""
    big = painting_png(256, 256, (1, 2, 3)) + b"\0" * UPLOAD_LIMIT
    assert_problem(_upload(doc, {"depth": ("big.png", big)}), 413, "form.depth")


@pytest.mark.usefixtures("unchanged")
def test_oversize_request_body_is_413_before_reading(doc):
    """A declared Content-Length above the request limit is refused at once."""
    headers = {**auth(doc.token, 2), "Content-Type": "application/json"}
    response = doc.client.patch(doc.url, headers=headers, content=b" " * (2 << 20))
    assert_problem(response, 413)


@pytest.mark.usefixtures("unchanged")
def test_chunked_oversize_body_is_413(doc):
    """A body with no Content-Length is counted as it streams and refused past the limit."""

    def chunks() -> Iterator[bytes]:
        for _ in range(40):
            yield b" " * (64 << 10)

    headers = {**auth(doc.token, 2), "Content-Type": "application/json"}
    response = doc.client.patch(doc.url, headers=headers, content=chunks())
    assert_problem(response, 413)


@pytest.mark.usefixtures("unchanged")
def test_decompression_bomb_is_refused_before_decoding(doc):
    """A small PNG declaring 30000² pixels is 413 (pixel limit), never decoded."""
    body = assert_problem(_upload(doc, {"depth": ("bomb.png", bomb_png())}), 413, "form.depth")
    assert "pixels" in body["detail"] and body["type"].endswith("too-many-pixels")


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize(
    "data", [b"GIF89a\x01\x00\x01\x00", b"<svg xmlns='x'/>", b"hello, world"], ids=str
)
def test_wrong_format_is_415(doc, data):
    """Bytes that are not PNG, JPEG or WebP are 415, whatever the file name says."""
    assert_problem(_upload(doc, {"specular": ("looks.png", data)}), 415, "form.specular")


@pytest.mark.usefixtures("unchanged")
def test_truncated_png_is_422(doc):
    """A PNG cut short is 422 naming the field."""
    assert_problem(_upload(doc, {"depth": ("cut.png", shape_png()[:60])}), 422, "form.depth")


@pytest.mark.usefixtures("unchanged")
def test_unknown_channel_kind_in_upload_is_422(doc):
    """A form field that is no channel kind is 422 naming it (and nothing is stored)."""
    files = {"glow": ("g.png", painting_png(8, 8, (1, 1, 1))), "specular": ("s.png", shape_png())}
    body = assert_problem(_upload(doc, files), 422, "form.glow")
    assert "shape" in body["detail"] and "depth" in body["detail"]


@pytest.mark.usefixtures("unchanged")
def test_unknown_channel_kind_in_path_is_422(doc):
    """GET …/channels/glow is 422 naming the path parameter."""
    response = doc.client.get(f"{doc.url}/layers/dome/channels/glow")
    assert_problem(response, 422, "path.kind")


@pytest.mark.usefixtures("unchanged")
def test_channel_of_other_aspect_ratio_is_422(doc):
    """A painting of another aspect ratio than the shape map is refused (not stretched)."""
    files = {"albedo": ("wide.png", painting_png(8, 32, (5, 5, 5)))}
    assert_problem(_upload(doc, files), 422, "form.albedo")


@pytest.mark.usefixtures("unchanged")
def test_shape_map_that_does_not_fit_kept_channels_is_422(doc):
    """A new shape map must keep the aspect ratio of the paintings it keeps."""
    wide = painting_png(16, 48, (0, 0, 0))
    files = {"shape": ("wide.png", wide)}
    assert_problem(_upload(doc, files), 422)


@pytest.mark.usefixtures("unchanged")
def test_grey_shape_map_is_422(doc):
    """A shape map needs RGB(A): a grey image is 422 naming form.shape."""
    grey = encode_png(np.zeros((32, 32), np.uint8))
    assert_problem(_upload(doc, {"shape": ("grey.png", grey)}), 422, "form.shape")


@pytest.mark.usefixtures("unchanged")
def test_dark_without_light_on_new_layer_is_422(doc):
    """'dark' and 'light' come together: a layer with only dark is refused."""
    response = doc.client.post(
        f"{doc.url}/layers",
        headers=auth(doc.token, 2),
        files={"shape": ("s.png", shape_png()), "dark": ("d.png", painting_png(8, 8, (1, 1, 1)))},
    )
    assert_problem(response, 422, "form.channels")


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"render": {"ao_radius": 5}}, "body.render.ao_radius"),
        ({"ambient": -0.5}, "body.ambient"),
        ({"canvas": {"width": 0, "height": 10}}, "body.canvas.width"),
        ({"title": "x" * 501}, "body.title"),
        ({"visibility": "public"}, "body.visibility"),
        ({"colour": "red"}, "body.colour"),
        ({"default_ray_angle_deg": None}, "body.default_ray_angle_deg"),
    ],
)
def test_document_parameter_out_of_range_is_422(doc, body, field):
    """An out-of-range or unknown document field is 422 naming it."""
    assert_problem(doc.client.patch(doc.url, headers=auth(doc.token, 2), json=body), 422, field)


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"material": {"opacity": 2}}, "body.material.opacity"),
        ({"material": {"ramp_lo": 0.9, "ramp_hi": 0.1}}, "body.material"),
        ({"material": {"ramp_hi": -0.5}}, "body.material"),  # merged with ramp_lo = 0
        ({"placement": {"scale": 0}}, "body.placement.scale"),
        ({"tilt": [1, "steep"]}, "body.tilt.1"),
        ({"channels": {"shape": "x"}}, "body.channels"),
    ],
)
def test_layer_parameter_out_of_range_is_422(doc, body, field):
    """An out-of-range layer parameter (or a broken cross-field rule) is 422 naming it."""
    response = doc.client.patch(f"{doc.url}/layers/dome", headers=auth(doc.token, 2), json=body)
    assert_problem(response, 422, field)


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize(
    ("lights", "field"),
    [
        ([{"kind": "directional", "direction": [0, 0, -1]}], "body.lights.0.directional.direction"),
        ([{"kind": "point", "position": [0, 0]}], "body.lights.0.point.position.2"),
        ([{"kind": "laser", "position": [0, 0, 1]}], "body.lights.0"),
        ([{"kind": "point", "position": [0, 0, 1]}] * 17, "body.lights"),
    ],
)
def test_bad_lights_are_422(doc, lights, field):
    """Lights out of range, of an unknown kind or too many are 422 naming the field."""
    response = doc.client.put(
        f"{doc.url}/lights", headers=auth(doc.token, 2), json={"lights": lights}
    )
    assert_problem(response, 422, field)


@pytest.mark.usefixtures("unchanged")
@pytest.mark.parametrize(
    ("query", "field"),
    [
        ("width=0", "query.width"),
        ("width=99999", "query.width"),
        ("light=sun:1,2,3", "query.light.0"),
        ("light=point:1,2", "query.light.0"),
        ("light=point:1,2,3&light=dir:0,0,-1", "query.light.1"),
        ("light=point:nan,2,3", "query.light.0"),
    ],
)
def test_bad_render_parameters_are_422(doc, query, field):
    """Render parameters out of range are 422 naming the query parameter."""
    assert_problem(doc.client.get(f"{doc.url}/render.png?{query}"), 422, field)


@pytest.mark.usefixtures("unchanged")
def test_malformed_json_is_400(doc):
    """A body that is not JSON is 400 (malformed), naming the body."""
    headers = {**auth(doc.token, 2), "Content-Type": "application/json"}
    body = assert_problem(doc.client.patch(doc.url, headers=headers, content=b"{title:"), 400)
    assert body["errors"][0]["field"].startswith("body")


@pytest.mark.usefixtures("unchanged")
def test_bad_order_is_422(doc):
    """A layer order that is not a permutation of the layer ids is 422 naming body.order."""
    response = doc.client.put(
        f"{doc.url}/layers/order", headers=auth(doc.token, 2), json={"order": ["dome", "dome"]}
    )
    assert_problem(response, 422, "body.order")


@pytest.mark.usefixtures("unchanged")
def test_unknown_layer_is_404(doc):
    """A layer that does not exist is 404 naming path.layer_id."""
    response = doc.client.patch(
        f"{doc.url}/layers/ghost", headers=auth(doc.token, 2), json={"name": "x"}
    )
    assert_problem(response, 404, "path.layer_id")


@pytest.mark.usefixtures("unchanged")
def test_duplicate_layer_id_is_409(doc):
    """Adding a layer with an id in use is 409 naming form.id."""
    response = add_dome(doc.client, doc.id, doc.token, 2)
    assert_problem(response, 409, "form.id")


@pytest.mark.usefixtures("unchanged")
def test_invalid_bundle_import_is_422(doc):
    """An import that is not a .mock3d bundle is 422 naming form.file."""
    response = doc.client.post(f"{API}/documents/import", files={"file": ("x.mock3d", b"PK no")})
    assert_problem(response, 422, "form.file")


def test_unknown_document_is_404(client):
    """A document id nobody created is 404, as problem+json."""
    assert_problem(client.get(f"{API}/documents/nope"), 404, "path.document_id")


def test_unknown_route_is_problem_json(client):
    """Even the router's own 404 and 405 are problem+json."""
    assert_problem(client.get(f"{API}/nowhere"), 404)
    assert_problem(client.put(f"{API}/health"), 405)


def test_degenerate_document_render_is_422_not_500(doc):
    """A valid but degenerate placement (scale 1e-320, found by schemathesis) renders as 422."""
    response = doc.client.patch(
        f"{doc.url}/layers/dome", headers=auth(doc.token, 2), json={"placement": {"scale": 1e-320}}
    )
    assert response.status_code == 200, response.text
    body = assert_problem(doc.client.get(f"{doc.url}/render.png"), 422)
    assert body["type"].endswith("unrenderable")
