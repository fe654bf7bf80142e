"""Reading web/shaders and assembling registered programs (files, no GPU)."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.render.glsl import TARGETS, ShaderSourceError
from server.render.shaders import SHADER_ROOT, program_source, read_sources, registry

PROGRAMS = sorted(registry().programs)


def test_shader_root_is_web_shaders() -> None:
    """SHADER_ROOT is this checkout's web/shaders, with programs.json in it."""
    assert SHADER_ROOT.parts[-2:] == ("web", "shaders")
    assert (SHADER_ROOT / "programs.json").is_file()


def test_read_sources_reads_stages_and_lib_files(tmp_path: Path) -> None:
    """Top-level .vert/.frag and lib/*.glsl, by POSIX relative path; nothing else."""
    (tmp_path / "lib").mkdir()
    for name in ("a.vert", "b.frag", "lib/c.glsl", "notes.txt", "lib/d.frag"):
        (tmp_path / name).write_text(f"// {name}\n", encoding="utf-8")
    sources = read_sources(tmp_path)
    assert sources == {n: f"// {n}\n" for n in ("a.vert", "b.frag", "lib/c.glsl")}


def test_registry_names_only_files_that_exist() -> None:
    """Every file that programs.json names is in web/shaders."""
    assert registry().files() <= set(read_sources())


def test_registry_rejects_a_missing_file(tmp_path: Path) -> None:
    """A registry naming a file that is not there is an error naming the file."""
    text = '{"programs": {"p": {"vertex": "p.vert", "fragment": "p.frag", "uniforms": {}}}}'
    (tmp_path / "programs.json").write_text(text, encoding="utf-8")
    (tmp_path / "p.vert").write_text("void main() {}\n", encoding="utf-8")
    with pytest.raises(ShaderSourceError, match=r"missing file\(s\): p.frag"):
        registry(tmp_path)


@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize("program", PROGRAMS)
def test_program_source_assembles_every_registered_program(program: str, target: str) -> None:
    """Both stages of every program assemble for both targets, main file first in the table."""
    spec = registry().program(program)
    for stage, name in (("vertex", spec.vertex), ("fragment", spec.fragment)):
        assembled = program_source(program, stage, target)  # type: ignore[arg-type]
        assert assembled.table[0] == name
        assert assembled.text.startswith("#version ")


def test_program_source_unknown_program_is_an_error() -> None:
    """Only registered programs are assembled."""
    with pytest.raises(ShaderSourceError, match="unknown program 'nope'"):
        program_source("nope", "fragment", "webgl2")
