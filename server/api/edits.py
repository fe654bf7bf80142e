"""Edits of a document: pure functions ``Document → Document`` that name bad fields.

Each edit builds the new document and validates it as a whole (cross-field rules such
as ``ramp_hi > ramp_lo`` or "dark and light come together" included); a failure is a
422 problem naming the field, and nothing is stored.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from server.api.errors import ApiProblem, invalid
from server.api.schemas import DocumentUpdate, LayerUpdate
from server.scene.model import MAX_LAYERS, Document, Layer, Light


def merged(current: dict[str, Any], patch: BaseModel) -> dict[str, Any]:
    """``current`` (a model dump) with the fields set in ``patch``, merged recursively."""
    out = dict(current)
    for name in patch.model_fields_set:
        value = getattr(patch, name)
        if isinstance(value, BaseModel) and isinstance(out.get(name), dict):
            out[name] = merged(out[name], value)
        elif isinstance(value, BaseModel):
            out[name] = value.model_dump(mode="json")
        else:
            out[name] = value
    return out


def _validated(data: dict[str, Any], prefix: str, strip: int = 0) -> Document:
    try:
        return Document.model_validate(data)
    except ValidationError as error:
        problem = invalid(error, "")
        for item in problem.errors:
            parts = item.field.split(".")
            item.field = ".".join([prefix, *parts[strip:]])
        problem.detail = "; ".join(f"{e.field}: {e.detail}" for e in problem.errors)
        raise problem from error


def update_document(document: Document, update: DocumentUpdate) -> Document:
    """The document with ``update`` applied (visibility is not part of the model)."""
    data = merged(document.model_dump(mode="json"), update.model_copy())
    data.pop("visibility", None)
    return _validated(data, "body")


def _layer_index(document: Document, layer_id: str) -> int:
    for index, layer in enumerate(document.layers):
        if layer.id == layer_id:
            return index
    raise ApiProblem(
        404, "not-found", f"the document has no layer {layer_id!r}", field="path.layer_id"
    )


def find_layer(document: Document, layer_id: str) -> Layer:
    """The layer ``layer_id``, or a 404 problem."""
    return document.layers[_layer_index(document, layer_id)]


def _with_layers(document: Document, layers: list[dict[str, Any]], prefix: str) -> Document:
    data = document.model_dump(mode="json")
    data["layers"] = layers
    # errors read "layers.<i>.material…": drop "layers.<i>" and put the request's name
    return _validated(data, prefix, strip=2)


def add_layer(
    document: Document,
    layer_id: str,
    name: str,
    channels: Mapping[str, str],
    *,
    complex_: Mapping[str, Any] | None = None,
    where: str = "form",
) -> Document:
    """The document with a new layer on top (its geometry ``complex_``, a 2-complex's JSON,
    if given); errors name fields under ``where`` (``form`` or ``body``)."""
    if len(document.layers) >= MAX_LAYERS:
        raise ApiProblem(
            422, "too-many-layers", f"a document has at most {MAX_LAYERS} layers", field="layers"
        )
    if any(layer.id == layer_id for layer in document.layers):
        raise ApiProblem(409, "layer-exists", f"layer {layer_id!r} exists", field=f"{where}.id")
    new: dict[str, Any] = {"id": layer_id, "name": name, "channels": dict(channels)}
    if complex_ is not None:
        new["complex"] = dict(complex_)
    layers = [layer.model_dump(mode="json") for layer in document.layers]
    return _with_layers(document, [*layers, new], where)


def set_complex(
    document: Document, layer_id: str, complex_: Mapping[str, Any], channels: Mapping[str, str]
) -> Document:
    """The document with one layer's 2-complex replaced and the channels rasterised from it
    set (its other fields kept)."""
    index = _layer_index(document, layer_id)
    layers = [layer.model_dump(mode="json") for layer in document.layers]
    layers[index]["complex"] = dict(complex_)
    layers[index]["channels"] = {**layers[index]["channels"], **channels}
    return _with_layers(document, layers, "body")


def update_layer(document: Document, layer_id: str, update: LayerUpdate) -> Document:
    """The document with one layer's fields changed."""
    index = _layer_index(document, layer_id)
    layers = [layer.model_dump(mode="json") for layer in document.layers]
    layers[index] = merged(layers[index], update)
    return _with_layers(document, layers, "body")


def set_channels(document: Document, layer_id: str, channels: Mapping[str, str | None]) -> Document:
    """The document with channels of one layer set (a key) or removed (None)."""
    index = _layer_index(document, layer_id)
    layers = [layer.model_dump(mode="json") for layer in document.layers]
    current = dict(layers[index]["channels"])
    for kind, key in channels.items():
        if key is None:
            current.pop(kind, None)
        else:
            current[kind] = key
    layers[index]["channels"] = current
    if layers[index].get("complex") is not None and ("shape" in channels or "depth" in channels):
        # a shape map or depth of its own replaces what the layer's 2-complex gave
        layers[index]["complex"] = None
    return _with_layers(document, layers, "form")


def delete_layer(document: Document, layer_id: str) -> Document:
    """The document without one layer."""
    index = _layer_index(document, layer_id)
    return document.model_copy(
        update={"layers": [k for i, k in enumerate(document.layers) if i != index]}
    )


def reorder_layers(document: Document, order: list[str]) -> Document:
    """The document with its layers in ``order`` (a permutation of their ids)."""
    by_id = {layer.id: layer for layer in document.layers}
    if sorted(order) != sorted(by_id):
        raise ApiProblem(
            422,
            "invalid-field",
            f"order must list each layer id exactly once: {sorted(by_id)}",
            field="body.order",
        )
    return document.model_copy(update={"layers": [by_id[i] for i in order]})


def set_lights(document: Document, lights: list[Light]) -> Document:
    """The document with its lights replaced."""
    return document.model_copy(update={"lights": list(lights)})
