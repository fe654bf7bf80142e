"""Quotas of an instance, on both metadata back ends: documents per token, bytes and
layers per document, answered with problem+json naming the quota and its value."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.settings import Settings
from tests.api.helpers import (
    API,
    add_dome,
    assert_problem,
    auth,
    create_document,
    painting_png,
    shape_png,
    stored,
)


def _client(settings: Settings, **quotas: Any) -> TestClient:
    return TestClient(create_app(settings.model_copy(update=quotas)))


@pytest.fixture
def two_per_token(settings: Settings) -> Iterator[TestClient]:
    with _client(settings, max_documents_per_token=2) as client:
        yield client


def _create(client: TestClient, token: str | None = None) -> Any:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    body = {"title": "q", "canvas": {"width": 32, "height": 32}}
    return client.post(f"{API}/documents", json=body, headers=headers)


def test_documents_per_token_quota_is_403_naming_it(two_per_token):
    """A token's third document is 403 naming the quota and its value; another token may
    still create, and the refused create stored nothing."""
    client = two_per_token
    _, token = create_document(client)
    assert _create(client, token).status_code == 201
    refused = _create(client, token)
    body = assert_problem(refused, 403, "quota.max_documents_per_token")
    assert body["type"].endswith("quota-exceeded")
    assert "MOCK3D_MAX_DOCUMENTS_PER_TOKEN=2" in body["detail"]
    listed = client.get(f"{API}/documents", headers=auth(token)).json()
    assert listed["count"] == 2
    assert _create(client).status_code == 201


def test_concurrent_creates_never_pass_the_quota(two_per_token):
    """Six creates at once by one token holding one document: exactly one more succeeds."""
    client = two_per_token
    _, token = create_document(client)
    statuses: list[int] = []
    threads = [
        threading.Thread(target=lambda: statuses.append(_create(client, token).status_code))
        for _ in range(6)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30)
    assert sorted(statuses) == [201] + [403] * 5
    assert client.get(f"{API}/documents", headers=auth(token)).json()["count"] == 2


def test_layer_quota_is_403_and_changes_nothing(settings):
    """With one layer allowed, a second is 403 naming max_layers; the document is as it was."""
    with _client(settings, max_layers=1) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        second = add_dome(client, document_id, token, 2, layer_id="two")
        body = assert_problem(second, 403, "quota.max_layers")
        assert "MOCK3D_MAX_LAYERS=1" in body["detail"]
        after = stored(client, document_id)
        assert after["version"] == 2 and len(after["document"]["layers"]) == 1


def test_document_bytes_quota_is_413_and_changes_nothing(settings):
    """Images past the document's byte quota are 413 naming it; the document is unchanged,
    and a write that does not grow it still passes."""
    limit = len(shape_png()) + 16
    with _client(settings, max_document_bytes=limit) as client:
        document_id, token = create_document(client)
        assert add_dome(client, document_id, token, 1).status_code == 201
        grown = client.post(
            f"{API}/documents/{document_id}/layers/dome/channels",
            headers=auth(token, 2),
            files={"albedo": ("a.png", painting_png(32, 32, (200, 50, 50)))},
        )
        body = assert_problem(grown, 413, "quota.max_document_bytes")
        assert f"MOCK3D_MAX_DOCUMENT_BYTES={limit}" in body["detail"]
        assert stored(client, document_id)["version"] == 2
        renamed = client.patch(
            f"{API}/documents/{document_id}", json={"title": "same"}, headers=auth(token, 2)
        )
        assert renamed.status_code == 200


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_documents_per_token", 0), ("max_document_bytes", 0), ("max_layers", 65)],
)
def test_quota_settings_are_validated(tmp_path, field, value):
    """A quota out of range is an error naming the setting."""
    with pytest.raises(ValueError, match=field):
        Settings(data_dir=tmp_path, **{field: value})
