"""Health and readiness: the service answers (and what with); it takes requests.

``/health`` is liveness: 200 whenever the process answers, saying what it renders with
and whether its database answered just now. ``/ready`` is readiness: 200 only once the
start-up work (migrations, orphan collection) is done and the database answers; a load
balancer sends requests to a process only while it is ready.
"""

from __future__ import annotations

from typing import Literal, cast

from fastapi import APIRouter, Request

from server.api.deps import GateDep, RendererDep, SettingsDep, not_ready
from server.api.errors import ApiProblem, problems
from server.api.schemas import (
    DatabaseHealth,
    GLWorkerHealth,
    Health,
    MemoryHealth,
    Readiness,
    RenderQueueHealth,
)
from server.api.startup import StoreGate
from server.scene.model import SCHEMA_VERSION
from server.storage.base import DatabaseUnavailableError

router = APIRouter(tags=["health"])


def _database(gate: StoreGate) -> tuple[DatabaseHealth, str | None]:
    """The database's kind and reachability, and why it is unreachable."""
    metadata = gate.metadata
    kind = cast(Literal["sqlite", "postgresql"], metadata.kind)
    try:
        metadata.ping()
    except DatabaseUnavailableError as error:
        return DatabaseHealth(kind=kind, reachable=False), str(error)
    return DatabaseHealth(kind=kind, reachable=True), None


@router.get("/health")
def health(renderer: RendererDep, gate: GateDep, request: Request) -> Health:
    """The service is up (the container's health check), with its GL worker, render
    queue and memory budget now."""
    database, _ = _database(gate)
    state, detail = renderer.gl_worker()
    queue, memory = renderer.queue, request.app.state.memory
    return Health(
        schema_version=SCHEMA_VERSION,
        renderer=renderer.last_backend,
        database=database,
        gl_worker=GLWorkerHealth(state=state, detail=detail),
        render_queue=RenderQueueHealth(
            admitted=queue.admitted, workers=queue.workers, waiting=queue.waiting
        ),
        memory=MemoryHealth(budget_bytes=memory.total_bytes, reserved_bytes=memory.reserved),
    )


@router.get("/ready", responses=problems(503))
def ready(gate: GateDep, settings: SettingsDep) -> Readiness:
    """The service takes requests: 503 while migrating, after a failed start, or while
    the database does not answer."""
    if gate.state != "ready":
        raise not_ready(gate, settings.retry_after_s)
    database, failure = _database(gate)
    if failure is not None:
        raise ApiProblem(
            503,
            "database-unavailable",
            f"the database does not answer: {failure}",
            headers={"Retry-After": str(settings.retry_after_s)},
        )
    return Readiness(database=database)
