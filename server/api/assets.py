"""The browser's files: the viewer's static files, the npm modules it imports, its import
map, and every program's shaders assembled for WebGL2.

Files come from `server.webroot.assets_root` (``web/`` and ``node_modules/`` of a checkout,
or their copies in an installed wheel). Each answer is an `Asset`: bytes, media type and a
strong ETag (a content hash), so that routes only compare it with ``If-None-Match``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from server.render.frame import PROGRAMS
from server.render.record import program_entry
from server.render.shaders import SHADER_ROOT, read_sources
from server.webroot import (
    WEB_EXCLUDED,
    VendorError,
    assets_root,
    runtime_packages,
    vendor_files,
)

__all__ = [
    "CONTENT_TYPES",
    "Asset",
    "import_map",
    "not_modified",
    "shader_asset",
    "shader_programs",
    "static_asset",
    "vendor_asset",
]

JAVASCRIPT = "text/javascript; charset=utf-8"
#: what /static serves, by suffix; any other file is not there (404)
CONTENT_TYPES = {
    ".js": JAVASCRIPT,
    ".mjs": JAVASCRIPT,
    ".json": "application/json",
    ".css": "text/css; charset=utf-8",
    ".html": "text/html; charset=utf-8",
    ".png": "image/png",
    ".svg": "image/svg+xml",
}
#: folders of web/ that /static leaves out: the viewer gets its GLSL assembled from
#: /api/v1/shaders, and the JS tests are not part of the app (nor of the wheel)
STATIC_EXCLUDED = frozenset({"shaders", *WEB_EXCLUDED})


@dataclass(frozen=True)
class Asset:
    """A file as served: its bytes, media type and strong ETag (quoted, a content hash)."""

    body: bytes
    media_type: str
    etag: str


def _etag(body: bytes) -> str:
    return f'"{hashlib.sha256(body).hexdigest()[:32]}"'


def not_modified(if_none_match: str | None, etag: str) -> bool:
    """Whether ``If-None-Match`` names ``etag`` (weak comparison, RFC 9110 §13.1.2)."""
    if if_none_match is None:
        return False
    tags = {tag.strip().removeprefix("W/") for tag in if_none_match.split(",")}
    return "*" in tags or etag in tags


def _parts(path: str) -> list[str] | None:
    """The segments of a request path, or None where one is empty, hidden, ``..`` or odd."""
    parts = path.split("/")
    if any(not part or part.startswith(".") or "\\" in part or "\0" in part for part in parts):
        return None
    return parts


@functools.lru_cache(maxsize=256)
def _read(file: Path, mtime_ns: int, size: int, media_type: str) -> Asset:
    """``file`` as an `Asset`; cached by its modification time and size."""
    body = file.read_bytes()
    return Asset(body, media_type, _etag(body))


def _asset(base: Path, parts: list[str]) -> Asset | None:
    """The regular file ``base/parts`` if its type is served and it lies inside ``base``."""
    media_type = CONTENT_TYPES.get(Path(parts[-1]).suffix)
    if media_type is None:
        return None
    try:
        inside = base.resolve(strict=True)
        file = inside.joinpath(*parts).resolve(strict=True)
        status = file.stat()
    except (OSError, ValueError):
        return None
    if not file.is_relative_to(inside) or not stat.S_ISREG(status.st_mode):
        return None  # a link out of the folder, or a folder (there are no listings)
    try:
        return _read(file, status.st_mtime_ns, status.st_size, media_type)
    except OSError:
        return None


def static_asset(path: str) -> Asset | None:
    """The viewer's file ``web/<path>``; None where there is none to serve (missing, a
    folder, hidden, outside ``web/``, in `STATIC_EXCLUDED`, or of a type not served)."""
    parts = _parts(path)
    if parts is None or parts[0] in STATIC_EXCLUDED:
        return None
    return _asset(assets_root() / "web", parts)


def vendor_asset(path: str) -> Asset | None:
    """``<package>/<file>`` of an npm package the viewer imports at run time (``package.json``
    dependencies and theirs), if `server.webroot.vendor_files` lists the file; else None."""
    parts = _parts(path)
    if parts is None:
        return None
    split = 2 if parts[0].startswith("@") else 1  # a scoped package: @scope/name
    name, relative = "/".join(parts[:split]), "/".join(parts[split:])
    try:
        folder = runtime_packages(assets_root()).get(name)
        if folder is None or relative not in vendor_files(folder):
            return None
    except VendorError:
        return None  # node_modules is not installed: nothing to serve
    return _asset(folder, parts[split:])


def import_map() -> dict[str, Any]:
    """The viewer's import map (``web/importmap.json``): bare names to ``/static/vendor`` URLs,
    for pages to inline as ``<script type="importmap">``."""
    result: dict[str, Any] = json.loads(
        (assets_root() / "web" / "importmap.json").read_text(encoding="utf-8")
    )
    return result


def _shader_digest() -> str:
    """A hash of every shader file and the registry: what the assembled programs depend on."""
    digest = hashlib.sha256((SHADER_ROOT / "programs.json").read_bytes())
    for name, text in sorted(read_sources(SHADER_ROOT).items()):
        digest.update(f"\0{name}\0{text}".encode())
    return digest.hexdigest()


@functools.lru_cache(maxsize=2)
def _assembled(digest: str) -> Asset:
    # assembling every program takes about half a second: once per state of the files
    programs = {name: program_entry(name) for name in PROGRAMS}
    body = json.dumps({"programs": programs}, separators=(",", ":")).encode()
    return Asset(body, "application/json", _etag(body))


def shader_asset() -> Asset:
    """`shader_programs` as JSON bytes with a strong ETag (a hash of those bytes); assembled
    again only when a shader file or ``programs.json`` changes."""
    return _assembled(_shader_digest())


def shader_programs() -> dict[str, Any]:
    """``{"programs": {name: {"vertex", "fragment", "files", "uniforms", "vertices"}}}``:
    every program of `server.render.frame.PROGRAMS` assembled for ``webgl2``, as recorded
    plans carry them (`server.render.record.program_entry`); a fresh copy (the HTML export
    inlines it)."""
    result: dict[str, Any] = json.loads(shader_asset().body)
    return result
