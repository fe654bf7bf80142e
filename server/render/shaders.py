"""The shader files of ``web/shaders``: read them, and assemble registered programs.

The only module of `server.render` that reads shader files; `server.render.glsl` does the
string work on what is read here. The folder is found by `server.webroot`: ``web/shaders`` of
the checkout, or the copy an installed wheel carries in ``server/_web/web/shaders``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Literal

from server.render.glsl import Assembled, ShaderSourceError, assemble
from server.render.registry import Registry, load_registry
from server.webroot import assets_root

__all__ = ["SHADER_ROOT", "program_source", "read_sources", "registry"]

SHADER_ROOT = assets_root() / "web" / "shaders"
_PATTERNS = ("*.vert", "*.frag", "lib/*.glsl")


def read_sources(root: Path = SHADER_ROOT) -> dict[str, str]:
    """Every ``*.vert``, ``*.frag`` and ``lib/*.glsl`` under ``root``.

    Parameters
    ----------
    root : Path
        The shader folder; `SHADER_ROOT` (``web/shaders`` of the checkout or the wheel) by default.

    Returns
    -------
    dict of str to str
        Text by POSIX path relative to ``root`` (``"lib/sampling.glsl"``), as `assemble` wants.
    """
    return {
        path.relative_to(root).as_posix(): path.read_text(encoding="utf-8")
        for pattern in _PATTERNS
        for path in sorted(root.glob(pattern))
        if path.is_file()
    }


@functools.cache
def registry(root: Path = SHADER_ROOT) -> Registry:
    """``programs.json`` under ``root``, validated, with every file it names present (cached).

    Raises
    ------
    ShaderSourceError
        The registry is invalid or names a file that is not there.
    """
    result = load_registry((root / "programs.json").read_text(encoding="utf-8"))
    present = set(read_sources(root))
    if missing := sorted(result.files() - present):
        raise ShaderSourceError(f"programs.json names missing file(s): {', '.join(missing)}")
    return result


def program_source(
    program: str,
    stage: Literal["vertex", "fragment"],
    target: Literal["webgl2", "gl33"],
    *,
    root: Path = SHADER_ROOT,
) -> Assembled:
    """The assembled ``stage`` of a registered ``program`` for ``target``.

    Raises
    ------
    ShaderSourceError
        ``program`` is not registered, or its sources break the rules (see `assemble`).
    """
    spec = registry(root).program(program)
    return assemble(spec.file(stage), target, read_sources(root), spec.defines)
