"""Where the browser's files are: ``web/`` and the npm packages the viewer imports.

In a checkout they are ``web/`` and ``node_modules/`` beside ``server/``. An installed wheel
carries copies in the same layout under ``server/_web/`` (``web/`` without ``web/tests``;
``node_modules/`` with only the runtime packages' ES modules, ``package.json`` and licences),
put there by the wheel's build step, ``tools/wheel_web.py``. Every reader starts from
`assets_root`, so a checkout and an installed package behave alike.

Standard library only: the build step loads this file before any dependency is installed.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "ESM_SUFFIXES",
    "WEB_EXCLUDED",
    "VendorError",
    "assets_root",
    "esm_entry",
    "runtime_packages",
    "vendor_files",
]

PACKAGE = Path(__file__).resolve().parent
INSTALLED = PACKAGE / "_web"
WEB_EXCLUDED = ("tests",)  # folders of web/ that neither the wheel nor /static carries
ESM_SUFFIXES = (".js", ".mjs")
#: export conditions a browser loading ES modules matches (Node's resolution, in key order)
CONDITIONS = frozenset({"browser", "import", "module", "default"})


class VendorError(LookupError):
    """An npm package the viewer needs is not installed, or names no ES module entry."""


def assets_root() -> Path:
    """The folder holding ``web/`` and ``node_modules/``: the wheel's copy, else the checkout."""
    return INSTALLED if (INSTALLED / "web").is_dir() else PACKAGE.parent


def _manifest(folder: Path) -> dict[str, Any]:
    path = folder / "package.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as error:
        raise VendorError(f"{path} is missing (run `npm ci` in the checkout)") from error
    if not isinstance(data, dict):
        raise VendorError(f"{path}: expected a JSON object")
    return data


def _dependencies(manifest: Mapping[str, Any]) -> list[str]:
    dependencies = manifest.get("dependencies") or {}
    return sorted(dependencies) if isinstance(dependencies, dict) else []


@functools.cache
def runtime_packages(root: Path) -> dict[str, Path]:
    """The npm packages the viewer imports: ``dependencies`` of ``root/package.json`` and,
    recursively, theirs; by name, each package's folder under ``root/node_modules``.

    Raises
    ------
    VendorError
        A package is not installed there (``npm ci`` has not run).
    """
    found: dict[str, Path] = {}
    pending = _dependencies(_manifest(root))
    while pending:
        name = pending.pop()
        if name in found:
            continue
        folder = root / "node_modules" / name
        found[name] = folder
        pending.extend(_dependencies(_manifest(folder)))
    return dict(sorted(found.items()))


def _conditional(target: Any) -> str | None:
    """The path an ``exports`` target resolves to under `CONDITIONS` (Node's algorithm)."""
    if isinstance(target, str):
        return target
    if isinstance(target, list):
        return next((p for p in map(_conditional, target) if p is not None), None)
    if isinstance(target, dict):
        for key, value in target.items():
            if key in CONDITIONS and (path := _conditional(value)) is not None:
                return path
    return None


def esm_entry(folder: Path) -> str:
    """A package's ES module entry for browsers, relative to its folder (``"lib/index.js"``):
    ``exports["."]`` under the browser / import / default conditions, else ``module``, else
    ``main`` of a ``"type": "module"`` package.

    Raises
    ------
    VendorError
        The package names no ES module file.
    """
    manifest = _manifest(folder)
    exports = manifest.get("exports")
    if isinstance(exports, dict) and any(key.startswith(".") for key in exports):
        exports = exports.get(".")
    entry = _conditional(exports) if exports is not None else None
    if entry is None and isinstance(manifest.get("module"), str):
        entry = manifest["module"]
    if entry is None and manifest.get("type") == "module" and isinstance(manifest.get("main"), str):
        entry = manifest["main"]
    if entry is None or not entry.endswith(ESM_SUFFIXES):
        raise VendorError(f"{folder / 'package.json'} names no ES module entry")
    return Path(entry).as_posix().removeprefix("./")


@functools.cache
def vendor_files(folder: Path) -> tuple[str, ...]:
    """What of an npm package the wheel carries and ``/static/vendor`` may serve, as POSIX
    paths relative to ``folder``: every ES module file (``.js``, ``.mjs``) in the folder of
    its entry and below (not in a nested ``node_modules``), its ``package.json`` and its
    licence files."""
    base = folder / Path(esm_entry(folder)).parent
    modules = sorted(
        path.relative_to(folder).as_posix()
        for path in base.rglob("*")
        if path.suffix in ESM_SUFFIXES
        and path.is_file()
        and "node_modules" not in path.relative_to(folder).parts
    )
    notices = [p.name for p in sorted(folder.iterdir()) if p.name.upper().startswith("LICEN")]
    return ("package.json", *notices, *modules)
