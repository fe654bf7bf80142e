"""server/api/esm.py: module specifiers found by tokens, and the inlined import map."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from server.api.esm import ModuleGraphError, import_specifiers, inline_import_map

TRICKY = """\
// import x from './comment.js';
/** @typedef {import('./typedef.js').T} T */
import { a } from './a.js';
import * as b from "../b.js";
import './side.js';
export { c } from './c.js';
export * from 'pkg';
import {
  d,
  e,
} from './multi.js';
const re = /['"]import('.\\/not.js')/g, half = 4 / 2 / 1;
const t = `import '${'./in-template.js'}' ${`${x}`}`;
const s = "import './in-string.js'";
const lazy = () => import('./lazy.js');
obj.import('./method.js');
const from = 1; const f = from / 2;
"""


def test_import_specifiers_finds_imports_only():
    """Static imports, re-exports and import('…') count; comments, JSDoc types, strings,
    templates, regexes and methods named import do not."""
    found = [specifier for _, _, specifier in import_specifiers(TRICKY)]
    assert found == [
        "./a.js",
        "../b.js",
        "./side.js",
        "./c.js",
        "pkg",
        "./multi.js",
        "./lazy.js",
    ]


def test_import_specifiers_spans_are_the_string_contents():
    """Each span is the specifier's text between its quotes (so a rewrite keeps them)."""
    source = "import { a } from './a.js';\nimport('b');"
    assert [source[start:end] for start, end, _ in import_specifiers(source)] == ["./a.js", "b"]


@pytest.mark.parametrize(
    "source", ["const s = 'open", "/* open", "const t = `open", "x = /open\n/"]
)
def test_import_specifiers_refuses_unterminated_tokens(source):
    """An unterminated string, comment, template or regex is a ModuleGraphError."""
    with pytest.raises(ModuleGraphError, match="unterminated"):
        import_specifiers(source)


@pytest.fixture
def root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A checkout with web/ modules and one npm package, ``pkg`` (entry lib/index.js)."""
    files = {
        "package.json": {"dependencies": {"pkg": "1.0.0"}},
        "node_modules/pkg/package.json": {"name": "pkg", "type": "module", "main": "lib/index.js"},
    }
    for name, manifest in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(json.dumps(manifest))
    sources = {
        "web/viewer/main.js": "import { x } from '../lib/x.js';\nimport { p } from 'pkg';\n",
        "web/lib/x.js": "export const x = import('./lazy.js');\n",
        "web/lib/lazy.js": "export const lazy = 1;\n",
        "web/lib/unused.js": "export const unused = 1;\n",
        "node_modules/pkg/lib/index.js": "export { p } from './p.js';\n",
        "node_modules/pkg/lib/p.js": "export const p = 2;\n",
    }
    for name, text in sources.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    monkeypatch.setattr("server.api.esm.assets_root", lambda: tmp_path)
    return tmp_path


def _decoded(imports: dict[str, str]) -> dict[str, str]:
    return {key: base64.b64decode(url.split(",", 1)[1]).decode() for key, url in imports.items()}


def test_inline_import_map_follows_the_graph_and_rewrites(root):
    """Every module reached from the entry, and no other, is in the map with its specifiers
    made bare; the package's name maps to its entry's URL."""
    imports = inline_import_map(["viewer/main.js"])["imports"]
    assert sorted(imports) == [
        "@mock3d/vendor/pkg/lib/index.js",
        "@mock3d/vendor/pkg/lib/p.js",
        "@mock3d/web/lib/lazy.js",
        "@mock3d/web/lib/x.js",
        "@mock3d/web/viewer/main.js",
        "pkg",
    ]
    assert imports["pkg"] == imports["@mock3d/vendor/pkg/lib/index.js"]
    texts = _decoded(imports)
    assert texts["@mock3d/web/viewer/main.js"] == (
        "import { x } from '@mock3d/web/lib/x.js';\n"
        "import { p } from '@mock3d/vendor/pkg/lib/index.js';\n"
    )
    assert texts["@mock3d/web/lib/x.js"] == "export const x = import('@mock3d/web/lib/lazy.js');\n"
    assert (
        texts["@mock3d/vendor/pkg/lib/index.js"]
        == "export { p } from '@mock3d/vendor/pkg/lib/p.js';\n"
    )


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("import './missing.js';", "no module file there"),
        ("import '../../outside.js';", "no module file there"),
        ("import 'unknown-package';", "no runtime npm package"),
    ],
)
def test_inline_import_map_refuses_what_it_cannot_inline(root, source, message):
    """A missing file, a path out of web/ or an unknown package is a ModuleGraphError."""
    (root / "web" / "viewer" / "main.js").write_text(source)
    with pytest.raises(ModuleGraphError, match=message):
        inline_import_map(["viewer/main.js"])


def test_inline_import_map_keeps_a_package_inside_its_folder(root):
    """A package module may not reach out of its package by a relative path."""
    (root / "node_modules" / "pkg" / "lib" / "p.js").write_text("import '../../../web/lib/x.js';")
    with pytest.raises(ModuleGraphError, match="no module file there"):
        inline_import_map(["viewer/main.js"])
