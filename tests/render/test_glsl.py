"""The pure GLSL assembler: preludes, includes, #line numbering, forbidden tokens, errors, registry."""

from __future__ import annotations

import json

import pytest

from server.render.glsl import (
    MAX_INCLUDE_DEPTH,
    Assembled,
    ShaderSourceError,
    assemble,
    format_compile_error,
)
from server.render.registry import load_registry

NESTED = {
    "main.frag": 'out vec4 o_color;\n#include "lib/a.glsl"\nvoid main() { o_color = vec4(a()); }\n',
    "lib/a.glsl": '// a\n#include "lib/b.glsl"\nfloat a() { return b(); }\n',
    "lib/b.glsl": "float b() { return 1.0; }\n",
}


def _body(assembled: Assembled) -> list[str]:
    """The assembled lines after the prelude's closing ``#line 1 0``."""
    lines = assembled.text.splitlines()
    return lines[lines.index("#line 1 0") + 1 :]


def test_assemble_webgl2_prelude_comes_first() -> None:
    """webgl2 starts with #version 300 es, then precision, the target define and #line 1 0."""
    lines = assemble("main.frag", "webgl2", NESTED).text.splitlines()
    assert lines[:6] == [
        "#version 300 es",
        "precision highp float;",
        "precision highp int;",
        "precision highp sampler2D;",
        "#define TARGET_WEBGL2 1",
        "#line 1 0",
    ]


def test_assemble_gl33_prelude_comes_first() -> None:
    """gl33 starts with #version 330 core, the target define and #line 1 0, and sets no precision."""
    text = assemble("main.frag", "gl33", NESTED).text
    assert text.splitlines()[:3] == ["#version 330 core", "#define TARGET_GL33 1", "#line 1 0"]
    assert "precision" not in text


def test_assemble_numbers_nested_includes() -> None:
    """main -> a -> b: each file gets its number; after each include the parent's next line follows."""
    assembled = assemble("main.frag", "gl33", NESTED)
    assert assembled.table == ["main.frag", "lib/a.glsl", "lib/b.glsl"]
    assert _body(assembled) == [
        "out vec4 o_color;",
        "#line 1 1",
        "// a",
        "#line 1 2",
        "float b() { return 1.0; }",
        "#line 3 1",
        "float a() { return b(); }",
        "#line 3 0",
        "void main() { o_color = vec4(a()); }",
    ]


def test_assemble_keeps_each_original_body() -> None:
    """bodies[n] is the unmodified text of table[n], for numbered source in errors."""
    assembled = assemble("main.frag", "gl33", NESTED)
    assert assembled.bodies == [NESTED[name] for name in assembled.table]
    assert (assembled.name, assembled.target) == ("main.frag", "gl33")


def test_assemble_includes_each_file_once() -> None:
    """A file included twice (directly and through another) appears once; the repeat is a comment."""
    sources = {**NESTED, "main.frag": '#include "lib/b.glsl"\n#include "lib/a.glsl"\n'}
    assembled = assemble("main.frag", "gl33", sources)
    assert assembled.text.count("float b()") == 1
    assert assembled.table == ["main.frag", "lib/b.glsl", "lib/a.glsl"]
    assert "// lib/b.glsl: included above" in _body(assembled)


def test_assemble_ignores_includes_in_comments() -> None:
    """An #include inside a // or /* */ comment is left alone."""
    sources = {"main.frag": '// #include "lib/none.glsl"\n/*\n#include "lib/none.glsl"\n*/\n'}
    assembled = assemble("main.frag", "gl33", sources)
    assert assembled.table == ["main.frag"]
    # and the text leaves none for moderngl's own include expansion to trip over
    assert "#include" not in assembled.text
    assert _body(assembled) == sources["main.frag"].replace("#include", "# include").splitlines()


def test_assemble_accepts_leading_whitespace_before_include() -> None:
    """An indented include is an include."""
    sources = {"main.frag": '  #include "lib/b.glsl"\n', "lib/b.glsl": "float b();\n"}
    assert assemble("main.frag", "gl33", sources).table == ["main.frag", "lib/b.glsl"]


def test_assemble_unknown_target_is_an_error() -> None:
    """Only webgl2 and gl33 exist."""
    with pytest.raises(ShaderSourceError, match="unknown target 'gles2'"):
        assemble("main.frag", "gles2", NESTED)


