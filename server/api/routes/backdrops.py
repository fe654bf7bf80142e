"""The document's background and environment: a colour and an optional image each.

``PUT /documents/{id}/background`` takes either multipart ``image`` (any size: it is
stretched over the canvas) or JSON ``{"color": [r, g, b, a]}``; ``DELETE …/background/image``
removes the image (the colour shows again). ``…/environment`` is the same with an RGB
colour (the image is what reflective layers mirror, DESIGN.md §4). Writes need the token
and ``If-Match``, and answer the new ETag with what was set.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ValidationError
from starlette.datastructures import UploadFile as StarletteUpload

from server.api.deps import ReadableDep, SettingsDep, StoreDep, WritableDep, etag
from server.api.errors import READ_ERRORS, WRITE_ERRORS, ApiProblem, body, invalid, problems
from server.api.schemas import BackgroundColorPut, EnvironmentColorPut
from server.api.settings import Settings
from server.api.uploads import read_image
from server.api.views import commit
from server.scene.model import Background, Document, Environment
from server.storage.base import StoredDocument
from server.storage.images import Upload
from server.storage.store import DocumentStore

router = APIRouter(prefix="/documents/{document_id}")
PNG = body("image/png", "the image as PNG")


@dataclass(frozen=True)
class _Backdrop:
    """One of the two: its document field, model, JSON body and what it is for."""

    name: str
    model: type[Background] | type[Environment]
    color_body: type[BaseModel]
    what: str


BACKDROPS = (
    _Backdrop(
        "background",
        Background,
        BackgroundColorPut,
        "what lies behind every layer: an image stretched over the canvas, over a colour",
    ),
    _Backdrop(
        "environment",
        Environment,
        EnvironmentColorPut,
        "what reflective layers mirror (DESIGN §4): an image, or a plain colour",
    ),
)


def _request_body(backdrop: _Backdrop) -> dict[str, Any]:
    image = {
        "type": "string",
        "format": "binary",
        "description": "PNG, JPEG or WebP (8- or 16-bit PNG), any size",
    }
    return {
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {"schema": backdrop.color_body.model_json_schema()},
                "multipart/form-data": {
                    "schema": {
                        "type": "object",
                        "properties": {"image": image},
                        "required": ["image"],
                    }
                },
            },
        }
    }


async def _image(request: Request, settings: Settings) -> Upload:
    async with request.form() as form:  # closes the spooled file afterwards
        unknown = sorted(set(form.keys()) - {"image"})
        if unknown:
            raise ApiProblem(
                422,
                "unknown-field",
                f"unknown form field {unknown[0]!r}; the field is 'image'",
                field=f"form.{unknown[0]}",
            )
        file = form.get("image")
        if not isinstance(file, StarletteUpload):
            raise ApiProblem(
                422, "missing-image", "send the image as file field 'image'", field="form.image"
            )
        # read_image reads only .file, which starlette's UploadFile (FastAPI's base) has
        return await run_in_threadpool(read_image, file, "form.image", settings)  # type: ignore[arg-type]


async def _color(request: Request, model: type[BaseModel]) -> Any:
    raw = await request.body()
    try:
        return model.model_validate_json(raw).model_dump()["color"]
    except ValidationError as error:
        if any(item["type"] == "json_invalid" for item in error.errors()):
            raise ApiProblem(400, "malformed-json", "the body is not JSON", field="body") from error
        raise invalid(error, "body") from error


def _with(document: Document, backdrop: _Backdrop, **fields: Any) -> Document:
    current = getattr(document, backdrop.name)
    changed = backdrop.model.model_validate({**current.model_dump(), **fields})
    return document.model_copy(update={backdrop.name: changed})


def _store(
    store: DocumentStore,
    record: StoredDocument,
    document: Document,
    upload: Upload | None,
    response: Response,
) -> StoredDocument:
    if upload is not None:
        store.put_uploads([upload])
    return commit(store, record, document, response)


def _read_route(backdrop: _Backdrop) -> Callable[..., Any]:
    def read(record: ReadableDep, response: Response) -> Any:
        response.headers["ETag"] = etag(record.document.version)
        return getattr(record.document, backdrop.name)

    return read


def _put_route(backdrop: _Backdrop) -> Callable[..., Any]:
    async def put(
        request: Request,
        record: WritableDep,
        store: StoreDep,
        settings: SettingsDep,
        response: Response,
    ) -> Any:
        kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
        upload = None
        if kind == "multipart/form-data":
            upload = await _image(request, settings)
            document = _with(record.document, backdrop, image=upload.key)
        elif kind == "application/json":
            document = _with(
                record.document, backdrop, color=await _color(request, backdrop.color_body)
            )
        else:
            raise ApiProblem(
                415,
                "unsupported-media-type",
                f"send multipart/form-data (image) or application/json (color), not {kind!r}",
                field="header.Content-Type",
            )
        stored = await run_in_threadpool(_store, store, record, document, upload, response)
        return getattr(stored.document, backdrop.name)

    return put


def _delete_route(backdrop: _Backdrop) -> Callable[..., Any]:
    def delete_image(record: WritableDep, store: StoreDep, response: Response) -> Any:
        document = _with(record.document, backdrop, image=None)
        return getattr(commit(store, record, document, response).document, backdrop.name)

    return delete_image


def _image_route(backdrop: _Backdrop) -> Callable[..., Response]:
    def download_image(record: ReadableDep, store: StoreDep) -> Response:
        key = getattr(record.document, backdrop.name).image
        if key is None:
            raise ApiProblem(
                404, "not-found", f"the document has no {backdrop.name} image", field="path"
            )
        headers = {"ETag": f'"{key}"', "Cache-Control": "private, max-age=31536000, immutable"}
        return Response(store.image_bytes(key), media_type="image/png", headers=headers)

    return download_image


for _b in BACKDROPS:
    _path = f"/{_b.name}"
    router.add_api_route(
        _path,
        _read_route(_b),
        methods=["GET"],
        response_model=_b.model,
        responses=READ_ERRORS,
        summary=f"Read the {_b.name}",
        description=f"The document's {_b.name}: {_b.what}.",
        operation_id=f"read_{_b.name}",
        tags=[_b.name],
    )
    router.add_api_route(
        _path,
        _put_route(_b),
        methods=["PUT"],
        response_model=_b.model,
        responses={**WRITE_ERRORS, **problems(400, 413, 415)},
        summary=f"Set the {_b.name}'s image or colour",
        description=f"Set the {_b.name} ({_b.what}): multipart `image` sets the image, JSON "
        '`{"color": …}` the colour; the other stays. Answers the new '
        f"{_b.name} and ETag.",
        operation_id=f"set_{_b.name}",
        tags=[_b.name],
        openapi_extra=_request_body(_b),
    )
    router.add_api_route(
        f"{_path}/image",
        _delete_route(_b),
        methods=["DELETE"],
        response_model=_b.model,
        responses=WRITE_ERRORS,
        summary=f"Remove the {_b.name} image",
        description=f"Remove the {_b.name} image; its colour shows again. Answers the new "
        f"{_b.name} and ETag.",
        operation_id=f"remove_{_b.name}_image",
        tags=[_b.name],
    )
    router.add_api_route(
        f"{_path}/image",
        _image_route(_b),
        methods=["GET"],
        response_class=Response,
        responses={**PNG, **READ_ERRORS},
        summary=f"Download the {_b.name} image",
        description=f"The {_b.name} image as PNG (404 when there is none).",
        operation_id=f"download_{_b.name}_image",
        tags=[_b.name],
    )
