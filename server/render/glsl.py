"""GLSL assembly for two hosts: prelude, ``#include``, ``#line`` and the program registry.

Pure string work (STYLE.md §4): no file I/O and no GL import, so the preprocessor is tested
without a GPU. Shader bodies in ``web/shaders`` carry nothing specific to a target; `assemble`
prepends the target's prelude, inlines ``#include "lib/name.glsl"`` lines and numbers every
file as its own GLSL *source string* with ``#line``, so that compiler logs can be rewritten
into ``file:line`` by `format_compile_error`.

``#line L N`` means "the next line is line L of source string N" in GLSL ES 3.00, and Mesa and
glslang number desktop GLSL 3.30 the same way (both pinned by tests/render).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "MAX_INCLUDE_DEPTH",
    "PRELUDES",
    "TARGETS",
    "Assembled",
    "ShaderCompileError",
    "ShaderSourceError",
    "assemble",
    "format_compile_error",
    "numbered_source",
]

PRELUDES: Mapping[str, str] = {
    # "#version 300 es" must be the very first line of an ES shader, before any comment.
    # ES gives float no default precision in fragment shaders; int and sampler2D are
    # spelled out so that both stages agree (uniforms shared by two stages must match).
    "webgl2": (
        "#version 300 es\n"
        "precision highp float;\n"
        "precision highp int;\n"
        "precision highp sampler2D;\n"
        "#define TARGET_WEBGL2 1\n"
    ),
    "gl33": "#version 330 core\n#define TARGET_GL33 1\n",
}
TARGETS = tuple(PRELUDES)
MAX_INCLUDE_DEPTH = 16


class ShaderSourceError(ValueError):
    """A shader body or the registry breaks the rules of STYLE.md §4 (found before compiling)."""


class ShaderCompileError(RuntimeError):
    """A GL compiler or linker rejected an assembled program.

    The message has ``file:line`` locations and numbered source around the first error;
    ``log`` keeps the compiler's own text.
    """

    def __init__(self, message: str, *, program: str, stage: str, target: str, log: str = ""):
        super().__init__(message)
        self.program = program
        self.stage = stage
        self.target = target
        self.log = log


@dataclass(frozen=True)
class Assembled:
    """One assembled shader stage.

    Attributes
    ----------
    text : str
        Prelude, ``#line 1 0`` and the bodies with includes inlined: ready to compile.
    table : list of str
        File of each source-string number: ``table[0]`` is the main file, then included
        files in order of first inclusion.
    bodies : list of str
        The original text of ``table[n]``, for numbered source in error messages.
    name, target : str
        The main file and the target it was assembled for.
    """

    text: str
    table: list[str]
    bodies: list[str]
    name: str
    target: str


_COMMENT = re.compile(r"//[^\n]*|/\*.*?(?:\*/|\Z)", re.DOTALL)
_INCLUDE = re.compile(r"^\s*#\s*include\b(?P<rest>.*)$")
_INCLUDE_PATH = re.compile(r'^\s*"(?P<path>lib/[A-Za-z0-9_]+\.glsl)"\s*$')
_FORBIDDEN = tuple(
    (re.compile(pattern), token, hint)
    for pattern, token, hint in (
        (r"^\s*#\s*version\b", "#version", "the assembler adds the per-target prelude"),
        (r"^\s*#\s*extension\b", "#extension", "bodies use the ES 3.00 / GL 3.30 subset only"),
        (r"^\s*#\s*line\b", "#line", "the assembler owns line numbering"),
        (r"\bprecision\b", "precision", "the webgl2 prelude sets precision"),
        (r"\bgl_FragColor\b", "gl_FragColor", "declare `out vec4 o_color;`"),
        (r"\btexture2D\b", "texture2D", "use texture() or texelFetch()"),
        (r"\battribute\b", "attribute", "use `in`"),
        (r"\bvarying\b", "varying", "use `out` in the vertex and `in` in the fragment stage"),
        (r"\bdouble\b", "double", "GLSL ES 3.00 has no double"),
        (r"\bnoperspective\b", "noperspective", "GLSL ES 3.00 has no noperspective"),
    )
)


def _split_lines(text: str) -> list[str]:
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return lines[:-1] if lines and lines[-1] == "" else lines


def _strip_comments(text: str) -> str:
    """Blank out comments, keeping every newline so that line numbers still agree."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    return _COMMENT.sub(lambda m: re.sub(r"[^\n]", " ", m.group()), text)


