"""Shape-map builders (DESIGN.md §6) over HTTP: images in, a shape map (or paintings) out.

``POST /shape-maps/{builder}`` takes multipart ``images`` (repeated, in the builder's
order) and ``params`` (a JSON object of the builder's parameters) and answers the built
image as a PNG: the shape map (16-bit RGBA, the normal_gl / thickness encoding) or, with
``?output=light`` or ``dark``, a painting the builder gives. ``POST
/documents/{id}/layers/{layer}/shape-maps/{builder}`` stores everything the builder gives
into that layer's channels instead. ``GET /shape-maps`` lists the builders, their inputs
and their parameters' JSON schemas.

Builds run in the request (FastAPI's thread pool) and are bounded by the upload limits
and by ``max_build_pixels``; progress goes to the server log.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

import numpy as np
from fastapi import APIRouter, File, Form, Query, Response, UploadFile
from pydantic import BaseModel, ValidationError

from server.api.deps import LayerId, SettingsDep, StoreDep, WritableDep
from server.api.edits import find_layer, set_channels
from server.api.errors import WRITE_ERRORS, ApiProblem, body, invalid, problems
from server.api.settings import Settings
from server.api.uploads import hold_build, read_image
from server.api.views import commit
from server.scene.builders.base import BuildError, Built, as_rgba, output_image
from server.scene.builders.mesh import MeshParams
from server.scene.builders.registry import BUILDERS, ImageBuilder
from server.scene.model import Document, Layer, ShapeImport
from server.storage.base import StoredDocument
from server.storage.codecs import encode_png
from server.storage.images import ChannelMismatchError, Upload, check_channel_size
from server.storage.store import DocumentStore

M = TypeVar("M", bound=BaseModel)
router = APIRouter(tags=["shape maps"])
log = logging.getLogger("mock3d.api.build")
PNG = body("image/png", "the built image as PNG (a shape map is 16-bit RGBA)")
BUILD_ERRORS = problems(413, 415, 422)


class BuilderInfo(BaseModel):
    """One builder: what it takes and gives, and its parameters' JSON schema."""

    name: str
    summary: str
    inputs: list[str]
    at_least: int
    at_most: int | None
    gives: list[str]
    params: dict[str, Any]


class BuilderList(BaseModel):
    """Every image builder."""

    data: list[BuilderInfo]


@router.get("/shape-maps", responses=problems(422))
def list_builders() -> BuilderList:
    """The shape-map builders, their inputs, outputs and parameters (JSON schemas)."""
    images = [
        BuilderInfo(
            name=b.name,
            summary=b.summary,
            inputs=list(b.inputs),
            at_least=b.at_least,
            at_most=b.at_most,
            gives=list(b.gives),
            params=b.params.model_json_schema(),
        )
        for b in BUILDERS.values()
    ]
    mesh = BuilderInfo(
        name="mesh",
        summary="a mesh (OBJ, glTF, GLB) rendered orthographically on the GL path; "
        "multipart field `mesh`, not `images`",
        inputs=["MESH"],
        at_least=1,
        at_most=1,
        gives=["shape"],
        params=MeshParams.model_json_schema(),
    )
    return BuilderList(data=[*images, mesh])


def parse_params(model: type[M], raw: str) -> M:
    """A builder's parameters (``model``) from the ``params`` form field; 422 naming it."""
    try:
        data = json.loads(raw) if raw.strip() else {}
    except json.JSONDecodeError as error:
        raise ApiProblem(
            422, "invalid-field", f"params is not JSON: {error.msg}", field="form.params"
        ) from error
    if not isinstance(data, dict):
        raise ApiProblem(422, "invalid-field", "params must be a JSON object", field="form.params")
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise invalid(error, "form.params") from error


def read_inputs(
    files: list[UploadFile], settings: Settings, builder: ImageBuilder
) -> list[np.ndarray]:
    """The uploaded images as float64 RGBA, each within the upload and build limits."""
    limit = min(settings.max_build_pixels, builder.max_pixels or settings.max_build_pixels)
    images = []
    for index, file in enumerate(files):
        upload = read_image(file, f"form.images.{index}", settings)
        rows, cols = upload.size
        if rows * cols > limit:
            raise ApiProblem(
                413,
                "too-many-pixels",
                f"images[{index}] has {rows * cols} pixels; {builder.name} takes at most {limit}",
                field=f"form.images.{index}",
            )
        hold_build(rows * cols, f"building from form.images.{index}")
        images.append(as_rgba(upload.array))
    return images


def run_builder(builder: ImageBuilder, images: list[np.ndarray], params: BaseModel) -> Built:
    """Build, logging progress; BuildError becomes a 422 naming the input or parameter."""

    def progress(fraction: float, what: str) -> None:
        log.info("%s: %3.0f%% %s", builder.name, 100 * fraction, what)

    try:
        return builder.build(images, params, progress)
    except BuildError as error:
        where = error.where.replace("images[", "form.images.").replace("]", "")
        where = where if where.startswith("form.") else f"form.{where}"
        raise ApiProblem(422, "unbuildable", str(error), field=where) from error


