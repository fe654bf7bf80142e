"""The viewer's ES modules inlined into one HTML file: an import map of ``data:`` URLs.

A module inlined as a ``data:`` URL cannot import ``./x.js`` (a ``data:`` URL has no
folder to resolve against), so every module specifier of every module the page uses is
rewritten to a bare one, ``@mock3d/web/<path under web/>`` or
``@mock3d/vendor/<package>/<path>``, and the import map sends each bare specifier (and
each npm package's own name) to the ``data:`` URL of its rewritten module. The graph is
followed from the entry modules: static imports, re-exports and ``import('…')`` with a
literal. Specifiers are found by a small JavaScript tokenizer (strings, template literals,
comments and regular expressions told apart), so an ``import('./x.js')`` inside a JSDoc
type is neither followed nor rewritten.
"""

from __future__ import annotations

import base64
import functools
import posixpath
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from server.webroot import VendorError, assets_root, esm_entry, runtime_packages, vendor_files

__all__ = ["PREFIX", "ModuleGraphError", "data_url", "import_specifiers", "inline_import_map"]

PREFIX = "@mock3d/"
_WEB = PREFIX + "web/"
_VENDOR = PREFIX + "vendor/"
_NAME = re.compile(r"[A-Za-z_$][\w$]*")
_NUMBER = re.compile(r"\.?\d[\w.]*")
_SPACE = re.compile(r"\s+")
#: after these words a ``/`` starts a regular expression, not a division
_KEYWORDS_BEFORE_EXPRESSION = frozenset(
    "return typeof instanceof in of new delete void throw case do else yield await".split()
)


class ModuleGraphError(ValueError):
    """A module imports something that cannot be inlined (names the file and specifier)."""


@dataclass(frozen=True)
class _Token:
    kind: str  # "name", "string", "punct" (also numbers, templates and regexes: "other")
    text: str
    start: int
    end: int


def _skip_string(source: str, at: int) -> int:
    quote, i = source[at], at + 1
    while i < len(source) and source[i] != quote:
        if source[i] == "\n":
            break
        i += 2 if source[i] == "\\" else 1
    if i >= len(source) or source[i] != quote:
        raise ModuleGraphError(f"unterminated string at offset {at}")
    return i + 1


def _skip_regex(source: str, at: int) -> int:
    i, in_class = at + 1, False
    while i < len(source) and (in_class or source[i] != "/") and source[i] != "\n":
        in_class = (in_class or source[i] == "[") and source[i] != "]"
        i += 2 if source[i] == "\\" else 1
    if i >= len(source) or source[i] != "/":
        raise ModuleGraphError(f"unterminated regular expression at offset {at}")
    match = _NAME.match(source, i + 1)  # its flags
    return match.end() if match else i + 1


def _tokens(source: str) -> Iterator[_Token]:
    """The tokens of a module, comments and white space left out; a template literal is one
    ``other`` token per literal part, its ``${…}`` expressions tokenized as code."""
    i, previous = 0, None
    braces: list[str] = []  # "{" or "${" for each open brace, to find a template's end
    while i < len(source):
        char = source[i]
        if space := _SPACE.match(source, i):
            i = space.end()
            continue
        if source.startswith("//", i):
            end = source.find("\n", i)
            i = len(source) if end < 0 else end
            continue
        if source.startswith("/*", i):
            end = source.find("*/", i + 2)
            if end < 0:
                raise ModuleGraphError(f"unterminated comment at offset {i}")
            i = end + 2
            continue
        if char == "`" or (char == "}" and braces and braces[-1] == "${"):
            if char == "}":
                braces.pop()
            j = i + 1
            while j < len(source) and source[j] != "`" and not source.startswith("${", j):
                j += 2 if source[j] == "\\" else 1
            if j >= len(source):
                raise ModuleGraphError(f"unterminated template literal at offset {i}")
            if source.startswith("${", j):
                braces.append("${")
                j += 2
            else:
                j += 1
            token = _Token("other", source[i:j], i, j)
        elif char in "'\"":
            end = _skip_string(source, i)
            token = _Token("string", source[i + 1 : end - 1], i, end)
        elif char == "/" and _regex_allowed(previous):
            end = _skip_regex(source, i)
            token = _Token("other", source[i:end], i, end)
        elif name := _NAME.match(source, i):
            token = _Token("name", name.group(), i, name.end())
        elif number := _NUMBER.match(source, i):
            token = _Token("other", number.group(), i, number.end())
        else:
            if char == "{":
                braces.append("{")
            elif char == "}" and braces:
                braces.pop()
            token = _Token("punct", char, i, i + 1)
        yield token
        previous = token
        i = token.end


def _regex_allowed(previous: _Token | None) -> bool:
    if previous is None:
        return True
    if previous.kind == "punct":
        return previous.text not in ")]"
    if previous.kind == "name":
        return previous.text in _KEYWORDS_BEFORE_EXPRESSION
    return False


