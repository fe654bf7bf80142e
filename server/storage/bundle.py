"""The ``.mock3d`` file format (DESIGN.md §5): a zip of ``document.json`` and PNG images.

``document.json`` is the :class:`~server.scene.model.Document` as JSON (UTF-8, sorted
keys, indented). Each image is ``images/<sha256>.png``, named by the lowercase hex
SHA-256 of the PNG file's bytes, and the document's image keys are those hashes.
Writing is deterministic (same document and arrays give the same bytes) and export →
import is lossless. Reading trusts nothing: sizes are bounded before anything is
inflated, member paths are checked, and every image is verified against its name.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import struct
import zipfile
import zlib
from collections.abc import Callable, Mapping
from typing import IO, Any

import numpy as np
from pydantic import ValidationError

from server.scene.model import SCHEMA_VERSION, Document
from server.storage.codecs import (
    MAX_PIXELS,
    ImageDecodeError,
    ImageTooLargeError,
    atomic_output,
    decode_png,
    encode_png,
)

DOCUMENT_NAME = "document.json"
MAX_BUNDLE_BYTES = 1 << 30
MAX_DOCUMENT_BYTES = 16 << 20
MAX_MEMBERS = 4096
_IMAGE_MEMBER = re.compile(r"^images/.+\.png$")
_DOS_EPOCH = (1980, 1, 1, 0, 0, 0)
_UNIX = 3
# What zipfile raises on damaged archives (a bad seek is ValueError on BytesIO, OSError on files).
_READ_FAILURES = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    NotImplementedError,
    RuntimeError,
    ValueError,
    OSError,
    struct.error,
)

BundleSource = str | os.PathLike[str] | bytes | bytearray | memoryview | IO[bytes]
BundleTarget = str | os.PathLike[str] | IO[bytes]


class BundleError(ValueError):
    """A ``.mock3d`` bundle that cannot be written or read; the message names the culprit."""


class BundleImageTooLargeError(BundleError):
    """An image of the bundle declares more than ``max_pixels`` pixels (refused from its
    header, before decoding)."""


def write_bundle(
    target: BundleTarget, document: Document, images: Mapping[str, np.ndarray]
) -> Document:
    """Write ``document`` and the images it references as a ``.mock3d`` bundle.

    Parameters
    ----------
    target : path or binary file object
        A path is written atomically (temporary file, fsync, ``os.replace``), so it
        never holds a half-written bundle; a file object is written in place.
    document : Document
        The document; its image keys are looked up in ``images``.
    images : mapping of str to ndarray
        Arrays as accepted by :func:`~server.storage.codecs.encode_png`. Arrays that
        the document does not reference are not written; equal images are stored once.

    Returns
    -------
    Document
        ``document`` re-keyed to the SHA-256 of each PNG: what ``document.json`` holds.

    Raises
    ------
    BundleError
        If an image is missing (the message names the keys) or cannot be encoded.
    """
    missing = sorted(document.image_keys() - images.keys())
    if missing:
        raise BundleError(f"images missing for keys: {', '.join(missing)}")
    blobs: dict[str, bytes] = {}
    mapping: dict[str, str] = {}
    for key in sorted(document.image_keys()):
        try:
            data = encode_png(images[key])
        except ValueError as exc:
            raise BundleError(f"images[{key!r}] cannot be written: {exc}") from exc
        mapping[key] = hashlib.sha256(data).hexdigest()
        blobs[mapping[key]] = data
    stored = document.rekeyed(mapping)
    text = json.dumps(stored.model_dump(mode="json"), sort_keys=True, indent=2, ensure_ascii=False)
    payload = (text + "\n").encode("utf-8")
    if isinstance(target, str | os.PathLike):
        with atomic_output(target) as handle:
            _write_zip(handle, payload, blobs)
    else:
        _write_zip(target, payload, blobs)
    return stored


def read_bundle(
    source: BundleSource,
    *,
    max_pixels: int = MAX_PIXELS,
    max_total_bytes: int = MAX_BUNDLE_BYTES,
    before_decode: Callable[[bytes], None] | None = None,
) -> tuple[Document, dict[str, np.ndarray]]:
    """Read and validate a ``.mock3d`` bundle.

    Parameters
    ----------
    source : path, bytes or binary file object
        The bundle.
    max_pixels : int, optional
        Largest ``rows * cols`` of any one image, checked before it is decoded.
    max_total_bytes : int, optional
        Largest sum of the members' uncompressed sizes, checked before any is read.
    before_decode : callable, optional
        Called with each image's PNG bytes before it is decoded (the web service admits
        the decode against its memory budget there; what it raises propagates).

    Returns
    -------
    document : Document
        The validated document; its image keys are SHA-256 hex digests.
    images : dict of str to ndarray
        One array per key the document references, as
        :func:`~server.storage.codecs.decode_png` returns it.

    Raises
    ------
    BundleError
        If the source is not a zip, a member path is absolute or contains ``..``,
        the bundle is too large, ``document.json`` is missing, not JSON, of an
        unsupported ``schema_version`` or not a valid document (the message gives
        the field path), or an image is missing, corrupt (its bytes do not hash to
        its name) or cannot be decoded.
    ValueError
        If ``max_pixels`` or ``max_total_bytes`` is not a positive integer.
    """
    for name, limit in (("max_pixels", max_pixels), ("max_total_bytes", max_total_bytes)):
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise ValueError(f"{name}: must be a positive integer, got {limit!r}")
    limits = (max_pixels, max_total_bytes, before_decode)
    if isinstance(source, bytes | bytearray | memoryview):
        return _read_zip(io.BytesIO(bytes(source)), *limits)
    if isinstance(source, str | os.PathLike):
        with open(source, "rb") as handle:
            return _read_zip(handle, *limits)
    return _read_zip(source, *limits)


def _read_zip(
    handle: IO[bytes],
    max_pixels: int,
    max_total_bytes: int,
    before_decode: Callable[[bytes], None] | None,
) -> tuple[Document, dict[str, np.ndarray]]:
    try:
        archive = zipfile.ZipFile(handle)
    except _READ_FAILURES as exc:
        raise BundleError("not a .mock3d bundle (not a zip file)") from exc
    with archive:
        members = _check_members(archive, max_total_bytes)
        document = _read_document(archive, members)
        missing = sorted(k for k in document.image_keys() if f"images/{k}.png" not in members)
        if missing:
            raise BundleError(f"bundle lacks images for keys: {', '.join(missing)}")
        images = _read_images(archive, members, document.image_keys(), max_pixels, before_decode)
    return document, images


def _write_zip(handle: IO[bytes], document_json: bytes, blobs: Mapping[str, bytes]) -> None:
    with zipfile.ZipFile(handle, "w") as archive:
        _add_member(archive, DOCUMENT_NAME, document_json, zipfile.ZIP_DEFLATED)
        for digest in sorted(blobs):
            # PNG data is already deflated; storing it avoids a second, useless pass.
            _add_member(archive, f"images/{digest}.png", blobs[digest], zipfile.ZIP_STORED)


def _add_member(archive: zipfile.ZipFile, name: str, data: bytes, compression: int) -> None:
    # A fixed timestamp, mode and host system make the bytes depend on the content only.
    info = zipfile.ZipInfo(name, date_time=_DOS_EPOCH)
    info.compress_type = compression
    info.create_system = _UNIX
    info.external_attr = 0o644 << 16
    archive.writestr(info, data)


def _check_members(archive: zipfile.ZipFile, max_total_bytes: int) -> dict[str, zipfile.ZipInfo]:
    """Index the members by name after refusing unsafe names and oversized bundles."""
    infos = archive.infolist()
    if len(infos) > MAX_MEMBERS:
        raise BundleError(f"bundle has {len(infos)} members; the limit is {MAX_MEMBERS}")
    members: dict[str, zipfile.ZipInfo] = {}
    for info in infos:
        name = info.filename
        parts = re.split(r"[/\\]", name)
        if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name) or ".." in parts:
            raise BundleError(f"bundle member {name!r} has an unsafe path (absolute or '..')")
        if name in members:
            raise BundleError(f"bundle member {name!r} appears twice")
        members[name] = info
    total = sum(info.file_size for info in infos)
    if total > max_total_bytes:
        raise BundleError(f"bundle inflates to {total} bytes; the limit is {max_total_bytes} bytes")
    return members


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    try:
        with archive.open(info) as handle:
            data = handle.read(info.file_size + 1)
    except _READ_FAILURES as exc:
        raise BundleError(f"bundle member {info.filename!r} cannot be read: {exc}") from exc
    if len(data) != info.file_size:
        raise BundleError(f"bundle member {info.filename!r} does not match its declared size")
    return data


def _read_document(archive: zipfile.ZipFile, members: Mapping[str, zipfile.ZipInfo]) -> Document:
    info = members.get(DOCUMENT_NAME)
    if info is None:
        raise BundleError(f"not a .mock3d bundle (no {DOCUMENT_NAME})")
    if info.file_size > MAX_DOCUMENT_BYTES:
        raise BundleError(
            f"{DOCUMENT_NAME} is {info.file_size} bytes; the limit is {MAX_DOCUMENT_BYTES}"
        )
    value = _parse_json(_read_member(archive, info))
    if not isinstance(value, dict):
        raise BundleError(f"{DOCUMENT_NAME} must hold a JSON object, not {type(value).__name__}")
    if "schema_version" not in value:
        raise BundleError(f"{DOCUMENT_NAME} has no schema_version")
    version = value["schema_version"]
    if type(version) is not int or version != SCHEMA_VERSION:
        raise BundleError(
            f"unsupported schema_version {version!r}; this version reads {SCHEMA_VERSION}"
        )
    try:
        return Document.model_validate(value)
    except ValidationError as exc:
        details = "; ".join(
            f"{'.'.join(str(part) for part in error['loc']) or '(document)'}: {error['msg']}"
            for error in exc.errors(include_url=False)
        )
        raise BundleError(f"{DOCUMENT_NAME} is not a valid document: {details}") from exc


def _parse_json(raw: bytes) -> Any:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BundleError(f"{DOCUMENT_NAME} is not UTF-8 (byte {exc.start})") from exc
    try:
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise BundleError(
            f"{DOCUMENT_NAME} is not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from exc
    except (ValueError, RecursionError) as exc:
        raise BundleError(f"{DOCUMENT_NAME} is not valid JSON: {exc}") from exc


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [key for key, _ in pairs]
    repeated = sorted({key for key in keys if keys.count(key) > 1})
    if repeated:
        raise ValueError(f"repeated keys {', '.join(map(repr, repeated))}")
    return dict(pairs)


def _read_images(
    archive: zipfile.ZipFile,
    members: Mapping[str, zipfile.ZipInfo],
    keys: set[str],
    max_pixels: int,
    before_decode: Callable[[bytes], None] | None,
) -> dict[str, np.ndarray]:
    """Verify every image member against its name; decode the referenced ones."""
    names = {f"images/{key}.png" for key in keys}
    names.update(name for name in members if _IMAGE_MEMBER.match(name))
    images: dict[str, np.ndarray] = {}
    for name in sorted(names):
        data = _read_member(archive, members[name])
        digest = hashlib.sha256(data).hexdigest()
        key = name[len("images/") : -len(".png")]
        if digest != key:
            raise BundleError(f"image {name!r} is corrupt or misnamed: its bytes hash to {digest}")
        if key not in keys:
            continue
        if before_decode is not None:
            before_decode(data)
        try:
            images[key] = decode_png(data, max_pixels=max_pixels)
        except ImageTooLargeError as exc:
            raise BundleImageTooLargeError(f"image {name!r} cannot be decoded: {exc}") from exc
        except ImageDecodeError as exc:
            raise BundleError(f"image {name!r} cannot be decoded: {exc}") from exc
    return images