def test_assemble_unknown_main_file_is_an_error() -> None:
    """The main file must be among the sources."""
    with pytest.raises(ShaderSourceError, match="unknown shader file 'nope.frag'"):
        assemble("nope.frag", "gl33", NESTED)


def test_assemble_unknown_include_names_file_and_line() -> None:
    """An include of a file that does not exist names the including file:line."""
    sources = {**NESTED, "lib/a.glsl": '// a\n#include "lib/nope.glsl"\n'}
    with pytest.raises(ShaderSourceError, match='lib/a.glsl:2: unknown include "lib/nope.glsl"'):
        assemble("main.frag", "gl33", sources)


@pytest.mark.parametrize(
    "line", ["#include <lib/b.glsl>", '#include "b.glsl"', '#include "lib/b.glsl" x', "#include"]
)
def test_assemble_malformed_include_is_an_error(line: str) -> None:
    """Only the form #include "lib/<name>.glsl" is accepted."""
    with pytest.raises(ShaderSourceError, match="main.frag:1: malformed include"):
        assemble("main.frag", "gl33", {"main.frag": line + "\n", "lib/b.glsl": ""})


def test_assemble_cycle_error_names_the_chain() -> None:
    """a -> b -> a is reported with the whole chain and the line that closes it."""
    sources = {**NESTED, "lib/b.glsl": '#include "lib/a.glsl"\n'}
    chain = "main.frag -> lib/a.glsl -> lib/b.glsl -> lib/a.glsl"
    with pytest.raises(ShaderSourceError, match=f"lib/b.glsl:1: include cycle: {chain}"):
        assemble("main.frag", "gl33", sources)


def _chain(depth: int) -> dict[str, str]:
    """main.frag including lib/l1 ... lib/l<depth>, each including the next."""
    sources = {"main.frag": '#include "lib/l1.glsl"\n'}
    for k in range(1, depth + 1):
        sources[f"lib/l{k}.glsl"] = f'#include "lib/l{k + 1}.glsl"\n' if k < depth else "\n"
    return sources


def test_assemble_allows_includes_as_deep_as_the_cap() -> None:
    """Sixteen nested includes assemble."""
    assert len(assemble("main.frag", "gl33", _chain(MAX_INCLUDE_DEPTH)).table) == 17


def test_assemble_refuses_includes_deeper_than_the_cap() -> None:
    """A seventeenth nested include is an error naming the chain."""
    with pytest.raises(
        ShaderSourceError, match=r"lib/l16.glsl:1: includes nest deeper than 16: main"
    ):
        assemble("main.frag", "gl33", _chain(MAX_INCLUDE_DEPTH + 1))


@pytest.mark.parametrize(
    ("line", "token"),
    [
        ("#version 330 core", "#version"),
        ("precision highp float;", "precision"),
        ("void main() { gl_FragColor = vec4(1.0); }", "gl_FragColor"),
        ("vec4 c = texture2D(u_source, v_uv);", "texture2D"),
        ("attribute vec2 a_position;", "attribute"),
        ("varying vec2 v_uv;", "varying"),
        ("double d = 1.0;", "double"),
        ("noperspective out vec2 v_uv;", "noperspective"),
        ("#extension GL_OES_standard_derivatives : enable", "#extension"),
        ("#line 3", "#line"),
    ],
)
def test_assemble_rejects_forbidden_token(line: str, token: str) -> None:
    """Each target-specific or non-portable token is an error naming file:line and the token."""
    sources = {**NESTED, "lib/b.glsl": "float b() { return 1.0; }\n" + line + "\n"}
    with pytest.raises(ShaderSourceError, match=f"lib/b.glsl:2: `{token}` is not allowed"):
        assemble("main.frag", "gl33", sources)


def test_assemble_rejects_forbidden_token_in_main_file() -> None:
    """The main file is checked too."""
    with pytest.raises(ShaderSourceError, match="main.frag:1: `texture2D`"):
        assemble("main.frag", "gl33", {"main.frag": "vec4 c = texture2D(s, p);\n"})


def test_assemble_allows_forbidden_words_in_comments_and_identifiers() -> None:
    """Comments and longer identifiers (doubled, my_varying) do not trip the check."""
    text = (
        "// no texture2D, no gl_FragColor\n/* varying\n   #version */\nfloat doubled, my_varying;\n"
    )
    assert _body(assemble("main.frag", "gl33", {"main.frag": text})) == text.splitlines()


