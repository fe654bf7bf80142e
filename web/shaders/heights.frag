// Heights of one layer for one light by the exact walk (DESIGN §2; lib/walk.glsl).
// Output (F0, F1, alpha, domain) for the canvas pixel, into the heights atlas.
#include "lib/walk.glsl"

uniform vec2 u_origin;        // this target rectangle's corner in the atlas (pixels)

out vec4 o_color;

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    ShapeSample here = sampleShape(p);
    if (here.alpha <= 0.0) {
        o_color = vec4(0.0);
        return;
    }
    float f0 = here.alpha >= INSIDE ? walkHeight(p, here.field, u_max_steps) : 0.0;
    float f1 = f0 - u_s2 * here.thickness * u_size_px;
    o_color = vec4(f0, f1, here.alpha, here.alpha >= INSIDE ? 1.0 : 0.0);
}
