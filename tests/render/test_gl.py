"""moderngl on headless EGL: every program compiles, uniforms match the registry, errors are
located, and the pixel conventions of web/shaders/README.md hold."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from server.render.context import compile_assembled, compile_program, renderer_string
from server.render.glsl import Assembled, ShaderCompileError, assemble
from server.render.readback import read_rgba
from server.render.shaders import registry
from tests.render.broken import LOCATIONS, broken_sources

pytestmark = pytest.mark.gl

PROGRAMS = sorted(registry().programs)
# glGetActiveUniform type enums of the registry's types
GL_TYPES = {
    "float": 0x1406,
    "int": 0x1404,
    "bool": 0x8B56,
    "vec2": 0x8B50,
    "vec3": 0x8B51,
    "vec4": 0x8B52,
    "ivec2": 0x8B53,
    "ivec3": 0x8B54,
    "ivec4": 0x8B55,
    "mat2": 0x8B5A,
    "mat3": 0x8B5B,
    "mat4": 0x8B5C,
    "sampler2D": 0x8B5E,
}


def _asymmetric_image() -> np.ndarray:
    """2×3 RGBA whose only red pixel is row 0, col 0; green and blue encode col and row."""
    rows, cols = np.mgrid[0:2, 0:3]
    image = np.stack([np.zeros((2, 3)), 0.25 * cols, 0.5 * rows, np.ones((2, 3))], axis=-1)
    image[0, 0, 0] = 1.0
    return image.astype(np.float32)


def _run_pass(ctx: moderngl.Context, program: str, image: np.ndarray) -> moderngl.Framebuffer:
    """Draw ``program`` over a target of the image's size with ``image`` as u_source."""
    rows, cols = image.shape[:2]
    source = ctx.texture((cols, rows), 4, data=image.tobytes(), dtype="f4")  # no flip
    source.filter = (moderngl.NEAREST, moderngl.NEAREST)
    target = ctx.framebuffer(color_attachments=[ctx.texture((cols, rows), 4, dtype="f4")])
    prog = compile_program(ctx, program)
    prog["u_source"] = 0
    source.use(0)
    target.use()
    target.clear()
    ctx.vertex_array(prog, []).render(moderngl.TRIANGLES, vertices=3)
    return target


def test_gl_renderer_string_is_reported(gl_ctx: moderngl.Context) -> None:
    """The renderer in use is printed (llvmpipe in CI) and is not empty."""
    renderer = renderer_string(gl_ctx)
    print(f"GL renderer: {renderer}")  # noqa: T201 - shown with -s and in CI logs
    assert renderer.strip()


@pytest.mark.parametrize("program", PROGRAMS)
def test_gl_program_compiles_with_registered_uniforms(
    gl_ctx: moderngl.Context, program: str
) -> None:
    """Every active uniform is in programs.json with its type and at most its array length."""
    prog = compile_program(gl_ctx, program)
    spec = registry().program(program)
    active = {name: prog[name] for name in prog if isinstance(prog[name], moderngl.Uniform)}
    assert set(active) <= set(spec.uniforms), (
        f"not in programs.json: {set(active) - set(spec.uniforms)}"
    )
    for name, uniform in active.items():
        declared = spec.uniforms[name]
        assert isinstance(uniform, moderngl.Uniform)
        assert uniform.gl_type == GL_TYPES[declared.type], f"{name} is not a {declared.type}"
        assert 1 <= uniform.array_length <= (declared.array or 1), f"{name} array length"
    if dropped := sorted(set(spec.uniforms) - set(active)):
        print(f"{program}: optimised out by this compiler: {', '.join(dropped)}")  # noqa: T201


def _broken_pair(where: str) -> tuple[Assembled, Assembled]:
    sources = broken_sources(where)
    return assemble("main.vert", "gl33", sources), assemble("main.frag", "gl33", sources)


@pytest.mark.parametrize("where", sorted(LOCATIONS))
def test_gl_compile_error_names_the_file_and_line(gl_ctx: moderngl.Context, where: str) -> None:
    """Mesa's log is rewritten to file:line, in a lib file or in the main file after nested includes."""
    vertex, fragment = _broken_pair(where)
    with pytest.raises(ShaderCompileError) as caught:
        compile_assembled(gl_ctx, vertex, fragment, "broken")
    error = caught.value
    assert (error.program, error.stage, error.target) == ("broken", "fragment", "gl33")
    assert f"{LOCATIONS[where]}: error" in str(error)
    line = int(LOCATIONS[where].rsplit(":", 1)[1])
    assert f"> {line} | " in str(error)


def test_gl_link_error_is_a_shader_compile_error(gl_ctx: moderngl.Context) -> None:
    """A function declared but never defined fails at link time, reported as stage 'link'."""
    sources = {
        **broken_sources("lib"),
        "main.frag": "out vec4 o_color;\nfloat g();\nvoid main() { o_color = vec4(g()); }\n",
    }
    vertex, fragment = (
        assemble("main.vert", "gl33", sources),
        assemble("main.frag", "gl33", sources),
    )
    with pytest.raises(ShaderCompileError, match="program 'broken': link failed") as caught:
        compile_assembled(gl_ctx, vertex, fragment, "broken")
    assert caught.value.stage == "link"


def test_gl_present_then_read_rgba_gives_the_image_back(gl_ctx: moderngl.Context) -> None:
    """Upload unflipped, present, read_rgba: row 0 = top survives the round trip exactly."""
    image = _asymmetric_image()
    before = image.copy()
    result = read_rgba(_run_pass(gl_ctx, "present", image))
    assert result.dtype == np.float32 and result.shape == (2, 3, 4)
    np.testing.assert_array_equal(result, image)
    np.testing.assert_array_equal(image, before)


def test_gl_render_targets_keep_scene_row_i_in_texel_row_i(gl_ctx: moderngl.Context) -> None:
    """copy + a raw fbo.read (no flip): texel row i of a render target is scene row i.

    glReadPixels returns texel row 0 first, and the upload put image row 0 in texel row 0, so
    an intermediate target read raw equals the image; only `present` (and then read_rgba)
    turn rows over, for a framebuffer that is displayed with row 0 at the bottom.
    """
    image = _asymmetric_image()
    target = _run_pass(gl_ctx, "copy", image)
    raw = np.frombuffer(target.read(components=4, dtype="f4"), dtype=np.float32).reshape(2, 3, 4)
    np.testing.assert_array_equal(raw, image)
    np.testing.assert_array_equal(read_rgba(target), image[::-1])
