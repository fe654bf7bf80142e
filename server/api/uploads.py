"""Uploaded files: read within the size limit, decoded by storage, errors named by field."""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, File, Request, UploadFile

from server.api.admission import hold
from server.api.errors import ApiProblem
from server.api.settings import Settings
from server.scene.artwork import ARTWORK_CHANNEL, inflated_shape
from server.scene.builders.base import BuildError
from server.scene.model import CHANNEL_KINDS
from server.storage.codecs import (
    ImageDecodeError,
    ImageTooLargeError,
    UnsupportedFormatError,
    decode_bytes,
    encode_png,
)
from server.storage.images import (
    ChannelMismatchError,
    Upload,
    UploadTooLargeError,
    check_channel,
    check_channel_size,
    ingest_image,
)

_FORMATS = "PNG, JPEG or WebP (8- or 16-bit PNG)"
#: bytes a shape-map build holds per input pixel (measured: inflation about 180; the
#: builders work on float64 RGBA copies and fields)
BUILD_PX_BYTES = 256
ARTWORK_FIELD = "artwork"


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
    hold(decode_bytes(data, max_pixels=settings.max_pixels), f"decoding {field}")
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


def _check_fields(names: Iterable[str], allowed: Collection[str]) -> None:
    """422 naming the first form field that is not in ``allowed``."""
    unknown = sorted(set(names) - set(allowed))
    if unknown:
        raise ApiProblem(
            422,
            "unknown-channel",
            f"unknown channel kind(s) {', '.join(map(repr, unknown))}; "
            f"the kinds are {', '.join(CHANNEL_KINDS)}",
            field=f"form.{unknown[0]}",
        )


async def _channel_fields(request: Request) -> None:
    """422 naming any form field that is not a channel kind (or ``name``/``id``)."""
    _check_fields((await request.form()).keys(), {*CHANNEL_KINDS, "name", "id"})


async def _layer_fields(request: Request) -> None:
    """As :func:`_channel_fields`, ``artwork`` allowed too (a new layer's)."""
    _check_fields((await request.form()).keys(), {*CHANNEL_KINDS, "name", "id", ARTWORK_FIELD})


def _files(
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


def channel_files(
    _: Annotated[None, Depends(_channel_fields)],
    files: Annotated[dict[str, UploadFile], Depends(_files)],
) -> dict[str, UploadFile]:
    """The channel files of a multipart request, by kind (nothing else allowed)."""
    return files


@dataclass(frozen=True)
class LayerFiles:
    """A new layer's files: its channels by kind, and an artwork (or None)."""

    channels: dict[str, UploadFile]
    artwork: UploadFile | None


def layer_files(
    _: Annotated[None, Depends(_layer_fields)],
    files: Annotated[dict[str, UploadFile], Depends(_files)],
    artwork: Annotated[
        UploadFile | None,
        File(
            description="an image with alpha: without shape, the shape map is inflated from "
            "its silhouette; in any case it is the layer's albedo"
        ),
    ] = None,
) -> LayerFiles:
    """A new layer's files."""
    return LayerFiles(files, artwork)


def read_layer_files(files: LayerFiles, settings: Settings) -> dict[str, Upload]:
    """Decode a new layer's uploads; an artwork becomes its ``albedo`` and, without a
    ``shape``, its shape map by inflation (server/scene/artwork.py)."""
    if "shape" not in files.channels and files.artwork is None:
        raise ApiProblem(
            422,
            "missing-shape",
            "a new layer needs a shape map or an artwork",
            field="form.shape",
        )
    if files.artwork is None:
        return read_channels(files.channels, settings, {})
    colours = sorted({"albedo", "dark", "light"} & files.channels.keys())
    if colours:
        raise ApiProblem(
            422,
            "artwork-conflict",
            f"the artwork is the layer's {ARTWORK_CHANNEL}: send it or {', '.join(colours)}, "
            "not both",
            field="form.artwork",
        )
    artwork = read_image(files.artwork, "form.artwork", settings)
    uploads = read_channels(files.channels, settings, {}) if files.channels else {}
    if "shape" not in uploads:
        uploads["shape"] = _inflated(artwork, settings)
        for kind, upload in uploads.items():
            _check(kind, upload, uploads["shape"].size, f"form.{kind}")
    _check(ARTWORK_CHANNEL, artwork, uploads["shape"].size, "form.artwork")
    return {**uploads, ARTWORK_CHANNEL: artwork}


def hold_build(pixels: int, what: str) -> None:
    """Hold the memory a build from ``pixels`` input pixels takes, for the request."""
    hold(pixels * BUILD_PX_BYTES, what)


def _inflated(artwork: Upload, settings: Settings) -> Upload:
    rows, cols = artwork.size
    if rows * cols > settings.max_build_pixels:
        raise ApiProblem(
            413,
            "too-many-pixels",
            f"the artwork has {rows * cols} pixels; inflating takes at most "
            f"{settings.max_build_pixels} (send a shape map with it, or a smaller artwork)",
            field="form.artwork",
        )
    hold_build(rows * cols, "inflating form.artwork")
    try:
        shape = inflated_shape(artwork.array)
    except BuildError as error:
        detail = f"cannot inflate the artwork: {str(error).removeprefix('images[0]: ')}"
        raise ApiProblem(422, "unbuildable", detail, field="form.artwork") from error
    return Upload(shape, encode_png(shape))


ChannelFilesDep = Annotated[dict[str, UploadFile], Depends(channel_files)]
LayerFilesDep = Annotated[LayerFiles, Depends(layer_files)]
