// One casting layer's solid on a light's ray family, as bands of segment values
// (server/scene/shadow_scan.py: _bands): point light (z - zL)/t, directional z + v*tan(beta).
// o_color = (low, high, inside, 0); band_first (band_step.frag) finds where stretches start.
#include "lib/solids.glsl"
#include "lib/rays.glsl"

uniform int u_layer;
uniform int u_light_row;
uniform float u_light_z;   // point light height
uniform float u_tan;       // directional: tan(elevation)

out vec4 o_color;

bool sampleBand(int a, int j, out float lo, out float hi) {
    vec2 p = rayPoint(a, float(j));
    bool inside;
    float bottom;
    float top;
    solidAt(u_layer, u_light_row, p, inside, bottom, top);
    inside = inside && p.x >= 0.0 && p.y >= 0.0 && p.x <= float(u_canvas.x) && p.y <= float(u_canvas.y);
    float s = u_r0 + float(j) * u_h;
    if (u_parallel == 1) {
        float shift = (u_v0 + s) * u_tan;
        lo = bottom + shift;
        hi = top + shift;
    } else {
        inside = inside && s > 1e-9;
        float t = max(s, 1e-9);
        lo = (bottom - u_light_z) / t;
        hi = (top - u_light_z) / t;
    }
    return inside;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    float lo;
    float hi;
    bool inside = sampleBand(texel.y, texel.x, lo, hi);
    o_color = vec4(lo, hi, inside ? 1.0 : 0.0, 0.0);
}
