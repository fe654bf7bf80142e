"""Layers whose geometry is a 2-complex over HTTP: made, read, patched (a corner vector, a
point in z), operated on, replaced; each change re-rasterises the shape and depth in the
same version, and bad requests name what is wrong and change nothing."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from server.storage.codecs import decode_png
from tests.api.helpers import API, SIZE, assert_problem, auth, create_document

PATCH = {
    "format": "mock3d-complex",
    "version": 1,
    "points": [
        [4, 4, 0], [12, 4, 0], [20, 4, 0], [28, 4, 0],
        [28, 12, 0], [28, 20, 0], [28, 28, 0], [20, 28, 0],
        [12, 28, 0], [4, 28, 0], [4, 20, 0], [4, 12, 0],
    ],
    "edges": [
        {"points": [0, 1, 2, 3]}, {"points": [3, 4, 5, 6]},
        {"points": [6, 7, 8, 9]}, {"points": [9, 10, 11, 0]},
    ],
    "faces": [{"edges": [0, 1, 2, 3]}],
}  # fmt: skip


def _made(client: Any) -> tuple[str, str, dict[str, Any]]:
    ident, token = create_document(client)
    answer = client.post(
        f"{API}/documents/{ident}/layers/complex",
        json={"id": "patch", "name": "Patch", "complex": PATCH},
        headers=auth(token, 1),
    )
    assert answer.status_code == 201, answer.text
    return ident, token, answer.json()


def _channel(client: Any, ident: str, kind: str) -> np.ndarray:
    answer = client.get(f"{API}/documents/{ident}/layers/patch/channels/{kind}")
    assert answer.status_code == 200, answer.text
    return decode_png(answer.content)


def test_a_complex_layer_has_its_shape_and_depth_rasterised(client):
    ident, _, layer = _made(client)
    assert layer["complex"]["faces"][0]["edges"] == [0, 1, 2, 3]
    assert set(layer["channels"]) == {"shape", "depth"}
    shape = _channel(client, ident, "shape")
    assert shape.shape[:2] == (SIZE, SIZE)
    alpha = shape[..., 3].astype(float) / 65535.0
    assert alpha[16, 16] > 0.99 and alpha[1, 1] == 0.0  # the patch covers its square only
    got = client.get(f"{API}/documents/{ident}/layers/patch/complex")
    assert got.status_code == 200
    assert got.json()["points"] == PATCH["points"]
    # the document renders with it
    assert client.get(f"{API}/documents/{ident}/render.png").status_code == 200


def test_turning_a_corner_vector_rasterises_a_new_field(client):
    ident, token, layer = _made(client)
    before = _channel(client, ident, "shape")
    answer = client.patch(
        f"{API}/documents/{ident}/layers/patch/complex",
        json={"corners": [{"face": 0, "corner": 2, "vector": [0.6, 0.5]}]},
        headers=auth(token, 2),
    )
    assert answer.status_code == 200, answer.text
    assert answer.json()["channels"]["shape"] != layer["channels"]["shape"]
    after = _channel(client, ident, "shape")
    changed = np.abs(after[..., :2].astype(int) - before[..., :2].astype(int)).max(axis=2) > 64
    rows, cols = np.nonzero(changed)
    assert rows.size and rows.min() >= 3 and cols.min() >= 3  # where the patch is
    assert np.array_equal(after[..., 3], before[..., 3])  # the domain is the same


def test_a_z_only_move_changes_the_depth_not_the_domain(client):
    ident, token, _ = _made(client)
    shape, depth = _channel(client, ident, "shape"), _channel(client, ident, "depth")
    answer = client.patch(
        f"{API}/documents/{ident}/layers/patch/complex",
        json={"points": {"5": [None, None, 6.0], "4": [None, None, 6.0]}},
        headers=auth(token, 2),
    )
    assert answer.status_code == 200, answer.text
    assert np.array_equal(_channel(client, ident, "shape")[..., 3], shape[..., 3])
    assert not np.array_equal(_channel(client, ident, "depth"), depth)


def test_an_operation_applies_and_a_bad_one_changes_nothing(client):
    ident, token, _ = _made(client)
    answer = client.post(
        f"{API}/documents/{ident}/layers/patch/complex/operations",
        json={"operation": "split-face", "args": {"face": 0}},
        headers=auth(token, 2),
    )
    assert answer.status_code == 200, answer.text
    assert len(answer.json()["complex"]["faces"]) == 2
    for body, field in (
        ({"operation": "shatter", "args": {}}, "body.operation"),
        ({"operation": "split-face", "args": {"face": 9}}, "body.args"),
        ({"operation": "split-face", "args": {"colour": 1}}, "body.args"),
    ):
        bad = client.post(
            f"{API}/documents/{ident}/layers/patch/complex/operations",
            json=body,
            headers=auth(token, 3),
        )
        assert_problem(bad, 422, field=field)
    assert client.get(f"{API}/documents/{ident}").json()["version"] == 3


def test_invalid_complexes_are_named_and_pictures_are_not_complexes(client):
    ident, token = create_document(client)
    broken = {**PATCH, "faces": [{"edges": [0, 1, 3, 2]}]}
    answer = client.post(
        f"{API}/documents/{ident}/layers/complex",
        json={"complex": broken},
        headers=auth(token, 1),
    )
    assert_problem(answer, 422)
    assert "faces[0]" in answer.text or "faces.0" in answer.text
    below = {**PATCH, "points": [[x, y, -5] for x, y, _ in PATCH["points"]]}
    answer = client.post(
        f"{API}/documents/{ident}/layers/complex",
        json={"complex": below},
        headers=auth(token, 1),
    )
    assert_problem(answer, 422, field="body.complex.points")
    assert client.get(f"{API}/documents/{ident}").json()["version"] == 1
    _, _, _ = ident, token, None


def test_a_shape_map_uploaded_over_a_complex_layer_replaces_its_geometry(client):
    from tests.api.helpers import shape_png

    ident, token, _ = _made(client)
    answer = client.post(
        f"{API}/documents/{ident}/layers/patch/channels",
        files={"shape": ("shape.png", shape_png(), "image/png")},
        headers=auth(token, 2),
    )
    assert answer.status_code == 200, answer.text
    layer = client.get(f"{API}/documents/{ident}/layers/patch").json()
    assert layer["complex"] is None
    assert (
        client.get(f"{API}/documents/{ident}/layers/patch/complex").status_code == 409
    )  # not a complex any more


def test_export_and_import_keep_the_complex(client):
    ident, _, _ = _made(client)
    bundle = client.get(f"{API}/documents/{ident}/export.mock3d")
    assert bundle.status_code == 200
    imported = client.post(f"{API}/documents/import", files={"file": ("d.mock3d", bundle.content)})
    assert imported.status_code == 201, imported.text
    layer = imported.json()["document"]["layers"][0]
    assert layer["complex"]["points"] == PATCH["points"]


def test_a_complex_past_the_rasterising_budget_is_refused(client):
    from server.api.routes.complexes import MAX_RASTER_FACES
    from server.scene.complex import to_json
    from server.scene.complex_shapes import grid

    ident, token = create_document(client)
    side = int(MAX_RASTER_FACES**0.5) + 1
    many = json.loads(to_json(grid(1, 1, SIZE - 2, SIZE - 2, side, side)))
    answer = client.post(
        f"{API}/documents/{ident}/layers/complex",
        json={"complex": many},
        headers=auth(token, 1),
    )
    assert_problem(answer, 413, field="body.complex.faces")
    assert client.get(f"{API}/documents/{ident}").json()["version"] == 1
