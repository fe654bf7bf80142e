"""Channels: a layer's images, uploaded as multipart and downloaded as PNG."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Response

from server.api.deps import LayerId, ReadableDep, SettingsDep, StoreDep, WritableDep
from server.api.edits import find_layer, set_channels
from server.api.errors import READ_ERRORS, WRITE_ERRORS, ApiProblem, body, problems
from server.api.uploads import ChannelFilesDep, read_channels
from server.api.views import commit
from server.scene.model import ChannelKind, Layer
from server.storage.store import DocumentStore

router = APIRouter(prefix="/documents/{document_id}/layers/{layer_id}/channels", tags=["channels"])
Kind = Annotated[ChannelKind, Path(description="the channel kind")]
PNG = body("image/png", "the channel's image as PNG")


def _sizes(store: DocumentStore, layer: Layer) -> dict[str, tuple[int, int]]:
    sizes: dict[str, tuple[int, int]] = {}
    for kind, key in layer.channels.items():
        rows, cols = store.image(key).shape[:2]
        sizes[kind] = (int(rows), int(cols))
    return sizes


@router.post("", responses={**WRITE_ERRORS, **problems(413, 415)})
def upload_channels(
    layer_id: LayerId,
    record: WritableDep,
    files: ChannelFilesDep,
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
) -> Layer:
    """Set channels: multipart, one file per kind (``dark`` and ``light`` come together)."""
    layer = find_layer(record.document, layer_id)
    if not files:
        raise ApiProblem(422, "no-channels", "send at least one channel file", field="form")
    uploads = read_channels(files, settings, _sizes(store, layer))
    keys = {kind: upload.key for kind, upload in uploads.items()}
    document = set_channels(record.document, layer_id, keys)  # validated before storing
    store.put_uploads(uploads.values())
    return find_layer(commit(store, record, document, response).document, layer_id)


@router.get("/{kind}", response_class=Response, responses={**PNG, **READ_ERRORS})
def download_channel(
    layer_id: LayerId, kind: Kind, record: ReadableDep, store: StoreDep
) -> Response:
    """A channel's image (PNG; 16-bit shape maps stay 16-bit)."""
    key = find_layer(record.document, layer_id).channels.get(kind)
    if key is None:
        raise ApiProblem(
            404, "not-found", f"layer {layer_id!r} has no {kind} channel", field="path.kind"
        )
    headers = {"ETag": f'"{key}"', "Cache-Control": "private, max-age=31536000, immutable"}
    return Response(store.image_bytes(key), media_type="image/png", headers=headers)


@router.delete("/{kind}", responses=WRITE_ERRORS)
def delete_channel(
    layer_id: LayerId, kind: Kind, record: WritableDep, store: StoreDep, response: Response
) -> Layer:
    """Remove a channel (not the shape map; ``dark`` and ``light`` go together)."""
    if kind == "shape":
        raise ApiProblem(422, "shape-required", "a layer keeps its shape map", field="path.kind")
    removed = ("dark", "light") if kind in ("dark", "light") else (kind,)
    document = set_channels(record.document, layer_id, dict.fromkeys(removed))
    return find_layer(commit(store, record, document, response).document, layer_id)
