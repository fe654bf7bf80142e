"""Dependencies: settings, store, renderer, and documents checked for access.

``ReadableDep`` is a document the caller may read: an unlisted one by its id alone, a
private one only with its edit token (without it the document does not exist: 404).
``WritableDep`` also needs the edit token (401 without one, 403 with another; 404 for
a private document either way) and a current ``If-Match`` (428 without, 412 if stale).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, Path, Request
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer

from server.api.errors import ApiProblem
from server.api.rendering import RenderService
from server.api.security import key_matches, token_digest, token_matches
from server.api.settings import Settings
from server.api.startup import READY_WAIT_S, StoreGate
from server.storage.base import DocumentNotFoundError, StoredDocument
from server.storage.store import DocumentStore

ID_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"
_bearer = HTTPBearer(auto_error=False, description="the edit token returned at creation")
_api_key = APIKeyHeader(
    name="X-API-Key", auto_error=False, description="the instance API key, where one is set"
)


def get_settings(request: Request) -> Settings:
    """The settings the app was made with."""
    settings: Settings = request.app.state.settings
    return settings


SettingsDep = Annotated[Settings, Depends(get_settings)]


def get_gate(request: Request) -> StoreGate:
    """The store made in the app's lifespan, behind its start-up work."""
    gate: StoreGate = request.app.state.gate
    return gate


GateDep = Annotated[StoreGate, Depends(get_gate)]


def get_store(gate: GateDep, settings: SettingsDep) -> DocumentStore:
    """The document store, once its start-up work is done (503 if it is not, in time)."""
    store = gate.wait(READY_WAIT_S)
    if store is None:
        raise not_ready(gate, settings.retry_after_s)
    return store


def not_ready(gate: StoreGate, retry_after_s: int) -> ApiProblem:
    """The 503 of a store whose start-up work is running or failed."""
    detail = (
        "the database is being migrated; retry shortly"
        if gate.failure is None
        else f"the store's start-up failed: {gate.failure}"
    )
    return ApiProblem(503, "not-ready", detail, headers={"Retry-After": str(retry_after_s)})


def get_renderer(request: Request) -> RenderService:
    """The render service made in the app's lifespan."""
    renderer: RenderService = request.app.state.renderer
    return renderer


StoreDep = Annotated[DocumentStore, Depends(get_store)]
RendererDep = Annotated[RenderService, Depends(get_renderer)]
DocumentId = Annotated[str, Path(pattern=ID_PATTERN, description="the document's id")]
LayerId = Annotated[str, Path(pattern=ID_PATTERN, description="the layer's id")]


def bearer_token(
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> str | None:
    """The bearer token sent, if any."""
    return credentials.credentials if credentials is not None else None


TokenDep = Annotated[str | None, Depends(bearer_token)]


def _unauthorized(detail: str) -> ApiProblem:
    return ApiProblem(
        401,
        "unauthorized",
        detail,
        field="header.Authorization",
        headers={"WWW-Authenticate": "Bearer"},
    )


def require_owner(token: TokenDep, store: StoreDep) -> str:
    """The digest of a valid edit token (one this instance issued), or 401."""
    if token is None:
        raise _unauthorized("send an edit token as 'Authorization: Bearer <token>'")
    digest = token_digest(token)
    if not store.owner_exists(digest):
        raise _unauthorized("this edit token is unknown here")
    return digest


def check_api_key(settings: SettingsDep, key: Annotated[str | None, Depends(_api_key)]) -> None:
    """Refuse creation without the instance API key, when one is configured."""
    if settings.api_key is None:
        return
    if key is None:
        raise ApiProblem(401, "api-key-required", "send X-API-Key", field="header.X-API-Key")
    if not key_matches(key, settings.api_key.get_secret_value()):
        raise ApiProblem(403, "api-key-invalid", "wrong X-API-Key", field="header.X-API-Key")


def _load(store: DocumentStore, document_id: str) -> StoredDocument:
    try:
        return store.get(document_id)
    except DocumentNotFoundError as error:
        raise ApiProblem(
            404, "not-found", f"no document {document_id!r}", field="path.document_id"
        ) from error


def readable(document_id: DocumentId, store: StoreDep, token: TokenDep) -> StoredDocument:
    """A document the caller may read."""
    record = _load(store, document_id)
    if record.visibility == "private" and not token_matches(token, record.owner):
        raise ApiProblem(404, "not-found", f"no document {document_id!r}", field="path.document_id")
    return record


def writable(
    document_id: DocumentId,
    store: StoreDep,
    token: TokenDep,
    if_match: Annotated[
        str | None,
        Header(alias="If-Match", description='the ETag of the document read, e.g. "3"'),
    ] = None,
) -> StoredDocument:
    """A document the caller may change, at the version ``If-Match`` names."""
    record = readable(document_id, store, token)
    if token is None:
        raise _unauthorized("writes need the edit token: 'Authorization: Bearer <token>'")
    if not token_matches(token, record.owner):
        raise ApiProblem(
            403, "forbidden", "this is not the document's edit token", field="header.Authorization"
        )
    check_if_match(if_match, record.document.version)
    return record


def check_if_match(if_match: str | None, version: int) -> None:
    """428 without ``If-Match``; 412 unless it names ``version`` (or is ``*``)."""
    if if_match is None or not if_match.strip():
        raise ApiProblem(
            428,
            "if-match-required",
            f'writes need If-Match with the document\'s ETag (now "{version}")',
            field="header.If-Match",
        )
    tags = [tag.strip() for tag in if_match.split(",")]
    if "*" in tags or etag(version) in tags:
        return
    raise ApiProblem(
        412,
        "stale-version",
        f'If-Match {if_match!r} does not name the document\'s version (ETag "{version}")',
        field="header.If-Match",
        headers={"ETag": etag(version)},
    )


def etag(version: int) -> str:
    """The strong ETag of a document version."""
    return f'"{version}"'


ReadableDep = Annotated[StoredDocument, Depends(readable)]
WritableDep = Annotated[StoredDocument, Depends(writable)]
OwnerDep = Annotated[str, Depends(require_owner)]
