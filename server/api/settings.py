"""The web service's settings: read from ``MOCK3D_*`` environment variables.

``Settings()`` reads the environment (``MOCK3D_DATA_DIR=/srv/mock3d``); tests and the
command line build one explicitly and pass it to ``create_app(settings)``.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from server.scene.model import MAX_LAYERS
from server.storage.codecs import MAX_PIXELS
from server.storage.images import MAX_UPLOAD_BYTES
from server.storage.postgres import parse_database_url

#: a builder's input at most 2048² (inflation at 1024² takes seconds, memory grows with it)
MAX_BUILD_PIXELS = 2048 * 2048

Positive = Annotated[int, Field(ge=1)]


def default_memory_budget() -> int:
    """A quarter of the machine's physical memory, at least 1 GiB (per process: with
    several server processes on one machine, set ``MOCK3D_MEMORY_BUDGET_BYTES``)."""
    try:
        ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        ram = 4 << 30
    return max(1 << 30, ram // 4)


class Settings(BaseSettings):
    """Everything a deployment may change; the defaults run on one machine, no set-up."""

    model_config = SettingsConfigDict(
        env_prefix="MOCK3D_", frozen=True, extra="forbid", hide_input_in_errors=True
    )

    data_dir: Path = Field(
        Path("data"), description="image blobs, and the SQLite database unless database_url"
    )
    database_url: SecretStr | None = Field(
        None,
        description="postgresql://user:password@host:port/db: metadata in PostgreSQL "
        "(several processes, machines); unset: SQLite in data_dir",
    )
    database_pool_size: Annotated[int, Field(ge=1, le=100)] = Field(
        10, description="PostgreSQL connections per process at most"
    )
    api_key: SecretStr | None = Field(
        None, description="when set, creating or importing a document needs X-API-Key"
    )
    cors_origins: list[str] = Field(
        [], description="origins allowed by CORS (JSON list); empty: CORS off"
    )
    max_upload_bytes: Positive = Field(MAX_UPLOAD_BYTES, description="per uploaded image")
    max_import_bytes: Positive = Field(256 << 20, description="per imported .mock3d bundle")
    max_pixels: Positive = Field(MAX_PIXELS, description="per image, checked before decoding")
    max_build_pixels: Positive = Field(
        MAX_BUILD_PIXELS, description="per image given to a shape-map builder (time and memory)"
    )
    max_documents_per_token: Positive | None = Field(
        None, description="documents one edit token may hold; unset: no quota"
    )
    max_document_bytes: Positive | None = Field(
        None, description="bytes of a document's stored images (each blob once); unset: none"
    )
    max_layers: Annotated[int, Field(ge=1, le=MAX_LAYERS)] = Field(
        MAX_LAYERS, description=f"layers per document (the model allows {MAX_LAYERS})"
    )
    max_render_px: Positive = Field(2048, description="largest width or height of a render")
    render_backend: Literal["auto", "gl", "numpy"] = "auto"
    render_workers: Annotated[int, Field(ge=1, le=64)] = Field(
        1, description="renders running at once (the GL path has one context: one at a time)"
    )
    render_nice: Annotated[int, Field(ge=0, le=19)] = Field(
        10,
        description="CPU priority (nice) of the GL render process: above 0 the API's own "
        "threads get the CPU first while renders run",
    )
    render_queue: Annotated[int, Field(ge=0, le=1024)] = Field(
        8, description="renders waiting for a worker; one more is 503 with Retry-After"
    )
    memory_budget_bytes: Annotated[int, Field(ge=1 << 26)] = Field(
        default_factory=lambda: default_memory_budget(),
        description="bytes decodes, builds and renders may hold at once (estimated before "
        "the work); past it 503 with Retry-After. Default: a quarter of RAM, at least 1 GiB",
    )
    render_cache_bytes: int = Field(64 << 20, ge=0, description="PNG renders kept in memory")
    request_timeout_s: Annotated[float, Field(gt=0.0, le=3600.0)] = Field(
        120.0, description="seconds before a request not yet answering is 503 request-timeout"
    )
    retry_after_s: Positive = Field(5, description="Retry-After of a 503 when renders queue")
    orphan_grace_s: float = Field(3600.0, ge=0.0, description="age before an orphan is freed")
    demo: bool = Field(True, description="create the demo document on first start")
    demo_size: Annotated[int, Field(ge=32, le=4096)] = 256

    @field_validator("database_url")
    @classmethod
    def _postgresql_url(cls, url: SecretStr | None) -> SecretStr | None:
        if url is not None:
            parse_database_url(url.get_secret_value())
        return url


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings of this process's environment (read once)."""
    return Settings()
