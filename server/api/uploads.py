"""Uploaded files: read within the size limit, decoded by storage, errors named by field."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated

from fastapi import Depends, File, Request, UploadFile

from server.api.errors import ApiProblem
from server.api.settings import Settings
from server.scene.model import CHANNEL_KINDS
from server.storage.codecs import ImageDecodeError, ImageTooLargeError, UnsupportedFormatError
from server.storage.images import (
    ChannelMismatchError,
    Upload,
    UploadTooLargeError,
    check_channel,
    check_channel_size,
    ingest_image,
)

_FORMATS = "PNG, JPEG or WebP (8- or 16-bit PNG)"


def read_file(file: UploadFile, field: str, limit: int) -> bytes:
    """The file's bytes; 413 naming ``field`` beyond ``limit``."""
    data = file.file.read(limit + 1)
    if len(data) > limit:
        raise ApiProblem(
            413, "upload-too-large", f"{field} is larger than {limit} bytes", field=field
        )
    return data


def read_image(file: UploadFile, field: str, settings: Settings) -> Upload:
    """Decode one uploaded image, mapping each storage error to its status."""
    data = read_file(file, field, settings.max_upload_bytes)
    try:
        return ingest_image(
            data, max_bytes=settings.max_upload_bytes, max_pixels=settings.max_pixels
        )
    except UploadTooLargeError as error:
        raise ApiProblem(413, "upload-too-large", str(error), field=field) from error
    except ImageTooLargeError as error:
        raise ApiProblem(413, "too-many-pixels", str(error), field=field) from error
    except UnsupportedFormatError as error:
        raise ApiProblem(415, "unsupported-format", f"{error} ({_FORMATS})", field=field) from error
    except ImageDecodeError as error:
        raise ApiProblem(422, "undecodable-image", str(error), field=field) from error


def read_channels(
    files: Mapping[str, UploadFile],
    settings: Settings,
    existing: Mapping[str, tuple[int, int]],
) -> dict[str, Upload]:
    """Decode channel uploads and check them against the layer's shape map.

    ``existing`` holds the ``(rows, cols)`` of the layer's current channels: a new shape
    map must fit the channels it keeps, a new channel the shape map it gets.
    """
    uploads = {kind: read_image(file, f"form.{kind}", settings) for kind, file in files.items()}
    shape = uploads["shape"].size if "shape" in uploads else existing.get("shape")
    for kind, upload in uploads.items():
        _check(kind, upload, None if kind == "shape" else shape, f"form.{kind}")
    if "shape" in uploads:
        for kind, size in existing.items():
            if kind not in uploads and kind != "shape":
                _check_size(kind, size, uploads["shape"].size)
    return uploads


def _check(kind: str, upload: Upload, shape: tuple[int, int] | None, field: str) -> None:
    try:
        check_channel(kind, upload.array, shape)
    except ChannelMismatchError as error:
        raise ApiProblem(422, "channel-mismatch", str(error), field=field) from error


def _check_size(kind: str, size: tuple[int, int], shape: tuple[int, int]) -> None:
    try:
        check_channel_size(kind, size, shape)
    except ChannelMismatchError as error:
        raise ApiProblem(422, "channel-mismatch", str(error), field="form.shape") from error


async def _known_fields(request: Request) -> None:
    """422 naming any form field that is not a channel kind (or ``name``/``id``)."""
    form = await request.form()
    unknown = sorted(set(form.keys()) - {*CHANNEL_KINDS, "name", "id"})
    if unknown:
        raise ApiProblem(
            422,
            "unknown-channel",
            f"unknown channel kind(s) {', '.join(map(repr, unknown))}; "
            f"the kinds are {', '.join(CHANNEL_KINDS)}",
            field=f"form.{unknown[0]}",
        )


def channel_files(
    _: Annotated[None, Depends(_known_fields)],
    shape: Annotated[UploadFile | None, File(description="RGBA shape map")] = None,
    dark: Annotated[UploadFile | None, File(description="painting in shadow")] = None,
    light: Annotated[UploadFile | None, File(description="painting in light")] = None,
    albedo: Annotated[UploadFile | None, File(description="one painting")] = None,
    specular: Annotated[UploadFile | None, File(description="specular mask")] = None,
    transparency: Annotated[UploadFile | None, File(description="RGB opacity masks")] = None,
    depth: Annotated[UploadFile | None, File(description="depth Z (first channel)")] = None,
) -> dict[str, UploadFile]:
    """The channel files of a multipart request, by kind."""
    files = {
        "shape": shape,
        "dark": dark,
        "light": light,
        "albedo": albedo,
        "specular": specular,
        "transparency": transparency,
        "depth": depth,
    }
    return {kind: file for kind, file in files.items() if file is not None}


ChannelFilesDep = Annotated[dict[str, UploadFile], Depends(channel_files)]
