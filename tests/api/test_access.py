"""Access: private documents, edit tokens, listing your own, the API key, CORS."""

from __future__ import annotations

import psycopg
import pytest
from fastapi.testclient import TestClient

from server.api.app import create_app
from server.api.security import token_digest
from server.api.settings import Settings
from tests.api.helpers import (
    API,
    add_dome,
    assert_problem,
    auth,
    create_document,
    stored,
)

READS = [
    "",
    "/layers",
    "/layers/dome",
    "/layers/dome/channels/shape",
    "/lights",
    "/render.png",
    "/render.png?width=8&light=point:1,2,30",
    "/export.mock3d",
    "/export.html",
]


@pytest.fixture
def private(client):
    """A private document with one layer: its id and token."""
    document_id, token = create_document(client, visibility="private")
    assert add_dome(client, document_id, token, 1).status_code == 201
    return document_id, token


@pytest.mark.parametrize("path", READS)
def test_private_document_is_invisible_without_token(client, private, path):
    """Every read of a private document, render and export included, is 404 without the token."""
    document_id, _ = private
    assert_problem(client.get(f"{API}/documents/{document_id}{path}"), 404)


@pytest.mark.parametrize("path", READS)
def test_private_document_is_invisible_with_another_token(client, private, path):
    """Another owner's valid token does not reveal a private document."""
    document_id, _ = private
    _, other = create_document(client)
    response = client.get(f"{API}/documents/{document_id}{path}", headers=auth(other))
    assert_problem(response, 404)


@pytest.mark.parametrize("path", READS)
def test_private_document_is_readable_with_its_token(client, private, path):
    """With its own token every read of a private document works."""
    document_id, token = private
    response = client.get(f"{API}/documents/{document_id}{path}", headers=auth(token))
    assert response.status_code == 200, response.text


def test_private_share_page_needs_the_token(client, private):
    """/d/{id} of a private document is 404 without the token, a page with the render inline."""
    document_id, token = private
    assert_problem(client.get(f"/d/{document_id}"), 404)
    page = client.get(f"/d/{document_id}", headers=auth(token))
    assert page.status_code == 200 and 'src="data:image/png;base64,' in page.text


def test_private_document_writes_without_token_are_404(client, private):
    """A write to a private document without its token is 404, as if it did not exist."""
    document_id, _ = private
    response = client.patch(
        f"{API}/documents/{document_id}", headers={"If-Match": '"2"'}, json={"title": "x"}
    )
    assert_problem(response, 404)


def test_unlisted_document_is_readable_by_id(client):
    """An unlisted document needs no token to read, render or export."""
    document_id, token = create_document(client)
    assert add_dome(client, document_id, token, 1).status_code == 201
    for path in READS:
        assert client.get(f"{API}/documents/{document_id}{path}").status_code == 200, path


def test_edit_token_is_shown_once(client):
    """The token is in the creation response only, never in a read or a list."""
    document_id, token = create_document(client)
    for response in (
        client.get(f"{API}/documents/{document_id}"),
        client.get(f"{API}/documents", headers=auth(token)),
    ):
        assert response.status_code == 200
        assert token not in response.text and "edit_token" not in response.text


def test_token_is_stored_hashed(client, settings):
    """The database holds the token's SHA-256, never the token."""
    _, token = create_document(client)
    if settings.database_url is None:
        database = (settings.data_dir / "mock3d.sqlite3").read_bytes()
        wal = settings.data_dir / "mock3d.sqlite3-wal"
        stored_bytes = database + (wal.read_bytes() if wal.exists() else b"")
    else:
        with psycopg.connect(settings.database_url.get_secret_value()) as connection:
            rows = [
                connection.execute(f"SELECT t::text FROM {table} t").fetchall()  # every column
                for table in ("owners", "documents")
            ]
        stored_bytes = repr(rows).encode()
        assert token_digest(token).encode() in stored_bytes
    assert token.encode() not in stored_bytes


def test_list_own_documents(client):
    """GET /documents lists the documents of the token sent, newest first, and no others."""
    first, token = create_document(client, title="first")
    headers = {"Authorization": f"Bearer {token}"}
    second = client.post(f"{API}/documents", json={"title": "second"}, headers=headers)
    assert second.status_code == 201 and second.json()["edit_token"] == token
    create_document(client, title="someone else's")
    listed = client.get(f"{API}/documents", headers=auth(token))
    assert listed.status_code == 200
    assert listed.json()["count"] == 2
    assert [d["id"] for d in listed.json()["data"]] == [second.json()["id"], first]
    page = client.get(f"{API}/documents?limit=1&offset=1", headers=auth(token)).json()
    assert [d["id"] for d in page["data"]] == [first] and page["count"] == 2


def test_list_needs_a_known_token(client):
    """Listing without a token, or with one never issued, is 401."""
    assert_problem(client.get(f"{API}/documents"), 401, "header.Authorization")
    assert_problem(client.get(f"{API}/documents", headers=auth("made-up")), 401)


