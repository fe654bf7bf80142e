"""The FastAPI application factory: ``create_app(settings)``.

The store and the render service are made in the lifespan and kept on ``app.state``
(the store behind its start-up work, :mod:`server.api.startup`); nothing stateful
exists at import time. Run it with ``mock3d serve`` or
``uvicorn server.api.app:create_app --factory`` (settings from ``MOCK3D_*``).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from starlette.types import Scope

from server.api.admission import HoldsMemory, MemoryBudget, RenderQueue
from server.api.errors import install_handlers
from server.api.middleware import BodyLimit, BodyLimits, RequestDeadline
from server.api.rendering import RenderService
from server.api.routes import (
    backdrops,
    channels,
    complexes,
    docs,
    documents,
    editor,
    health,
    layers,
    lights,
    mesh_builds,
    pages,
    renders,
    shaders,
    shapemaps,
    static,
    transfers,
)
from server.api.settings import Settings, get_settings
from server.api.startup import StoreGate, open_configured_store
from server.storage.meshes import MAX_MESH_BYTES

API_PREFIX = "/api/v1"
JSON_BODY_BYTES = 1 << 20
DESCRIPTION = """\
Mock-3D documents: 2D artwork that relights like 3D (DESIGN.md).

**Access.** Creating a document returns its secret `edit_token` once; send it as
`Authorization: Bearer <token>` on every write. Documents are `unlisted` (readable by
id) or `private` (the token is needed to read too). Where the instance sets an API key,
creating and importing need `X-API-Key`.

**Concurrency.** Every document has an `ETag` (its version). Writes need `If-Match`
with it: 428 without, 412 when another write came first.

**Errors** are RFC 9457 `application/problem+json`; `errors[].field` names each bad field.
"""


def _lifespan(settings: Settings) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """Connect the store (migrating and collecting orphans in the background) and open the
    render service; close both at the end."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        gate = StoreGate(open_configured_store(settings))
        gate.start()
        renderer = RenderService(
            settings.render_backend,
            RenderQueue(settings.render_workers, settings.render_queue),
            settings.render_cache_bytes,
            app.state.memory,
            nice=settings.render_nice,
        )
        app.state.gate, app.state.renderer = gate, renderer
        try:
            yield
        finally:
            renderer.close()
            gate.close()

    return lifespan


def create_app(settings: Settings | None = None) -> FastAPI:
    """The web service for ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="mock3d",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=_lifespan(settings),
        openapi_url=f"{API_PREFIX}/openapi.json",
        docs_url=None,  # routes/docs.py: Swagger UI from this server, not a CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.retry_after_s = settings.retry_after_s
    app.state.memory = MemoryBudget(settings.memory_budget_bytes)
    install_handlers(app)
    modules = (
        documents,
        transfers,
        complexes,  # before layers: its POST …/layers/complex is no layer id
        layers,
        channels,
        lights,
        backdrops,
        renders,
        shapemaps,
        mesh_builds,
    )
    for module in (*modules, shaders, health, docs):
        app.include_router(module.router, prefix=API_PREFIX)
    app.include_router(complexes.shapes, prefix=API_PREFIX)
    app.include_router(pages.router)
    app.include_router(editor.router)
    app.include_router(static.router)
    app.add_middleware(HoldsMemory, budget=app.state.memory)
    app.add_middleware(  # outside HoldsMemory: late work keeps what it holds to its end
        RequestDeadline,
        timeout_s=settings.request_timeout_s,
        retry_after_s=settings.retry_after_s,
    )
    app.add_middleware(BodyLimit, limit_for=_limits(settings))
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "If-Match", "Content-Type", "X-API-Key"],
            expose_headers=["ETag", "Location", "Retry-After"],
        )
    return app


def _limits(settings: Settings) -> Callable[[Scope], BodyLimits]:
    # a layer upload carries up to one file per channel kind, a build up to 8 images (the
    # body limit bounds a photometric set), an import one bundle, a background one image;
    # each file part is checked against its own limit as it streams (BodyLimit)
    part = settings.max_upload_bytes
    mesh = min(settings.max_import_bytes, MAX_MESH_BYTES)
    uploads = BodyLimits(8 * part + JSON_BODY_BYTES, part, {"mesh": mesh}, lists=("images",))
    imports = BodyLimits(settings.max_import_bytes + JSON_BODY_BYTES, settings.max_import_bytes)
    image = BodyLimits(part + JSON_BODY_BYTES, part)
    json_only = BodyLimits(JSON_BODY_BYTES)

    def limit_for(scope: Scope) -> BodyLimits:
        path: str = scope.get("path", "")
        if path.endswith("/import"):
            return imports
        if "/layers" in path or "/shape-maps" in path:
            return uploads
        if path.endswith(("/background", "/environment")):
            return image
        return json_only

    return limit_for
