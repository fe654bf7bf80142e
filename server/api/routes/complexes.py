"""Layers whose geometry is a 2-complex (DESIGN.md §7): create one, read, replace or patch
its complex (points, corner vectors), apply an operation; every change re-rasterises the
layer's ``shape`` and ``depth`` channels (server/scene/complex_raster.py) in the same
version. The complex is in the layer's image pixels: a layer made from one is placed at the
identity (its image is the canvas's size) and moves, scales and turns like any other layer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, Response, status
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import LayerId, ReadableDep, SettingsDep, StoreDep, WritableDep, etag
from server.api.edits import add_layer, find_layer, set_complex
from server.api.errors import READ_ERRORS, WRITE_ERRORS, ApiProblem, problems
from server.api.security import new_document_id
from server.api.settings import Settings
from server.api.views import commit
from server.scene import complex_ops as ops
from server.scene.complex import Complex, Corner
from server.scene.complex_raster import default_corners, depth_png, rasterize
from server.scene.model import Document, Identifier, Layer
from server.storage.base import StoredDocument
from server.storage.codecs import encode_png
from server.storage.images import Upload
from server.storage.store import DocumentStore

router = APIRouter(prefix="/documents/{document_id}/layers", tags=["2-complexes"])
shapes = APIRouter(tags=["2-complexes"])
ERRORS = {**WRITE_ERRORS, **problems(409, 413)}


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ComplexLayerCreate(_Body):
    """A new layer on top whose geometry is ``complex`` (rasterised at the canvas size)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "name": "Patch",
                    "complex": {
                        "format": "mock3d-complex",
                        "version": 1,
                        "points": [
                            [8, 8, 0],
                            [24, 8, 0],
                            [40, 8, 0],
                            [56, 8, 0],
                            [56, 24, 0],
                            [56, 40, 0],
                            [56, 56, 0],
                            [40, 56, 0],
                            [24, 56, 0],
                            [8, 56, 0],
                            [8, 40, 0],
                            [8, 24, 0],
                        ],
                        "edges": [
                            {"points": [0, 1, 2, 3]},
                            {"points": [3, 4, 5, 6]},
                            {"points": [6, 7, 8, 9]},
                            {"points": [9, 10, 11, 0]},
                        ],
                        "faces": [{"edges": [0, 1, 2, 3]}],
                    },
                }
            ]
        },
    )

    id: Identifier | None = None
    name: Annotated[str, Field(max_length=200)] = ""
    complex: Complex


class CornerEdit(_Body):
    """Corner ``corner`` (0–3) of face ``face`` set to ``vector`` and ``thickness``."""

    face: Annotated[int, Field(ge=0)]
    corner: Annotated[int, Field(ge=0, le=3)]
    vector: tuple[float, float]
    thickness: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0


class ComplexPatch(_Body):
    """Points moved (``{"3": [x, y, z]}``, ``null`` keeps a coordinate) and corners set."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "points": {"5": [None, None, 12.0]},
                    "corners": [{"face": 0, "corner": 2, "vector": [0.3, -0.4]}],
                }
            ]
        },
    )

    points: dict[int, tuple[float | None, float | None, float | None]] = {}
    corners: list[CornerEdit] = []


class Operation(_Body):
    """An operation on the layer's complex and its arguments (server/scene/complex_ops.py)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"operation": "split-face", "args": {"face": 0}}]},
    )

    operation: str
    args: dict[str, Any] = {}


#: the operations on an existing complex, by name: what they take (the creation operations
#: make a complex from nothing: POST …/complex with one built by `mock3d complex grid` etc.)
OPERATIONS: dict[str, Callable[..., Complex]] = {
    "split-edge": ops.split_edge,
    "split-face": ops.split_face,
    "insert-quad": ops.insert_quad,
    "remove-quad": ops.remove_quad,
    "insert-handle": ops.insert_handle,
    "extrude": ops.extrude,
    "wrinkle": ops.wrinkle,
    "move-points": ops.move_points,
}


#: the most faces a request rasterises, and faces × pixels: a request's rasterisation stays
#: within seconds (64 faces at 256² take about 6 s on a 2-core machine)
MAX_RASTER_FACES = 256
RASTER_BUDGET = 64 * 256 * 256