def _check_forbidden(where: str, code: str) -> None:
    for pattern, token, hint in _FORBIDDEN:
        if pattern.search(code):
            raise ShaderSourceError(f"{where}: `{token}` is not allowed in a shader body ({hint})")


def _include_target(where: str, code: str) -> str | None:
    """The path of an ``#include`` line, None for any other line."""
    match = _INCLUDE.match(code)
    if match is None:
        return None
    path = _INCLUDE_PATH.match(match["rest"])
    if path is None:
        raise ShaderSourceError(f'{where}: malformed include; write #include "lib/<name>.glsl"')
    return path["path"]


class _Assembler:
    """Inlines includes depth first; each file once, each with its own source-string number."""

    def __init__(self, sources: Mapping[str, str]):
        self.sources = sources
        self.table: list[str] = []
        self.bodies: list[str] = []
        self.out: list[str] = []

    def add(self, chain: tuple[str, ...]) -> None:
        name = chain[-1]
        number = len(self.table)
        self.table.append(name)
        self.bodies.append(self.sources[name])
        for k, (line, code) in enumerate(_paired_lines(self.sources[name]), start=1):
            where = f"{name}:{k}"
            _check_forbidden(where, code)
            target = _include_target(where, code)
            if target is None:
                # moderngl's ctx.program expands `#include "x"` anywhere, comments included
                # (resolve_includes in _moderngl.py); what is left here is inside a comment.
                self.out.append(line.replace("#include", "# include"))
                continue
            if target in chain:
                loop = " -> ".join((*chain, target))
                raise ShaderSourceError(f"{where}: include cycle: {loop}")
            if target not in self.sources:
                raise ShaderSourceError(f'{where}: unknown include "{target}"')
            if target in self.table:
                # pragma-once: a comment line keeps this file's numbering without a directive
                self.out.append(f"// {target}: included above")
                continue
            if len(chain) > MAX_INCLUDE_DEPTH:
                path = " -> ".join((*chain, target))
                raise ShaderSourceError(
                    f"{where}: includes nest deeper than {MAX_INCLUDE_DEPTH}: {path}"
                )
            self.out.append(f"#line 1 {len(self.table)}")
            self.add((*chain, target))
            self.out.append(f"#line {k + 1} {number}")


def _paired_lines(text: str) -> list[tuple[str, str]]:
    """(original line, the same line with comments blanked) for every line of ``text``."""
    lines = _split_lines(text)
    code = _split_lines(_strip_comments(text))  # same count: stripping keeps every newline
    return list(zip(lines, code, strict=True))


def assemble(
    name: str,
    target: str,
    sources: Mapping[str, str],
    defines: Mapping[str, int] | None = None,
) -> Assembled:
    """Assemble one shader stage for one target.

    Parameters
    ----------
    name : str
        The main file, a key of ``sources`` (``"heights.frag"``).
    target : {"webgl2", "gl33"}
        GLSL ES 3.00 for WebGL2, or GLSL 3.30 core for moderngl.
    sources : mapping of str to str
        Shader files by path relative to ``web/shaders`` (``"lib/sampling.glsl"``).
    defines : mapping of str to int, optional
        ``#define NAME value`` lines after the prelude (a registry variant's constants).

    Returns
    -------
    Assembled
        The text and the table of source-string numbers.

    Raises
    ------
    ShaderSourceError
        Unknown target or file, an include that is malformed, unknown, cyclic or nested
        deeper than `MAX_INCLUDE_DEPTH`, or a forbidden token; each names ``file:line``.

    Examples
    --------
    >>> src = {"a.frag": '#include "lib/b.glsl"\\nvoid main() {}\\n', "lib/b.glsl": "// b\\n"}
    >>> print(assemble("a.frag", "gl33", src).text, end="")
    #version 330 core
    #define TARGET_GL33 1
    #line 1 0
    #line 1 1
    // b
    #line 2 0
    void main() {}
    """
    if target not in PRELUDES:
        raise ShaderSourceError(f"unknown target {target!r}; known: {', '.join(TARGETS)}")
    if name not in sources:
        raise ShaderSourceError(f"unknown shader file {name!r}")
    assembler = _Assembler(sources)
    assembler.add((name,))
    constants = "".join(f"#define {key} {value}\n" for key, value in (defines or {}).items())
    text = (
        PRELUDES[target]
        + constants
        + "#line 1 0\n"
        + "".join(line + "\n" for line in assembler.out)
    )
    return Assembled(text, assembler.table, assembler.bodies, name, target)


