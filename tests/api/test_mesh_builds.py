"""The mesh builder over HTTP: a GLB sphere gives a disk, bad meshes a 4xx, no GL a 503."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from server.scene.shapemap import decode_shape_map
from server.storage.codecs import decode_image
from tests.api.helpers import API, add_dome, assert_problem, auth, create_document, stored

SIDE = 48


@pytest.fixture(scope="module")
def sphere_glb() -> bytes:
    data: bytes = trimesh.creation.icosphere(subdivisions=4).export(file_type="glb")
    return data


@pytest.fixture
def gl_client(tmp_path: Path) -> Iterator[TestClient]:
    """A service that renders with GL (the mesh builder has no numpy path)."""
    settings = Settings(data_dir=tmp_path / "data", render_backend="gl", demo=False)
    with TestClient(create_app(settings)) as client:
        yield client


def _post(client: TestClient, data: bytes, params: object = None, url: str = "", **kw):
    files = {"mesh": ("model.glb", data, "model/gltf-binary")}
    form = {"params": json.dumps(params)} if params is not None else {}
    return client.post(url or f"{API}/shape-maps/mesh", files=files, data=form, **kw)


def test_a_sphere_mesh_gives_a_disk_shape_map(gl_client: TestClient, sphere_glb: bytes) -> None:
    response = _post(gl_client, sphere_glb, {"width_px": SIDE})
    assert response.status_code == 200, response.text
    shape = decode_shape_map(decode_image(response.content))
    assert shape.shape == (SIDE, SIDE)
    centre = SIDE // 2
    assert shape.alpha[centre, centre] == 1.0 and shape.alpha[0, 0] == 0.0
    assert np.hypot(*shape.field[centre, centre]) < 0.1
    # the rim's field points outward: right of centre +x, below centre +y (y down)
    assert shape.field[centre, SIDE - 8, 0] > 0.5 and shape.field[SIDE - 8, centre, 1] > 0.5


def test_bad_meshes_and_parameters_are_4xx(gl_client: TestClient) -> None:
    assert_problem(_post(gl_client, b"not a mesh"), 422, "form.mesh")
    triangle = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    body = assert_problem(_post(gl_client, triangle), 422, "form.mesh")
    assert "closed" in body["detail"] or "open" in body["detail"]
    assert_problem(_post(gl_client, triangle, {"width_px": 0}), 422, "form.params.width_px")


def test_a_numpy_only_service_says_the_mesh_builder_needs_gl(
    client: TestClient, sphere_glb: bytes
) -> None:
    assert_problem(_post(client, sphere_glb, {"width_px": SIDE}), 503)


def test_a_mesh_builds_into_a_layer(gl_client: TestClient, sphere_glb: bytes) -> None:
    document_id, token = create_document(gl_client)
    assert add_dome(gl_client, document_id, token, 1).status_code == 201
    url = f"{API}/documents/{document_id}/layers/dome/shape-maps/mesh"
    response = _post(gl_client, sphere_glb, {"width_px": 32}, url=url, headers=auth(token, 2))
    assert response.status_code == 200, response.text
    assert stored(gl_client, document_id)["document"]["version"] == 3