def _channels(complex_: Complex, size: tuple[int, int], settings: Settings) -> dict[str, Upload]:
    """The shape map and depth of ``complex_`` at ``size`` as uploads (16-bit PNGs)."""
    width, height = size
    faces = len(complex_.faces)
    if faces > MAX_RASTER_FACES or faces * width * height > RASTER_BUDGET:
        raise ApiProblem(
            413,
            "complex-too-large",
            f"a 2-complex of {faces} faces at {width}×{height} is more than a request "
            f"rasterises (at most {MAX_RASTER_FACES} faces, and faces × pixels at most "
            f"{RASTER_BUDGET})",
            field="body.complex.faces",
        )
    if width * height > settings.max_build_pixels:
        raise ApiProblem(
            413,
            "too-many-pixels",
            f"a 2-complex rasterised at {width}×{height} = {width * height} pixels exceeds "
            f"the build limit of {settings.max_build_pixels}",
            field="body.complex",
        )
    try:
        shape, depth = rasterize(complex_, width, height)
        codes, offset = depth_png(depth, shape[..., 3])
    except ValueError as error:
        raise ApiProblem(422, "unrasterizable", str(error), field="body.complex") from error
    if offset != 0.0:
        raise ApiProblem(
            422,
            "depth-out-of-range",
            f"the complex's z reaches below 0 (by {-offset:g} px): keep z ≥ 0 and move the "
            "layer in depth with its base z",
            field="body.complex.points",
        )
    shape16 = np.rint(np.clip(shape, 0.0, 1.0) * 65535.0).astype(np.uint16)
    return {
        "shape": Upload(shape16, encode_png(shape16)),
        "depth": Upload(codes, encode_png(codes)),
    }


def _committed(
    record: StoredDocument,
    store: DocumentStore,
    response: Response,
    document: Document,
    uploads: dict[str, Upload],
    layer_id: str,
) -> Layer:
    """Store the uploads and ``document`` as one new version; the layer as stored."""
    store.put_uploads(uploads.values())
    return find_layer(commit(store, record, document, response).document, layer_id)


def _replace(
    record: StoredDocument,
    store: DocumentStore,
    settings: Settings,
    response: Response,
    layer_id: str,
    complex_: Complex,
) -> Layer:
    layer = find_layer(record.document, layer_id)
    canvas = record.document.canvas
    size = (canvas.width, canvas.height)
    if layer.complex is not None and "shape" in layer.channels:
        rows, cols = store.image(layer.channels["shape"]).shape[:2]
        size = (int(cols), int(rows))  # the layer's own image size, kept
    uploads = _channels(complex_, size, settings)
    document = set_complex(
        record.document,
        layer_id,
        complex_.model_dump(mode="json", exclude_none=True),
        {kind: upload.key for kind, upload in uploads.items()},
    )
    return _committed(record, store, response, document, uploads, layer_id)


def _complex_of(layer: Layer) -> Complex:
    if layer.complex is None:
        raise ApiProblem(
            409,
            "not-a-complex",
            f"layer {layer.id!r} is a picture, not a 2-complex "
            "(make one with POST …/layers/complex)",
            field="path.layer_id",
        )
    return layer.complex


@router.post("/complex", status_code=status.HTTP_201_CREATED, responses=ERRORS)
def create_complex_layer(
    body: ComplexLayerCreate,
    record: WritableDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
) -> Layer:
    """Add a layer on top whose geometry is a 2-complex: its shape and depth rasterised."""
    document = record.document
    new_id = body.id or new_document_id()
    uploads = _channels(body.complex, (document.canvas.width, document.canvas.height), settings)
    changed = add_layer(
        document,
        new_id,
        body.name,
        {kind: upload.key for kind, upload in uploads.items()},
        complex_=body.complex.model_dump(mode="json", exclude_none=True),
        where="body",
    )
    made = _committed(record, store, response, changed, uploads, new_id)
    response.headers["Location"] = f"/api/v1/documents/{document.id}/layers/{new_id}/complex"
    return made