def _outputs_doc(builder: ImageBuilder) -> str:
    fields = builder.params.model_fields
    lines = [
        f"- `{name}`: {info.description or ''} (default `{info.get_default()!r}`)"
        if not info.is_required()
        else f"- `{name}` (required): {info.description or ''}"
        for name, info in fields.items()
    ]
    count = (
        f"{builder.at_least}"
        if builder.at_most == builder.at_least
        else f"{builder.at_least} or more"
        if builder.at_most is None
        else f"{builder.at_least} to {builder.at_most}"
    )
    return (
        f"Builds {builder.summary}.\n\nImages ({count}, in order): "
        f"{', '.join(builder.inputs)}. Gives: {', '.join(builder.gives)}.\n\n"
        f"`params` ({builder.params.__name__}, a JSON object):\n\n" + "\n".join(lines or ["- none"])
    )


Images = Annotated[list[UploadFile], File(description="the input images, in the builder's order")]
Params = Annotated[str, Form(description="a JSON object of the builder's parameters")]


Output = Annotated[
    str | None,
    Query(description="which output to answer: shape (the default) or a painting it gives"),
]


def _build_route(builder: ImageBuilder) -> Callable[..., Response]:
    def build(
        images: Images, settings: SettingsDep, params: Params = "{}", output: Output = None
    ) -> Response:
        chosen = output or builder.gives[0]
        if chosen not in builder.gives:
            raise ApiProblem(
                422,
                "invalid-field",
                f"{builder.name} gives {', '.join(builder.gives)}, not {chosen!r}",
                field="query.output",
            )
        parsed = parse_params(builder.params, params)
        built = run_builder(builder, read_inputs(images, settings, builder), parsed)
        return Response(encode_png(output_image(built, chosen)), media_type="image/png")

    return build


def _store_route(builder: ImageBuilder) -> Callable[..., Layer]:
    def build_into_layer(
        layer_id: LayerId,
        record: WritableDep,
        images: Images,
        store: StoreDep,
        settings: SettingsDep,
        response: Response,
        params: Params = "{}",
    ) -> Layer:
        find_layer(record.document, layer_id)
        parsed = parse_params(builder.params, params)
        built = run_builder(builder, read_inputs(images, settings, builder), parsed)
        return store_built(built, builder.gives, layer_id, record, store, response)

    return build_into_layer


def store_built(
    built: Built,
    gives: tuple[str, ...],
    layer_id: str,
    record: StoredDocument,
    store: DocumentStore,
    response: Response,
) -> Layer:
    """Store a build's outputs as the layer's channels: a new version of the document."""
    layer = find_layer(record.document, layer_id)
    uploads = {}
    for output in gives:
        array = output_image(built, output)
        uploads[output] = Upload(array, encode_png(array))
    _fit(layer, store, uploads)
    document = set_channels(record.document, layer_id, {k: u.key for k, u in uploads.items()})
    if "shape" in uploads:
        # the stored shape map is in the builders' encoding, whatever the layer read before
        document = _reset_import(document, layer_id)
    store.put_uploads(uploads.values())
    return find_layer(commit(store, record, document, response).document, layer_id)


def _fit(layer: Layer, store: DocumentStore, uploads: dict[str, Upload]) -> None:
    """The new channels must fit the layer's shape map, and a new shape map the channels
    the layer keeps (the same aspect ratio: storage/images.py)."""
    sizes: dict[str, tuple[int, int]] = {}
    for channel, key in layer.channels.items():
        if channel not in uploads:
            rows, cols = store.image(key).shape[:2]
            sizes[channel] = (int(rows), int(cols))
    sizes.update({kind: upload.size for kind, upload in uploads.items()})
    shape = sizes["shape"]
    for kind, size in sizes.items():
        try:
            check_channel_size(kind, size, shape)
        except ChannelMismatchError as error:
            raise ApiProblem(422, "channel-mismatch", str(error), field="form.images") from error


def _reset_import(document: Document, layer_id: str) -> Document:
    layers = [
        layer.model_copy(update={"shape_import": ShapeImport()}) if layer.id == layer_id else layer
        for layer in document.layers
    ]
    return document.model_copy(update={"layers": layers})


for _builder in BUILDERS.values():
    router.add_api_route(
        f"/shape-maps/{_builder.name}",
        _build_route(_builder),
        methods=["POST"],
        response_class=Response,
        responses={**PNG, **BUILD_ERRORS},
        summary=f"Build with {_builder.name}",
        description=_outputs_doc(_builder),
        operation_id=f"build_{_builder.name.replace('-', '_')}",
    )
    router.add_api_route(
        f"/documents/{{document_id}}/layers/{{layer_id}}/shape-maps/{_builder.name}",
        _store_route(_builder),
        methods=["POST"],
        responses={**WRITE_ERRORS, **BUILD_ERRORS},
        summary=f"Build with {_builder.name} into a layer",
        description=_outputs_doc(_builder)
        + "\n\nStores every output into the layer's channels (a new version).",
        operation_id=f"build_{_builder.name.replace('-', '_')}_into_layer",
        tags=["shape maps", "layers"],
    )
