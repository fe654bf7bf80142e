"""Finding the browser's files: the assets root, npm entries, runtime packages, vendor files."""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path
from typing import Any

import pytest

from server.webroot import VendorError, assets_root, esm_entry, runtime_packages, vendor_files

ROOT = Path(__file__).resolve().parents[1]


def _package(folder: Path, manifest: dict[str, Any], files: tuple[str, ...] = ()) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "package.json").write_text(json.dumps(manifest))
    for name in files:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("export {};\n")
    return folder


def test_webroot_imports_only_the_standard_library() -> None:
    """The wheel's build step loads server/webroot.py where only setuptools is installed."""
    tree = ast.parse((ROOT / "server" / "webroot.py").read_text(encoding="utf-8"))
    names = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    names |= {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    }
    assert {name.split(".")[0] for name in names} <= set(sys.stdlib_module_names) | {"__future__"}


def test_assets_root_of_a_checkout_is_the_checkout() -> None:
    """Without a wheel's server/_web, web/ and node_modules/ are this checkout's."""
    assert assets_root() == ROOT
    assert (assets_root() / "web" / "shaders" / "programs.json").is_file()


@pytest.mark.parametrize(
    ("manifest", "entry"),
    [
        ({"exports": "./lib/index.js"}, "lib/index.js"),
        ({"exports": {".": "./lib/index.js", "./extra": "./x.js"}}, "lib/index.js"),
        (
            {
                "exports": {
                    ".": {
                        "node": {"import": "./esm/index.mjs"},
                        "import": {"types": "./esm/browser.d.ts", "default": "./esm/browser.js"},
                        "require": "./lib/browser.cjs",
                    }
                }
            },
            "esm/browser.js",
        ),
        ({"exports": {"browser": "./b.mjs", "default": "./d.js"}}, "b.mjs"),
        ({"exports": [{"node": "./n.js"}, "./fallback.js"]}, "fallback.js"),
        ({"main": "./lib/index.cjs", "module": "./esm/browser.js"}, "esm/browser.js"),
        ({"type": "module", "main": "main.js"}, "main.js"),
    ],
)
def test_esm_entry_follows_browser_import_conditions(
    tmp_path: Path, manifest: dict[str, Any], entry: str
) -> None:
    """exports under browser/import/default in key order (node skipped), then module, then
    the main of a "type": "module" package."""
    assert esm_entry(_package(tmp_path / "pkg", manifest)) == entry


@pytest.mark.parametrize(
    "manifest",
    [{"main": "index.js"}, {"exports": {".": {"require": "./x.cjs"}}}, {"module": "x.cjs"}, {}],
)
def test_esm_entry_refuses_packages_without_an_es_module(
    tmp_path: Path, manifest: dict[str, Any]
) -> None:
    """A CommonJS-only package (or one naming nothing) is a VendorError naming it."""
    folder = _package(tmp_path / "pkg", manifest)
    with pytest.raises(VendorError, match="names no ES module entry"):
        esm_entry(folder)


def test_runtime_packages_follow_dependencies_not_dev_dependencies(tmp_path: Path) -> None:
    """dependencies of package.json and, recursively, theirs; devDependencies are left out."""
    _package(tmp_path, {"dependencies": {"a": "1"}, "devDependencies": {"tool": "1"}})
    modules = tmp_path / "node_modules"
    _package(modules / "a", {"dependencies": {"b": "1", "@s/c": "1"}})
    _package(modules / "b", {"dependencies": {"a": "1"}})  # a cycle ends
    _package(modules / "@s" / "c", {})
    _package(modules / "tool", {})
    found = runtime_packages(tmp_path)
    assert found == {"@s/c": modules / "@s" / "c", "a": modules / "a", "b": modules / "b"}


def test_runtime_packages_name_a_missing_package(tmp_path: Path) -> None:
    """A dependency absent from node_modules is a VendorError that says to run npm ci."""
    _package(tmp_path, {"dependencies": {"absent": "1"}})
    with pytest.raises(VendorError, match=r"absent.*npm ci"):
        runtime_packages(tmp_path)


def test_vendor_files_are_the_entry_folders_modules_and_notices(tmp_path: Path) -> None:
    """ES modules in the entry's folder and below, package.json and licences; no sources,
    CommonJS, maps, nested node_modules or files outside the entry's folder."""
    files = (
        "lib/index.js",
        "lib/helpers/a.js",
        "lib/extra.mjs",
        "lib/index.d.ts",
        "lib/index.js.map",
        "lib/old.cjs",
        "lib/node_modules/dep/x.js",
        "src/index.ts",
        "bin/cli.js",
        "LICENSE",
        "README.md",
    )
    folder = _package(tmp_path / "pkg", {"exports": "./lib/index.js"}, files)
    assert vendor_files(folder) == (
        "package.json",
        "LICENSE",
        "lib/extra.mjs",
        "lib/helpers/a.js",
        "lib/index.js",
    )
