"""Export (a ``.mock3d`` bundle, a self-contained HTML file) and import (a bundle, or a
layered PSD or OpenRaster file: one layer per visible pixel layer, each inflated)."""

from __future__ import annotations

import io
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, Depends, File, Form, Response, UploadFile, status

from server.api.admission import hold
from server.api.deps import ReadableDep, RendererDep, SettingsDep, StoreDep, check_api_key
from server.api.errors import READ_ERRORS, ApiProblem, body, problems
from server.api.pages import export_html
from server.api.routes.documents import issue, optional_owner
from server.api.routes.renders import render_size
from server.api.schemas import ImportResult
from server.api.security import new_document_id
from server.api.settings import Settings
from server.api.uploads import read_file
from server.scene.artwork import ArtworkError, layered_document
from server.scene.model import Canvas, Document
from server.storage.base import Visibility
from server.storage.bundle import (
    BundleError,
    BundleImageTooLargeError,
    read_bundle,
    write_bundle,
)
from server.storage.codecs import decode_bytes
from server.storage.layered import (
    LayeredFileError,
    LayeredTooLargeError,
    read_layered,
    sniff_layered,
)

router = APIRouter(prefix="/documents", tags=["transfer"])
BUNDLE = body("application/zip", "the .mock3d bundle")
HTML = body("text/html", "one HTML file that makes no network request")


def _attachment(name: str, suffix: str) -> dict[str, str]:
    safe = "".join(c for c in name if c.isalnum() or c in "-_") or "document"
    return {"Content-Disposition": f'attachment; filename="{safe}{suffix}"'}


@router.get(
    "/{document_id}/export.mock3d", response_class=Response, responses={**BUNDLE, **READ_ERRORS}
)
def export_bundle(record: ReadableDep, store: StoreDep) -> Response:
    """The document as a ``.mock3d`` bundle (import it here or open it with the CLI)."""
    document = record.document
    buffer = io.BytesIO()
    write_bundle(buffer, document, store.images(document))
    headers = _attachment(document.id, ".mock3d")
    return Response(buffer.getvalue(), media_type="application/zip", headers=headers)


@router.get(
    "/{document_id}/export.html",
    response_class=Response,
    responses={**HTML, **READ_ERRORS, **problems(503)},
)
def export_page(
    record: ReadableDep, store: StoreDep, renderer: RendererDep, settings: SettingsDep
) -> Response:
    """The document as one offline HTML file: the viewer relighting it (its modules, shaders
    and images inline), the server's render where WebGL2 is missing; no network request."""
    document = record.document
    images = store.images(document)
    size = render_size(document, None, settings.max_render_px)
    png = renderer.render_png(
        (document.id, document.version, size, None), document, images, None, size
    )
    page = export_html(document, png, {key: store.image_bytes(key) for key in images})
    return Response(page, media_type="text/html", headers=_attachment(document.id, ".html"))


@router.post(
    "/import",
    status_code=status.HTTP_201_CREATED,
    dependencies=[Depends(check_api_key)],
    responses=problems(401, 403, 413, 422),
)
def import_bundle(
    file: Annotated[
        UploadFile,
        File(description="a .mock3d bundle, a PSD or an OpenRaster (.ora) file (sniffed)"),
    ],
    store: StoreDep,
    settings: SettingsDep,
    response: Response,
    token: Annotated[str | None, Depends(optional_owner)],
    visibility: Annotated[Visibility, Form(description="of the new document")] = "unlisted",
) -> ImportResult:
    """Create a document from a ``.mock3d`` bundle, or from a PSD or OpenRaster file: one
    layer per visible pixel layer, back to front, placed at its offset, its shape map
    inflated, its pixels the ``albedo``; the canvas is the file's (a new id; a new token
    unless sent). The format is sniffed from the bytes."""
    data = read_file(file, "form.file", settings.max_import_bytes)
    if sniff_layered(data) is not None:
        document, images = _layered(data, settings, Path(file.filename or "").stem)
    else:
        try:
            document, images = read_bundle(
                data, max_pixels=settings.max_pixels, before_decode=_admit_decode(settings)
            )
        except BundleImageTooLargeError as error:
            raise ApiProblem(413, "too-many-pixels", str(error), field="form.file") from error
        except BundleError as error:
            raise ApiProblem(422, "invalid-bundle", str(error), field="form.file") from error
    mapping = store.put_images(images)
    fresh = document.rekeyed(mapping).model_copy(update={"id": new_document_id()})
    created = issue(store, fresh, visibility, token, response)
    return ImportResult(**created.model_dump())


def _admit_decode(settings: Settings) -> Callable[[bytes], None]:
    """Hold each bundle image's decode against the memory budget (admission.hold)."""

    def admit(png: bytes) -> None:
        estimate = decode_bytes(png, max_pixels=settings.max_pixels)
        hold(estimate, "decoding an image of form.file")

    return admit


def _layered(data: bytes, settings: Settings, title: str) -> tuple[Document, dict[str, np.ndarray]]:
    """A PSD or OpenRaster file as a document; each layer within the build limit."""
    try:
        layered = read_layered(
            data,
            max_pixels=settings.max_pixels,
            max_layer_pixels=min(settings.max_pixels, settings.max_build_pixels),
            max_total_pixels=settings.max_pixels,
        )
        canvas = Canvas(width=layered.width, height=layered.height)
        return layered_document(new_document_id(), canvas, layered.layers, title=title)
    except LayeredTooLargeError as error:
        raise ApiProblem(413, "too-many-pixels", str(error), field="form.file") from error
    except LayeredFileError as error:
        raise ApiProblem(422, "invalid-layered-file", str(error), field="form.file") from error
    except ArtworkError as error:
        raise ApiProblem(422, "unbuildable", str(error), field="form.file") from error
