"""A tiny program with one deliberate error at a known line, in a library file or the main file.

Shared by the moderngl (test_gl) and glslangValidator (test_glslang) checks, so that the
``#line`` numbering is pinned under both compilers. The main file includes a library that
includes another, and a second library that repeats that include (pragma-once), so the
numbering after a nested include is exercised too.
"""

from __future__ import annotations

VERTEX = """\
void main() {
    vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
"""
INNER = """\
#ifndef LIB_INNER_GLSL
#define LIB_INNER_GLSL
float inner() { return 1.0; }
#endif
"""
FINE = """\
#ifndef LIB_FINE_GLSL
#define LIB_FINE_GLSL
#include "lib/inner.glsl"
float fine() { return inner(); }
#endif
"""
_BROKEN = """\
#ifndef LIB_BROKEN_GLSL
#define LIB_BROKEN_GLSL
#include "lib/inner.glsl"
float broken() { return %s; }
#endif
"""
_MAIN = """\
// Deliberately broken program for the error-location tests.
#include "lib/fine.glsl"
#include "lib/broken.glsl"
out vec4 o_color;
void main() { o_color = vec4(fine() + broken()) + %s; }
"""
# Both are type errors under GLSL ES 3.00 and GLSL 3.30 alike.
LOCATIONS = {"lib": "lib/broken.glsl:4", "main": "main.frag:5"}


def broken_sources(where: str) -> dict[str, str]:
    """Sources whose only error is at ``LOCATIONS[where]`` ("lib" or "main")."""
    good, bad = "inner()", "vec2(1.0)"
    return {
        "main.vert": VERTEX,
        "main.frag": _MAIN % (bad if where == "main" else "vec4(0.0)"),
        "lib/inner.glsl": INNER,
        "lib/fine.glsl": FINE,
        "lib/broken.glsl": _BROKEN % (bad if where == "lib" else good),
    }