# a main file and an included library whose line 3 holds the error
FAILING = assemble(
    "main.frag",
    "gl33",
    {
        "main.frag": '#include "lib/x.glsl"\nout vec4 o_color;\nvoid main() { o_color = vec4(f()); }\n',
        "lib/x.glsl": "// x\n\nfloat f() { return foo; }\n",
    },
)


def test_format_compile_error_rewrites_mesa_locations() -> None:
    """Mesa's string:line(col) becomes file:line, with the source around it and a caret at col."""
    log = "1:3(20): error: `foo' undeclared\n1:3(13): error: `return' with wrong type error"
    message = format_compile_error(log, FAILING, "fragment", "demo")
    assert "lib/x.glsl:3: error: `foo' undeclared" in message
    assert "> 3 | float f() { return foo; }" in message
    assert "    |                    ^" in message


def test_format_compile_error_rewrites_glslang_locations() -> None:
    """glslang's ERROR: string:line becomes file:line: error:, with numbered source."""
    log = "ERROR: 1:3: 'foo' : undeclared identifier\nERROR: 1 compilation errors.  No code generated."
    message = format_compile_error(log, FAILING, "fragment", "demo")
    assert "lib/x.glsl:3: error: 'foo' : undeclared identifier" in message
    assert "ERROR: 1 compilation errors.  No code generated." in message
    assert "> 3 | float f() { return foo; }" in message


def test_format_compile_error_rewrites_main_file_locations() -> None:
    """Source string 0 is the main file."""
    message = format_compile_error("0:3(1): error: bad", FAILING, "fragment", "demo")
    assert "main.frag:3: error: bad" in message
    assert "> 3 | void main() { o_color = vec4(f()); }" in message


def test_format_compile_error_names_program_stage_and_target() -> None:
    """The first line says which program, stage and target failed."""
    message = format_compile_error("0:1(1): error: x", FAILING, "fragment", "demo")
    assert message.splitlines()[0] == "program 'demo': fragment shader (gl33) failed to compile"


def test_format_compile_error_shows_six_lines_either_side() -> None:
    """Lines 4..16 are shown around an error on line 10 of a 20-line file."""
    body = "".join(f"// line {k}\n" for k in range(1, 21))
    assembled = assemble("main.frag", "gl33", {"main.frag": body})
    message = format_compile_error("ERROR: 0:10: 'x' : y", assembled, "fragment", "demo")
    shown = [line for line in message.splitlines() if "| // line" in line]
    assert [int(line.rsplit(" ", 1)[1]) for line in shown] == list(range(4, 17))
    assert "> 10 | // line 10" in message


def test_format_compile_error_keeps_lines_it_cannot_place() -> None:
    """Lines without a location, or naming an unknown source string, are kept as they are."""
    log = "error: unresolved reference to function `g'\n7:2(1): error: stray"
    message = format_compile_error(log, FAILING, "fragment", "demo")
    assert message.splitlines()[1:] == log.splitlines()


def _registry_text(**changes: object) -> str:
    program: dict[str, object] = {
        "vertex": "fullscreen.vert",
        "fragment": "copy.frag",
        "uniforms": {"u_source": {"type": "sampler2D", "unit": "texture"}},
    }
    program.update(changes)
    return json.dumps({"programs": {"copy": program}})


def test_load_registry_reads_programs_and_uniforms() -> None:
    """A valid registry gives each program's files and uniforms."""
    registry = load_registry(_registry_text())
    spec = registry.program("copy")
    assert (spec.vertex, spec.fragment) == ("fullscreen.vert", "copy.frag")
    assert spec.file("fragment") == "copy.frag"
    assert spec.uniforms["u_source"].type == "sampler2D"
    assert registry.files() == {"fullscreen.vert", "copy.frag"}


def test_load_registry_reads_descriptions_and_array_lengths() -> None:
    """The optional program description and uniform array length are kept."""
    uniforms = {"u_z": {"type": "float", "unit": "px", "array": 8}}
    spec = load_registry(_registry_text(description="Copy.", uniforms=uniforms)).program("copy")
    assert spec.description == "Copy."
    assert (spec.uniforms["u_z"].array, spec.uniforms["u_z"].unit) == (8, "px")


