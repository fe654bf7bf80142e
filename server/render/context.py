"""The one place where a moderngl context is made, and where programs are compiled.

The context is standalone and headless (EGL), GLSL 3.30 core or later; in CI and on machines
without a GPU Mesa's llvmpipe provides it. A missing library or device becomes
`GLUnavailableError`, so that callers (the renderer, the tests) can fall back or skip with
the cause instead of crashing.
"""

from __future__ import annotations

import ctypes.util
import re
from typing import Any

import moderngl

from server.render.glsl import Assembled, ShaderCompileError, format_compile_error
from server.render.shaders import program_source

__all__ = [
    "GLUnavailableError",
    "compile_assembled",
    "compile_program",
    "create_context",
    "renderer_string",
]

_INSTALL_HINT = "install libegl1 libgl1 libgl1-mesa-dri (scripts/system-deps.sh)"
# moderngl reports "GLSL Compiler failed\n\nfragment_shader\n=====\n<log>" for a compile error
# and "GLSL Linker failed\n\nProgram\n=====\n<log>" for a link error.
_STAGE_LOG = re.compile(r"^(?P<stage>vertex|fragment)_shader\n=+\n(?P<log>.*)", re.M | re.S)


class GLUnavailableError(RuntimeError):
    """No headless OpenGL 3.3 context can be made here; the message names the cause."""


def create_context() -> moderngl.Context:
    """Create the standalone EGL context (OpenGL 3.3 core or later).

    Returns
    -------
    moderngl.Context
        Current on the calling thread; keep it on that thread (STYLE.md §2, GL threading).

    Raises
    ------
    GLUnavailableError
        libEGL or libGL is missing, no EGL device or display works, or the driver offers
        less than OpenGL 3.3.
    """
    # glcontext dlopens whatever ctypes finds; checking first gives a clearer message than
    # handing it None.
    for lib in ("EGL", "GL"):
        if ctypes.util.find_library(lib) is None:
            raise GLUnavailableError(f"lib{lib} not found; {_INSTALL_HINT}")
    # moderngl's stub types each **settings value as a dict; passing them as Any satisfies it
    settings: dict[str, Any] = {"backend": "egl"}
    try:
        return moderngl.create_standalone_context(require=330, **settings)
    except Exception as error:  # glcontext raises a bare Exception for every EGL failure
        raise GLUnavailableError(f"no EGL OpenGL 3.3 context: {error}") from error


def renderer_string(ctx: moderngl.Context) -> str:
    """``GL_RENDERER; GL_VERSION``, e.g. ``llvmpipe (LLVM 15.0.6, 256 bits); 4.5 (Core ...)``."""
    return f"{ctx.info['GL_RENDERER']}; {ctx.info['GL_VERSION']}"


def compile_assembled(
    ctx: moderngl.Context, vertex: Assembled, fragment: Assembled, name: str
) -> moderngl.Program:
    """Compile and link two assembled stages.

    Parameters
    ----------
    ctx : moderngl.Context
    vertex, fragment : Assembled
        Stages assembled for the ``gl33`` target.
    name : str
        The program's name, for error messages.

    Returns
    -------
    moderngl.Program

    Raises
    ------
    ShaderCompileError
        With ``file:line`` locations and numbered source (`format_compile_error`);
        ``stage`` is "vertex", "fragment" or "link".
    """
    try:
        return ctx.program(vertex_shader=vertex.text, fragment_shader=fragment.text)
    except moderngl.Error as error:
        raise _compile_error(str(error), vertex, fragment, name) from None


def compile_program(ctx: moderngl.Context, program_name: str) -> moderngl.Program:
    """Compile the registered program ``program_name`` from ``web/shaders`` for ``gl33``.

    Raises
    ------
    ShaderSourceError
        The program is not registered or its sources break the assembly rules.
    ShaderCompileError
        The GL compiler or linker rejected it.
    """
    vertex = program_source(program_name, "vertex", "gl33")
    fragment = program_source(program_name, "fragment", "gl33")
    return compile_assembled(ctx, vertex, fragment, program_name)


def _compile_error(
    text: str, vertex: Assembled, fragment: Assembled, name: str
) -> ShaderCompileError:
    match = _STAGE_LOG.search(text)
    if match is None:
        message = f"program {name!r}: link failed ({fragment.target})\n{text.strip()}"
        return ShaderCompileError(
            message, program=name, stage="link", target=fragment.target, log=text
        )
    stage, log = match["stage"], match["log"]
    assembled = vertex if stage == "vertex" else fragment
    message = format_compile_error(log, assembled, stage, name)
    return ShaderCompileError(message, program=name, stage=stage, target=assembled.target, log=log)
