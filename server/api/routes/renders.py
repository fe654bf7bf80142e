"""Renders: the document as a PNG, by the server's renderer (GL worker, numpy fallback)."""

from __future__ import annotations

import hashlib
import math
from typing import Annotated

from fastapi import APIRouter, Query, Response
from pydantic import ValidationError

from server.api.deps import ReadableDep, RendererDep, SettingsDep, StoreDep
from server.api.errors import READ_ERRORS, ApiProblem, body, problems
from server.scene.model import MAX_LIGHTS, DirectionalLight, Document, Light, PointLight

router = APIRouter(prefix="/documents/{document_id}", tags=["render"])
LIGHT_SYNTAX = "point:X,Y,Z or dir:WX,WY,WZ"
PNG = body("image/png", "8-bit RGBA PNG")
Width = Annotated[
    int | None,
    Query(ge=1, le=8192, description="pixels; the height keeps the canvas's aspect ratio"),
]
Converged = Annotated[
    bool,
    Query(
        description=(
            "the image at rest: horizon AO in 64 directions or more and soft shadows with 256 "
            "rays or more (the viewer's frames at rest; slower)"
        )
    ),
]
Lights = Annotated[
    list[str] | None,
    Query(
        alias="light",
        max_length=MAX_LIGHTS,
        description=f"{LIGHT_SYNTAX} (repeat for more); replaces the document's lights",
        examples=["point:40,30,180"],
    ),
]


def parse_light(spec: str, index: int) -> Light:
    """A light from ``point:X,Y,Z`` or ``dir:WX,WY,WZ``; 422 naming ``query.light``."""
    kind, _, rest = spec.partition(":")
    parts = rest.split(",")
    try:
        numbers = tuple(float(part) for part in parts)
        if len(numbers) != 3 or not all(math.isfinite(n) for n in numbers):
            raise ValueError(LIGHT_SYNTAX)
        if kind == "point":
            return PointLight(position=numbers)
        if kind in ("dir", "directional"):
            return DirectionalLight(direction=numbers)
        raise ValueError(LIGHT_SYNTAX)
    except (ValueError, ValidationError) as error:
        message = str(error).splitlines()[-1].strip() if str(error) else LIGHT_SYNTAX
        raise ApiProblem(
            422, "invalid-field", f"light {spec!r}: {message}", field=f"query.light.{index}"
        ) from error


def render_size(document: Document, width: int | None, limit: int) -> tuple[int, int]:
    """``(width, height)`` of a render: the canvas's width (at most ``limit``) by default."""
    canvas = document.canvas
    w = width if width is not None else min(canvas.width, limit)
    h = max(1, round(canvas.height * w / canvas.width))
    if w > limit or h > limit:
        raise ApiProblem(
            422,
            "render-too-large",
            f"a render of {w}×{h} exceeds the limit of {limit} px per side",
            field="query.width",
        )
    return w, h


@router.get(
    "/render.png", response_class=Response, responses={**PNG, **READ_ERRORS, **problems(503)}
)
def render(
    record: ReadableDep,
    store: StoreDep,
    renderer: RendererDep,
    settings: SettingsDep,
    width: Width = None,
    light: Lights = None,
    converged: Converged = False,
) -> Response:
    """Render the document (its own lights, or those given); cached per version."""
    document = record.document
    lights = [parse_light(spec, i) for i, spec in enumerate(light)] if light else None
    size = render_size(document, width, settings.max_render_px)
    specs = tuple(item.model_dump_json() for item in lights) if lights is not None else None
    key = (document.id, document.version, size, specs, converged)
    images = store.images(document)
    png = renderer.render_png(key, document, images, lights, size, converged=converged)
    tag = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
    headers = {"ETag": f'"{document.version}-{tag}"', "Cache-Control": "private, no-cache"}
    return Response(png, media_type="image/png", headers=headers)