@router.get("/{layer_id}/complex", responses={**READ_ERRORS, **problems(409)})
def read_complex(
    layer_id: LayerId,
    record: ReadableDep,
    response: Response,
    resolved: Annotated[
        bool, Query(description="every face's corners given: its own, or the defaults")
    ] = False,
) -> Complex:
    """The layer's 2-complex (with ``resolved``, the corners it rasterises with)."""
    response.headers["ETag"] = etag(record.document.version)
    complex_ = _complex_of(find_layer(record.document, layer_id))
    if not resolved:
        return complex_
    faces = [
        face.model_copy(update={"corners": corners})
        for face, corners in zip(complex_.faces, default_corners(complex_), strict=True)
    ]
    return complex_.model_copy(update={"faces": faces})


@router.put("/{layer_id}/complex", responses=ERRORS)
def replace_complex(
    layer_id: LayerId,
    body: Complex,
    record: WritableDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
) -> Layer:
    """Replace the layer's 2-complex (a picture layer becomes a complex one); re-rasterised."""
    find_layer(record.document, layer_id)
    return _replace(record, store, settings, response, layer_id, body)


@router.patch("/{layer_id}/complex", responses=ERRORS)
def patch_complex(
    layer_id: LayerId,
    body: ComplexPatch,
    record: WritableDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
) -> Layer:
    """Move points and set corner vectors of the layer's 2-complex; re-rasterised."""
    complex_ = _complex_of(find_layer(record.document, layer_id))
    try:
        if body.points:
            complex_ = ops.move_points(complex_, body.points)
        if body.corners:
            complex_ = _with_corners(complex_, body.corners)
    except ValueError as error:
        raise ApiProblem(422, "invalid-field", str(error), field="body") from error
    return _replace(record, store, settings, response, layer_id, complex_)


def _with_corners(complex_: Complex, edits: Sequence[CornerEdit]) -> Complex:
    defaults = default_corners(complex_)
    faces = list(complex_.faces)
    for edit in edits:
        if edit.face >= len(faces):
            raise ValueError(f"corners: face {edit.face} does not exist ({len(faces)} faces)")
        face = faces[edit.face]
        corners = list(face.corners or defaults[edit.face])
        corners[edit.corner] = Corner(vector=edit.vector, thickness=edit.thickness)
        faces[edit.face] = face.model_copy(update={"corners": tuple(corners)})
    return Complex.model_validate(
        {**complex_.model_dump(), "faces": [f.model_dump() for f in faces]}
    )


@router.post("/{layer_id}/complex/operations", responses=ERRORS)
def apply_operation(
    layer_id: LayerId,
    body: Operation,
    record: WritableDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
) -> Layer:
    """Apply an operation (split-edge, split-face, insert-quad, remove-quad, insert-handle,
    extrude, wrinkle, move-points) to the layer's 2-complex; re-rasterised."""
    operation = OPERATIONS.get(body.operation)
    if operation is None:
        raise ApiProblem(
            422,
            "unknown-operation",
            f"no operation {body.operation!r} (one of {', '.join(sorted(OPERATIONS))})",
            field="body.operation",
        )
    complex_ = _complex_of(find_layer(record.document, layer_id))
    try:
        changed = operation(complex_, **body.args)
    except (TypeError, ValueError) as error:
        raise ApiProblem(
            422, "invalid-field", f"{body.operation}: {error}", field="body.args"
        ) from error
    return _replace(record, store, settings, response, layer_id, changed)


class ShapeRequest(_Body):
    """The arguments of a creation operation (server/scene/complex_shapes.py)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"args": {"cx": 32, "cy": 32, "radius": 20, "sides": 6}}]},
    )

    args: dict[str, Any]


#: the creation operations, by name
SHAPES: dict[str, Callable[..., Complex]] = {
    "grid": ops.grid,
    "polygon": ops.polygon,
    "toroid": ops.toroid,
    "thicken": ops.thicken,
}


@shapes.post("/complexes/{kind}", responses=problems(422))
def make_complex(kind: str, body: ShapeRequest) -> Complex:
    """A new 2-complex (grid, polygon, toroid, thicken) from its arguments; stored nowhere."""
    made = SHAPES.get(kind)
    if made is None:
        raise ApiProblem(
            422,
            "unknown-operation",
            f"no shape {kind!r} (one of {', '.join(sorted(SHAPES))})",
            field="path.kind",
        )
    try:
        return made(**body.args)
    except (TypeError, ValueError) as error:
        raise ApiProblem(422, "invalid-field", f"{kind}: {error}", field="body.args") from error