# Mesa: "0:12(3): error: ..."; glslang: "ERROR: 0:12: ..."; NVIDIA: "0(12) : error C0000: ..."
_MESA = re.compile(r"^(?P<string>\d+):(?P<line>\d+)\((?P<col>\d+)\): (?P<message>.*)$")
_GLSLANG = re.compile(r"^(?P<kind>ERROR|WARNING): (?P<string>\d+):(?P<line>\d+): (?P<message>.*)$")
_NVIDIA = re.compile(r"^(?P<string>\d+)\((?P<line>\d+)\) : (?P<message>.*)$")


@dataclass(frozen=True)
class _Location:
    number: int
    line: int
    col: int | None


def _rewrite(log_line: str, table: list[str]) -> tuple[str, _Location | None]:
    """One log line with its location as ``file:line``, and that location when it is an error."""
    line = log_line.rstrip()
    for pattern in (_MESA, _GLSLANG, _NVIDIA):
        match = pattern.match(line)
        if match is None:
            continue
        number, lineno = int(match["string"]), int(match["line"])
        if not 0 <= number < len(table):
            return line, None
        groups = match.groupdict()
        message = match["message"].strip()
        if groups.get("kind"):
            message = f"{groups['kind'].lower()}: {message}"
        col = int(groups["col"]) if groups.get("col") else None
        is_error = message.lower().startswith("error")
        return f"{table[number]}:{lineno}: {message}", (
            _Location(number, lineno, col) if is_error else None
        )
    return line, None


def numbered_source(body: str, line: int, col: int | None = None, context: int = 6) -> str:
    """Lines ``line - context .. line + context`` of ``body``, numbered, with ``>`` at ``line``.

    A ``^`` under the line marks the column when it is known (1-based).
    """
    lines = _split_lines(body)
    first, last = max(1, line - context), min(len(lines), line + context)
    width = len(str(last))
    out = []
    for k in range(first, last + 1):
        text = lines[k - 1].expandtabs(4)
        out.append(f"{'>' if k == line else ' '} {k:>{width}} | {text}".rstrip())
        if k == line and col is not None:
            out.append(f"  {' ' * width} | {' ' * max(0, col - 1)}^")
    return "\n".join(out)


def format_compile_error(log: str, assembled: Assembled, stage: str, program: str) -> str:
    """Rewrite a compiler log into ``file:line`` and show the source around the first error.

    Parameters
    ----------
    log : str
        Mesa (``0:12(3): error: ...``), glslangValidator (``ERROR: 0:12: ...``) or NVIDIA
        (``0(12) : error ...``) output; the numbers are source string and line.
    assembled : Assembled
        The stage the log is about; its table maps source strings to files.
    stage, program : str
        Named in the first line of the message.

    Returns
    -------
    str
        For example ``lib/height.glsl:12: error: ...`` followed by numbered source.
    """
    header = f"program {program!r}: {stage} shader ({assembled.target}) failed to compile"
    rewritten, first = [], None
    for log_line in _split_lines(log.strip()):
        text, location = _rewrite(log_line, assembled.table)
        rewritten.append(text)
        first = first or location
    parts = [header, *rewritten]
    if first is not None:
        body = assembled.bodies[first.number]
        parts += ["", f"{assembled.table[first.number]}:"]
        parts.append(numbered_source(body, first.line, first.col))
    return "\n".join(parts)
