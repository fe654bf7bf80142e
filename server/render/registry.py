"""``web/shaders/programs.json``: the registry of programs, the interface that Python and
JS both read (web/shaders/README.md, "The registry"). Pure: parsing and validation only;
``server/render/shaders.py`` reads the file.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from server.render.glsl import ShaderSourceError

__all__ = [
    "ROW_BANDS",
    "UNIFORM_TYPES",
    "VERTICES",
    "ProgramSpec",
    "Registry",
    "UniformSpec",
    "load_registry",
]

UNIFORM_TYPES = frozenset(
    "float int bool vec2 vec3 vec4 ivec2 ivec3 ivec4 mat2 mat3 mat4 sampler2D".split()
)
_PROGRAM_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_DEFINE_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")
_STAGE_FILE = {
    "vertex": re.compile(r"^[a-z][a-z0-9_]*\.vert$"),
    "fragment": re.compile(r"^[a-z][a-z0-9_]*\.frag$"),
}
_UNIFORM_NAME = re.compile(r"^u_[A-Za-z0-9_]+$")
#: bands of rays a ray grid's draws are cut into (web/shaders/lib/rows.glsl: ROW_BANDS)
ROW_BANDS = 64
#: vertices a draw of each vertex file takes (no buffers: both make them from gl_VertexID):
#: fullscreen.vert one triangle over the viewport, rows.vert two per band of a ray grid
VERTICES = {"fullscreen.vert": 3, "rows.vert": 6 * ROW_BANDS}


@dataclass(frozen=True)
class UniformSpec:
    """One uniform of a program: its GLSL type, the unit of its value, and its array length.

    ``array`` is None for a plain uniform and the declared length for ``u_x[N]``.
    """

    name: str
    type: str
    unit: str
    array: int | None = None


@dataclass(frozen=True)
class ProgramSpec:
    """One program of ``programs.json``: a vertex and a fragment file and its uniforms."""

    name: str
    vertex: str
    fragment: str
    uniforms: Mapping[str, UniformSpec]
    description: str = ""
    defines: Mapping[str, int] = field(default_factory=dict)

    @property
    def vertices(self) -> int:
        """Vertices a draw of this program takes (`VERTICES` of its vertex file); a
        ShaderSourceError for a vertex file `VERTICES` does not know."""
        if self.vertex not in VERTICES:
            known = ", ".join(sorted(VERTICES))
            raise ShaderSourceError(
                f"program {self.name!r}: its vertex file {self.vertex!r} draws no known number "
                f"of vertices (server/render/registry.py VERTICES: {known})"
            )
        return VERTICES[self.vertex]

    def file(self, stage: str) -> str:
        """The file of ``stage`` ("vertex" or "fragment")."""
        if stage not in _STAGE_FILE:
            raise ShaderSourceError(f"unknown stage {stage!r}; known: vertex, fragment")
        return self.vertex if stage == "vertex" else self.fragment


@dataclass(frozen=True)
class Registry:
    """The programs of ``web/shaders/programs.json``, the interface between Python and JS."""

    programs: Mapping[str, ProgramSpec]

    def program(self, name: str) -> ProgramSpec:
        """The program called ``name``; ShaderSourceError for a name not registered."""
        if name not in self.programs:
            known = ", ".join(sorted(self.programs))
            raise ShaderSourceError(f"unknown program {name!r}; registered: {known}")
        return self.programs[name]

    def files(self) -> set[str]:
        """Every vertex and fragment file that some program names."""
        return {f for p in self.programs.values() for f in (p.vertex, p.fragment)}


def _object(
    value: object, where: str, required: set[str], optional: frozenset[str] = frozenset()
) -> dict[str, object]:
    if not isinstance(value, dict):
        raise ShaderSourceError(f"programs.json: {where} must be an object")
    keys = set(value)
    if missing := sorted(required - keys):
        raise ShaderSourceError(f"programs.json: {where} lacks {', '.join(missing)}")
    if extra := sorted(keys - required - optional):
        raise ShaderSourceError(f"programs.json: {where} has unknown key(s) {', '.join(extra)}")
    return value


def _string(value: object, where: str, pattern: re.Pattern[str] | None = None) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ShaderSourceError(f"programs.json: {where} must be a non-empty string")
    if pattern is not None and not pattern.match(value):
        raise ShaderSourceError(f"programs.json: {where} {value!r} must match {pattern.pattern}")
    return value


def _uniform(name: str, value: object, where: str) -> UniformSpec:
    if not _UNIFORM_NAME.match(name):
        raise ShaderSourceError(f"programs.json: {where}: uniform names start with u_ ({name!r})")
    spec = _object(value, where, {"type", "unit"}, frozenset({"array"}))
    kind = _string(spec["type"], f"{where}.type")
    if kind not in UNIFORM_TYPES:
        allowed = ", ".join(sorted(UNIFORM_TYPES))
        raise ShaderSourceError(f"programs.json: {where}.type {kind!r} is not one of {allowed}")
    array = spec.get("array")
    if array is not None and (type(array) is not int or array < 1):
        raise ShaderSourceError(f"programs.json: {where}.array must be a positive integer")
    return UniformSpec(name, kind, _string(spec["unit"], f"{where}.unit"), array)


def _variant(name: str, value: object, programs: Mapping[str, object]) -> ProgramSpec:
    """A program that is another one (``base``) compiled with ``defines``."""
    where = f"programs.{name}"
    if not _PROGRAM_NAME.match(name):
        raise ShaderSourceError(f"programs.json: program name {name!r} must match [a-z][a-z0-9_]*")
    spec = _object(value, where, {"base", "defines"}, frozenset({"description"}))
    base_name = _string(spec["base"], f"{where}.base")
    base_value = programs.get(base_name)
    if base_value is None or (isinstance(base_value, dict) and "base" in base_value):
        raise ShaderSourceError(
            f"programs.json: {where}.base {base_name!r} must name a program that is no variant"
        )
    base = _program(base_name, base_value)
    defines = spec["defines"]
    if not isinstance(defines, dict) or not defines:
        raise ShaderSourceError(f"programs.json: {where}.defines must be a non-empty object")
    for key, number in defines.items():
        if not _DEFINE_NAME.match(key) or type(number) is not int:
            raise ShaderSourceError(
                f"programs.json: {where}.defines.{key} must be an UPPER_SNAKE name with an "
                "integer value"
            )
    description = str(spec.get("description", base.description))
    return ProgramSpec(name, base.vertex, base.fragment, base.uniforms, description, defines)


def _program(name: str, value: object) -> ProgramSpec:
    where = f"programs.{name}"
    if not _PROGRAM_NAME.match(name):
        raise ShaderSourceError(f"programs.json: program name {name!r} must match [a-z][a-z0-9_]*")
    spec = _object(value, where, {"vertex", "fragment", "uniforms"}, frozenset({"description"}))
    if "description" in spec:
        _string(spec["description"], f"{where}.description")
    files = {
        stage: _string(spec[stage], f"{where}.{stage}", _STAGE_FILE[stage]) for stage in _STAGE_FILE
    }
    uniforms = spec["uniforms"]
    if not isinstance(uniforms, dict):
        raise ShaderSourceError(f"programs.json: {where}.uniforms must be an object")
    table = {u: _uniform(u, s, f"{where}.uniforms.{u}") for u, s in uniforms.items()}
    description = str(spec.get("description", ""))
    return ProgramSpec(name, files["vertex"], files["fragment"], table, description)


def load_registry(programs_json_text: str) -> Registry:
    """Parse and validate ``programs.json``.

    Parameters
    ----------
    programs_json_text : str
        ``{"programs": {name: {"vertex": f, "fragment": f, "uniforms": {u_x: {"type": t,
        "unit": text}}}}}``; every key shown is required. Optional: a program's
        ``"description"`` (text) and a uniform's ``"array"`` (its length, for ``u_x[N]``).
        A variant is ``{"base": program, "defines": {NAME: int}}`` (and an optional
        description): the base program's files and uniforms, compiled with those
        ``#define`` lines. No other key is accepted.

    Returns
    -------
    Registry

    Raises
    ------
    ShaderSourceError
        Invalid JSON, a missing or unknown key, a bad program, file or uniform name, or a
        uniform type outside `UNIFORM_TYPES`; the message names the offending key path.
    """
    try:
        data = json.loads(programs_json_text)
    except json.JSONDecodeError as error:
        raise ShaderSourceError(
            f"programs.json: invalid JSON at line {error.lineno}: {error.msg}"
        ) from None
    programs = _object(data, "the top level", {"programs"})["programs"]
    if not isinstance(programs, dict) or not programs:
        raise ShaderSourceError("programs.json: programs must be a non-empty object")
    return Registry(
        {
            name: _variant(name, spec, programs)
            if isinstance(spec, dict) and "base" in spec
            else _program(name, spec)
            for name, spec in programs.items()
        }
    )