def import_specifiers(source: str) -> list[tuple[int, int, str]]:
    """Where a module names other modules: ``(start, end, specifier)`` of each string of an
    ``import … from``, ``export … from``, ``import '…'`` or ``import('…')`` (offsets of the
    string's content, quotes excluded), in order.

    Raises
    ------
    ModuleGraphError
        An unterminated string, template, comment or regular expression.
    """
    found = []
    tokens = list(_tokens(source))
    for k, token in enumerate(tokens):
        if token.kind != "string":
            continue
        # the keyword before the string: `from '…'`, `import '…'` or `import('…')`
        at = k - 2 if k >= 2 and tokens[k - 1].text == "(" else k - 1
        keyword = tokens[at] if at >= 0 and tokens[at].kind == "name" else None
        wanted = ("import",) if at == k - 2 else ("from", "import")
        if keyword is None or keyword.text not in wanted:
            continue
        if at > 0 and tokens[at - 1].text == ".":
            continue  # a property such as x.import('…'), not an import
        found.append((token.start + 1, token.end - 1, token.text))
    return found


@dataclass(frozen=True)
class _Module:
    specifier: str  # its bare name in the import map
    path: Path
    package: str | None = None  # the npm package it belongs to; None: a file of web/


def _package_module(name: str, relative: str) -> _Module:
    folder = runtime_packages(assets_root()).get(name)
    if folder is None or relative not in vendor_files(folder):
        raise ModuleGraphError(f"{name}/{relative} is not a module of a runtime npm package")
    return _Module(f"{_VENDOR}{name}/{relative}", folder / relative, name)


def _resolve(importer: _Module, specifier: str) -> _Module:
    """The module ``specifier`` names from ``importer``: a file beside it (in ``web/``, or in
    the same npm package), or an npm package by name (its ES module entry)."""
    if not specifier.startswith(("./", "../")):
        folder = runtime_packages(assets_root()).get(specifier)
        if folder is None:
            raise ModuleGraphError(f"{importer.path}: {specifier!r} is no runtime npm package")
        return _package_module(specifier, esm_entry(folder))
    base = posixpath.dirname(importer.specifier)
    joined = posixpath.normpath(posixpath.join(base, specifier))
    if importer.package is not None:
        inside = f"{_VENDOR}{importer.package}/"
        if joined.startswith(inside):
            return _package_module(importer.package, joined.removeprefix(inside))
    elif joined.startswith(_WEB):
        path = assets_root() / "web" / joined.removeprefix(_WEB)
        if path.suffix in (".js", ".mjs") and path.is_file():
            return _Module(joined, path)
    raise ModuleGraphError(f"{importer.path}: cannot inline {specifier!r} (no module file there)")


def _rewritten(module: _Module) -> tuple[str, tuple[_Module, ...]]:
    """The module's text with every specifier bare, and the modules it names."""
    try:
        status = module.path.stat()
    except OSError as error:
        raise ModuleGraphError(f"cannot inline {module.path}: {error}") from error
    return _rewritten_file(module, status.st_mtime_ns, status.st_size)


@functools.lru_cache(maxsize=512)
def _rewritten_file(module: _Module, mtime_ns: int, size: int) -> tuple[str, tuple[_Module, ...]]:
    """`_rewritten`, cached by the file's modification time and size (tokenizing the
    viewer's modules takes a few tenths of a second)."""
    try:
        source = module.path.read_text(encoding="utf-8")
        spans = import_specifiers(source)
        named = [_resolve(module, specifier) for _, _, specifier in spans]
    except (OSError, UnicodeDecodeError, VendorError) as error:
        raise ModuleGraphError(f"cannot inline {module.path}: {error}") from error
    except ModuleGraphError as error:
        raise ModuleGraphError(f"{module.path}: {error}") from error
    pieces, last = [], 0
    for (start, end, _), target in zip(spans, named, strict=True):
        pieces += [source[last:start], target.specifier]
        last = end
    return "".join([*pieces, source[last:]]), tuple(named)


def data_url(text: str) -> str:
    """A ``data:text/javascript`` URL of a module's text (base64 of its UTF-8)."""
    encoded = base64.b64encode(text.encode("utf-8")).decode("ascii")
    return f"data:text/javascript;charset=utf-8;base64,{encoded}"


def inline_import_map(entries: Iterable[str]) -> dict[str, dict[str, str]]:
    """An import map holding every module reachable from ``entries`` (paths under ``web/``,
    such as ``"viewer/element.js"``), each as a ``data:`` URL of its rewritten text, keyed
    by its bare specifier (`PREFIX` …); each npm package's name maps to its entry module.

    Raises
    ------
    ModuleGraphError
        A module is missing, unreadable, or imports what cannot be inlined.
    """
    pending = [_Module(_WEB + entry, assets_root() / "web" / entry) for entry in entries]
    imports: dict[str, str] = {}
    try:
        packages = runtime_packages(assets_root())
    except VendorError as error:
        raise ModuleGraphError(str(error)) from error
    while pending:
        module = pending.pop()
        if module.specifier in imports:
            continue
        text, named = _rewritten(module)
        imports[module.specifier] = data_url(text)
        pending.extend(m for m in named if m.specifier not in imports)
    for name, folder in packages.items():
        entry = f"{_VENDOR}{name}/{esm_entry(folder)}"
        if entry in imports:
            imports[name] = imports[entry]  # one URL: the same module instance
    return {"imports": dict(sorted(imports.items()))}
