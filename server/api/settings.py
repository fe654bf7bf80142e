"""The web service's settings: read from ``MOCK3D_*`` environment variables.

``Settings()`` reads the environment (``MOCK3D_DATA_DIR=/srv/mock3d``); tests and the
command line build one explicitly and pass it to ``create_app(settings)``.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from server.storage.codecs import MAX_PIXELS
from server.storage.images import MAX_UPLOAD_BYTES

#: a builder's input at most 2048² (inflation at 1024² takes seconds, memory grows with it)
MAX_BUILD_PIXELS = 2048 * 2048

Positive = Annotated[int, Field(ge=1)]


class Settings(BaseSettings):
    """Everything a deployment may change; the defaults run on one machine, no set-up."""

    model_config = SettingsConfigDict(env_prefix="MOCK3D_", frozen=True, extra="forbid")

    data_dir: Path = Field(Path("data"), description="SQLite database and image blobs")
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
    max_render_px: Positive = Field(2048, description="largest width or height of a render")
    render_backend: Literal["auto", "gl", "numpy"] = "auto"
    render_queue: Positive = Field(4, description="renders waiting or running at once")
    render_cache_bytes: int = Field(64 << 20, ge=0, description="PNG renders kept in memory")
    retry_after_s: Positive = Field(5, description="Retry-After of a 503 when renders queue")
    orphan_grace_s: float = Field(3600.0, ge=0.0, description="age before an orphan is freed")
    demo: bool = Field(True, description="create the demo document on first start")
    demo_size: Annotated[int, Field(ge=32, le=4096)] = 256


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings of this process's environment (read once)."""
    return Settings()