def test_registry_unknown_program_is_an_error() -> None:
    """Asking for a program that is not registered names the known ones."""
    with pytest.raises(ShaderSourceError, match="unknown program 'nope'; registered: copy"):
        load_registry(_registry_text()).program("nope")


def _with_variant(variant: object) -> str:
    data = json.loads(_registry_text())
    data["programs"]["copy_one"] = variant
    return json.dumps(data)


def test_a_variant_is_its_base_compiled_with_defines() -> None:
    """A variant takes its base's files and uniforms; its defines come right after the
    prelude, before ``#line 1 0``, so compiler messages keep their file:line."""
    registry = load_registry(_with_variant({"base": "copy", "defines": {"LOOP": 1}}))
    spec = registry.program("copy_one")
    assert (spec.vertex, spec.fragment, dict(spec.defines)) == (
        "fullscreen.vert",
        "copy.frag",
        {"LOOP": 1},
    )
    assert spec.uniforms == registry.program("copy").uniforms
    sources = {"copy.frag": "out vec4 o_color;\nvoid main() { o_color = vec4(LOOP); }\n"}
    text = assemble("copy.frag", "gl33", sources, spec.defines).text
    assert text.splitlines()[:4] == [
        "#version 330 core",
        "#define TARGET_GL33 1",
        "#define LOOP 1",
        "#line 1 0",
    ]


@pytest.mark.parametrize(
    ("variant", "match"),
    [
        ({"base": "nope", "defines": {"A": 1}}, "base 'nope' must name a program"),
        ({"base": "copy", "defines": {}}, "defines must be a non-empty object"),
        ({"base": "copy", "defines": {"lower": 1}}, "defines.lower must be an UPPER_SNAKE"),
        ({"base": "copy", "defines": {"A": "1"}}, "integer value"),
        ({"base": "copy"}, "copy_one lacks defines"),
        ({"base": "copy", "defines": {"A": 1}, "vertex": "x.vert"}, "unknown key"),
    ],
)
def test_bad_variants_are_errors_naming_the_key(variant: object, match: str) -> None:
    with pytest.raises(ShaderSourceError, match=match):
        load_registry(_with_variant(variant))


def test_a_variant_of_a_variant_is_refused() -> None:
    data = json.loads(_with_variant({"base": "copy", "defines": {"A": 1}}))
    data["programs"]["copy_two"] = {"base": "copy_one", "defines": {"A": 2}}
    with pytest.raises(ShaderSourceError, match="copy_one' must name a program that is no"):
        load_registry(json.dumps(data))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{", "invalid JSON at line 1"),
        ("[]", "the top level must be an object"),
        ("{}", "the top level lacks programs"),
        ('{"programs": {}, "x": 1}', "unknown key"),
        ('{"programs": {}}', "programs must be a non-empty object"),
        ('{"programs": {"Copy": {}}}', "program name 'Copy'"),
        (_registry_text(vertex=None), r"programs.copy.vertex must be a non-empty string"),
        (_registry_text(vertex="copy.frag"), r"programs.copy.vertex 'copy.frag' must match"),
        (_registry_text(fragment="lib/x.frag"), r"programs.copy.fragment 'lib/x.frag' must match"),
        (_registry_text(extra=1), "programs.copy has unknown key"),
        (_registry_text(uniforms=[]), "programs.copy.uniforms must be an object"),
        (_registry_text(uniforms={"source": {"type": "float", "unit": "px"}}), "start with u_"),
        (_registry_text(uniforms={"u_x": {"type": "float"}}), "u_x lacks unit"),
        (_registry_text(uniforms={"u_x": {"type": "float", "unit": ""}}), "u_x.unit must be"),
        (
            _registry_text(uniforms={"u_x": {"type": "sampler3D", "unit": "t"}}),
            "'sampler3D' is not one of",
        ),
        (
            _registry_text(uniforms={"u_x": {"type": "float", "unit": "-", "array": 0}}),
            "u_x.array must be a positive integer",
        ),
        (
            _registry_text(uniforms={"u_x": {"type": "float", "unit": "-", "array": True}}),
            "u_x.array must be",
        ),
        (_registry_text(description=""), "programs.copy.description must be a non-empty string"),
    ],
)
def test_load_registry_rejects_invalid_text(text: str, match: str) -> None:
    """Each way of breaking programs.json is an error naming the key path."""
    with pytest.raises(ShaderSourceError, match=match):
        load_registry(text)
