"""Health: the service answers, and says what it renders with."""

from __future__ import annotations

from fastapi import APIRouter

from server.api.deps import RendererDep
from server.api.schemas import Health
from server.scene.model import SCHEMA_VERSION

router = APIRouter(tags=["health"])


@router.get("/health")
def health(renderer: RendererDep) -> Health:
    """The service is up (the container's health check)."""
    return Health(schema_version=SCHEMA_VERSION, renderer=renderer.last_backend)
