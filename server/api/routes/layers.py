"""Layers: add (with their images), list, reorder, change placement and material, delete."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Form, Response, status

from server.api.deps import (
    ID_PATTERN,
    LayerId,
    ReadableDep,
    SettingsDep,
    StoreDep,
    WritableDep,
    etag,
)
from server.api.edits import add_layer, delete_layer, find_layer, reorder_layers, update_layer
from server.api.errors import READ_ERRORS, WRITE_ERRORS, problems
from server.api.schemas import LayerOrder, LayersPublic, LayerUpdate
from server.api.security import new_document_id
from server.api.uploads import LayerFilesDep, read_layer_files
from server.api.views import commit
from server.scene.model import Layer

router = APIRouter(prefix="/documents/{document_id}/layers", tags=["layers"])
UPLOAD_ERRORS = {**WRITE_ERRORS, **problems(409, 413, 415)}


@router.get("", responses=READ_ERRORS)
def list_layers(record: ReadableDep, response: Response) -> LayersPublic:
    """The document's layers, back to front."""
    response.headers["ETag"] = etag(record.document.version)
    layers = record.document.layers
    return LayersPublic(data=layers, count=len(layers))


@router.post("", status_code=status.HTTP_201_CREATED, responses=UPLOAD_ERRORS)
def create_layer(
    record: WritableDep,
    files: LayerFilesDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
    name: Annotated[str, Form(max_length=200)] = "",
    layer_id: Annotated[str | None, Form(alias="id", pattern=ID_PATTERN)] = None,
) -> Layer:
    """Add a layer on top: multipart with its shape map (``shape``) and other channels, or
    an ``artwork`` (an image with alpha) alone: the server inflates its silhouette into the
    shape map (the ``inflate`` builder's defaults) and keeps the artwork as ``albedo``; with
    ``shape`` too, that shape map is used and the artwork is the ``albedo``."""
    uploads = read_layer_files(files, settings)
    new_id = layer_id or new_document_id()
    keys = {kind: upload.key for kind, upload in uploads.items()}
    document = add_layer(record.document, new_id, name, keys)  # validated before storing
    store.put_uploads(uploads.values())
    stored = commit(store, record, document, response)
    response.headers["Location"] = f"/api/v1/documents/{stored.document.id}/layers/{new_id}"
    return find_layer(stored.document, new_id)


@router.put("/order", responses=WRITE_ERRORS)
def reorder(
    body: LayerOrder, record: WritableDep, store: StoreDep, response: Response
) -> LayersPublic:
    """Put the layers in a new order (every id once, back to front)."""
    stored = commit(store, record, reorder_layers(record.document, body.order), response)
    return LayersPublic(data=stored.document.layers, count=len(stored.document.layers))


@router.get("/{layer_id}", responses=READ_ERRORS)
def read_layer(layer_id: LayerId, record: ReadableDep, response: Response) -> Layer:
    """One layer."""
    response.headers["ETag"] = etag(record.document.version)
    return find_layer(record.document, layer_id)


@router.patch("/{layer_id}", responses=WRITE_ERRORS)
def patch_layer(
    layer_id: LayerId, body: LayerUpdate, record: WritableDep, store: StoreDep, response: Response
) -> Layer:
    """Change a layer's fields (placement, material, … merge field by field)."""
    stored = commit(store, record, update_layer(record.document, layer_id, body), response)
    return find_layer(stored.document, layer_id)


@router.delete("/{layer_id}", status_code=status.HTTP_204_NO_CONTENT, responses=WRITE_ERRORS)
def remove_layer(layer_id: LayerId, record: WritableDep, store: StoreDep) -> Response:
    """Delete a layer."""
    response = Response(status_code=status.HTTP_204_NO_CONTENT)
    commit(store, record, delete_layer(record.document, layer_id), response)
    return response
