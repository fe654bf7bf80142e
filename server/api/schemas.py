"""Request and response bodies: ``XCreate``, ``XUpdate`` (every field optional), ``XPublic``.

The document itself is :class:`~server.scene.model.Document`, the schema of the
``.mock3d`` file; these wrap it with what only the service knows (visibility, times,
the edit token once). An update changes exactly the fields it names; a nested object
(``render``, ``material``, ``placement``) is merged field by field the same way.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.config import JsonDict

from server.scene.model import (
    MAX_LIGHTS,
    Canvas,
    Document,
    Finite,
    Identifier,
    Layer,
    Light,
    Material,
    Placement,
    RenderSettings,
    Rgb,
    Rgba,
    ShapeImport,
    Unit,
)
from server.storage.base import Visibility

Title = Annotated[str, Field(max_length=500)]
Name = Annotated[str, Field(max_length=200)]

DOCUMENT_EXAMPLE: JsonDict = {
    "title": "Endless ring",
    "canvas": {"width": 256, "height": 256},
    "visibility": "unlisted",
    "ambient": 0.1,
    "lights": [{"kind": "point", "position": [40.0, 30.0, 180.0]}],
}
LIGHTS_EXAMPLE: JsonDict = {
    "lights": [
        {"kind": "point", "position": [40.0, 30.0, 180.0], "color": [1.0, 0.9, 0.75]},
        {"kind": "directional", "direction": [0.9, 0.15, 0.35], "intensity": 0.35},
    ]
}


class _Schema(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BackgroundColor(_Schema):
    """A plain background colour (RGBA in [0, 1])."""

    color: Rgba = (1.0, 1.0, 1.0, 1.0)


class EnvironmentColor(_Schema):
    """A plain environment colour (RGB in [0, 1])."""

    color: Rgb = (0.55, 0.6, 0.7)


class DocumentCreate(_Schema):
    """A new, empty document: canvas, lights and settings; layers are added afterwards."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [DOCUMENT_EXAMPLE]})

    title: Title = ""
    canvas: Canvas = Canvas(width=512, height=512)
    visibility: Visibility = "unlisted"
    background: BackgroundColor = BackgroundColor()
    environment: EnvironmentColor = EnvironmentColor()
    lights: Annotated[list[Light], Field(max_length=MAX_LIGHTS)] = []
    ambient: Unit = 0.0
    render: RenderSettings = RenderSettings()
    default_ray_angle_deg: Finite = 90.0


class DocumentUpdate(_Schema):
    """Fields of the document to change; ``render`` is merged field by field."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"title": "Renamed", "render": {"ao": "off"}}]},
    )

    title: Title | None = None
    canvas: Canvas | None = None
    visibility: Visibility | None = None
    background: BackgroundColor | None = None
    environment: EnvironmentColor | None = None
    ambient: Unit | None = None
    render: RenderSettings | None = None
    default_ray_angle_deg: Finite | None = None


class DocumentPublic(_Schema):
    """A stored document and its access settings."""

    id: str
    visibility: Visibility
    version: int
    created_at: float
    updated_at: float
    share_path: str
    document: Document


class DocumentCreated(DocumentPublic):
    """A new document and its edit token: shown this once, never again."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "id": "Xy3k9TqLm2bV8wRf0aZcPg",
                    "edit_token": "q7C2fS0mH9vN4bK1xW8zL3pR6tY5uE0aJdGiOcVbMnQ",
                    "visibility": "unlisted",
                    "version": 1,
                    "created_at": 1767225600.0,
                    "updated_at": 1767225600.0,
                    "share_path": "/d/Xy3k9TqLm2bV8wRf0aZcPg",
                    "document": {
                        "id": "Xy3k9TqLm2bV8wRf0aZcPg",
                        "canvas": {"width": 256, "height": 256},
                        "version": 1,
                    },
                }
            ]
        },
    )

    edit_token: str = Field(description="send as 'Authorization: Bearer …' on every write")


class DocumentSummary(_Schema):
    """One entry of a document list."""

    id: str
    title: str
    visibility: Visibility
    version: int
    canvas: Canvas
    layers: int
    created_at: float
    updated_at: float


class DocumentsPublic(_Schema):
    """A page of documents and how many there are in all."""

    data: list[DocumentSummary]
    count: int


class LayerUpdate(_Schema):
    """Fields of the layer to change; nested objects are merged field by field."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"placement": {"x": 12.0, "rotation_deg": 30.0}, "material": {"specular": 0.4}}
            ]
        },
    )

    name: Name | None = None
    visible: bool | None = None
    placement: Placement | None = None
    z: Finite | None = None
    tilt: tuple[Finite, Finite] | None = None
    material: Material | None = None
    shape_import: ShapeImport | None = None


class LayerOrder(_Schema):
    """Every layer id of the document, back to front, in the new order."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"order": ["floor", "ring", "lens"]}]}
    )

    order: Annotated[list[Identifier], Field(max_length=64)]


class LayersPublic(_Schema):
    """The document's layers, back to front."""

    data: list[Layer]
    count: int


class LightsPublic(_Schema):
    """The document's lights (they replace the previous list as a whole)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [LIGHTS_EXAMPLE]})

    lights: Annotated[list[Light], Field(max_length=MAX_LIGHTS)]


class ImportResult(DocumentCreated):
    """An imported document: a new id and a new edit token."""


class DatabaseHealth(_Schema):
    """Which database holds the metadata, and whether it answered a query just now."""

    kind: Literal["sqlite", "postgresql"]
    reachable: bool


class GLWorkerHealth(_Schema):
    """The GL render worker: ``ready`` (its context exists), ``not started`` (made by the
    first GL render), ``unavailable`` (``detail`` says why: numpy renders) or ``off``."""

    state: Literal["off", "not started", "ready", "unavailable"]
    detail: str | None = None


class RenderQueueHealth(_Schema):
    """This process's render queue: renders running or waiting now, and its bounds."""

    admitted: int
    workers: int
    waiting: int


class MemoryHealth(_Schema):
    """This process's memory budget and the bytes reserved against it now."""

    budget_bytes: int
    reserved_bytes: int


class Health(_Schema):
    """The service is up; what it renders with; its database; its limits now."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "status": "ok",
                    "schema_version": 1,
                    "renderer": "gl",
                    "database": {"kind": "postgresql", "reachable": True},
                    "gl_worker": {"state": "ready", "detail": None},
                    "render_queue": {"admitted": 1, "workers": 1, "waiting": 8},
                    "memory": {"budget_bytes": 4294967296, "reserved_bytes": 0},
                }
            ]
        },
    )

    status: Literal["ok"] = "ok"
    schema_version: int
    renderer: Literal["gl", "numpy", "not yet used"]
    database: DatabaseHealth
    gl_worker: GLWorkerHealth
    render_queue: RenderQueueHealth
    memory: MemoryHealth


class Readiness(_Schema):
    """The service takes requests: migrations done, the database reachable."""

    ready: Literal[True] = True
    database: DatabaseHealth


class BackgroundColorPut(_Schema):
    """``PUT …/background`` as JSON: the colour (RGBA in [0, 1]) behind every layer, shown
    where there is no background image or where it is transparent; an image stays."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"color": [0.1, 0.1, 0.12, 1.0]}]}
    )

    color: Rgba


class EnvironmentColorPut(_Schema):
    """``PUT …/environment`` as JSON: the reflected colour (RGB in [0, 1]) where there is no
    environment image; an image stays."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"color": [0.55, 0.6, 0.7]}]}
    )

    color: Rgb