def test_create_with_unknown_token_is_401(client):
    """A new document cannot claim a token the server never issued."""
    response = client.post(f"{API}/documents", json={}, headers=auth("made-up"))
    assert_problem(response, 401, "header.Authorization")


def test_patch_delete_and_etag(client):
    """PATCH changes only what it names and bumps the ETag; DELETE removes the document."""
    document_id, token = create_document(client, ambient=0.2)
    response = client.patch(
        f"{API}/documents/{document_id}",
        headers=auth(token, 1),
        json={"title": "renamed", "render": {"shadows": False}, "visibility": "private"},
    )
    assert response.status_code == 200 and response.headers["etag"] == '"2"'
    body = stored(client, document_id, token)
    assert body["visibility"] == "private" and body["version"] == 2
    document = body["document"]
    assert document["title"] == "renamed" and document["ambient"] == 0.2
    assert document["render"]["shadows"] is False and document["render"]["ao"] == "off"
    assert (
        client.delete(f"{API}/documents/{document_id}", headers=auth(token, 2)).status_code == 204
    )
    assert_problem(client.get(f"{API}/documents/{document_id}", headers=auth(token)), 404)


def test_layers_reorder_and_delete(client):
    """Layers can be reordered and deleted, each write a new version."""
    document_id, token = create_document(client)
    assert add_dome(client, document_id, token, 1).status_code == 201
    second = add_dome(client, document_id, token, 2, layer_id="top")
    assert second.status_code == 201
    order = client.put(
        f"{API}/documents/{document_id}/layers/order",
        headers=auth(token, 3),
        json={"order": ["top", "dome"]},
    )
    assert order.status_code == 200
    assert [layer["id"] for layer in order.json()["data"]] == ["top", "dome"]
    gone = client.delete(f"{API}/documents/{document_id}/layers/top", headers=auth(token, 4))
    assert gone.status_code == 204 and gone.headers["etag"] == '"5"'
    assert [layer["id"] for layer in stored(client, document_id)["document"]["layers"]] == ["dome"]


@pytest.fixture
def keyed(tmp_path):
    """An app that requires the instance API key 'k3y' for creation."""
    settings = Settings(data_dir=tmp_path / "d", render_backend="numpy", demo=False, api_key="k3y")
    with TestClient(create_app(settings)) as client:
        yield client


def test_api_key_restricts_creation(keyed):
    """With an instance key, creating needs X-API-Key: 401 without, 403 wrong, 201 right."""
    assert_problem(keyed.post(f"{API}/documents", json={}), 401, "header.X-API-Key")
    wrong = keyed.post(f"{API}/documents", json={}, headers={"X-API-Key": "nope"})
    assert_problem(wrong, 403, "header.X-API-Key")
    right = keyed.post(f"{API}/documents", json={}, headers={"X-API-Key": "k3y"})
    assert right.status_code == 201
    imported = keyed.post(f"{API}/documents/import", files={"file": ("x", b"")})
    assert_problem(imported, 401, "header.X-API-Key")


def test_cors_is_off_by_default(client):
    """Without configured origins no CORS header is sent, even to a preflight."""
    preflight = client.options(
        f"{API}/health",
        headers={"Origin": "https://elsewhere.example", "Access-Control-Request-Method": "GET"},
    )
    assert "access-control-allow-origin" not in preflight.headers
    get = client.get(f"{API}/health", headers={"Origin": "https://elsewhere.example"})
    assert "access-control-allow-origin" not in get.headers


def test_cors_when_configured(tmp_path):
    """A configured origin gets CORS headers (ETag exposed); another origin does not."""
    settings = Settings(data_dir=tmp_path / "d", demo=False, cors_origins=["https://app.example"])
    with TestClient(create_app(settings)) as client:
        ok = client.get(f"{API}/health", headers={"Origin": "https://app.example"})
        assert ok.headers["access-control-allow-origin"] == "https://app.example"
        assert "ETag" in ok.headers["access-control-expose-headers"]
        other = client.get(f"{API}/health", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in other.headers


def test_import_as_private(client, private):
    """An export imported with visibility=private is invisible without the new token."""
    document_id, token = private
    bundle = client.get(f"{API}/documents/{document_id}/export.mock3d", headers=auth(token))
    imported = client.post(
        f"{API}/documents/import",
        files={"file": ("p.mock3d", bundle.content)},
        data={"visibility": "private"},
    )
    assert imported.status_code == 201 and imported.json()["visibility"] == "private"
    new_id, new_token = imported.json()["id"], imported.json()["edit_token"]
    assert_problem(client.get(f"{API}/documents/{new_id}/render.png"), 404)
    assert (
        client.get(f"{API}/documents/{new_id}/render.png", headers=auth(new_token)).status_code
        == 200
    )
