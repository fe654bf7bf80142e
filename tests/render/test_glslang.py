"""glslangValidator accepts every webgl2 stage, and its error locations map back to files."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from server.render.glsl import assemble, format_compile_error
from server.render.shaders import program_source, registry
from tests.render.broken import LOCATIONS, broken_sources

GLSLANG = shutil.which("glslangValidator")
if GLSLANG is None and os.environ.get("CI"):
    # CI installs glslang-tools (scripts/system-deps.sh): missing there is a failure, not a skip
    raise RuntimeError("glslangValidator is missing in CI")
pytestmark = pytest.mark.skipif(
    GLSLANG is None,
    reason="glslangValidator is not on PATH (apt-get install glslang-tools; scripts/system-deps.sh)",
)
STAGES = {"vertex": "vert", "fragment": "frag"}
PROGRAMS = sorted(registry().programs)


def _validate(text: str, stage: str) -> subprocess.CompletedProcess[str]:
    """Run ``glslangValidator --stdin -S <vert|frag>`` on ``text`` (GLSL ES from its #version)."""
    assert GLSLANG is not None
    return subprocess.run(
        [GLSLANG, "--stdin", "-S", STAGES[stage]],
        input=text,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize("stage", sorted(STAGES))
@pytest.mark.parametrize("program", PROGRAMS)
def test_glslang_accepts_every_webgl2_stage(program: str, stage: str) -> None:
    """Each registered program's webgl2 stage is valid GLSL ES 3.00."""
    assembled = program_source(program, stage, "webgl2")  # type: ignore[arg-type]
    result = _validate(assembled.text, stage)
    log = result.stdout + result.stderr
    assert result.returncode == 0, format_compile_error(log, assembled, stage, program)


@pytest.mark.parametrize("where", sorted(LOCATIONS))
def test_glslang_error_maps_to_the_file_and_line(where: str) -> None:
    """glslang's string:line for the deliberate error becomes lib or main file:line."""
    assembled = assemble("main.frag", "webgl2", broken_sources(where))
    result = _validate(assembled.text, "fragment")
    assert result.returncode != 0
    message = format_compile_error(result.stdout + result.stderr, assembled, "fragment", "broken")
    assert f"{LOCATIONS[where]}: error" in message


def test_glslang_accepts_the_broken_programs_vertex_stage() -> None:
    """The deliberate-error program is otherwise valid: its vertex stage passes."""
    assembled = assemble("main.vert", "webgl2", broken_sources("lib"))
    assert _validate(assembled.text, "vertex").returncode == 0
