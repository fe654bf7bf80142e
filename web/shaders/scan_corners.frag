// Per ray sample, what a lookup corner there gives heights_lookup.frag (once per sample, in
// place of once per pixel and corner): G0 extended one sample past a segment's ends, the
// segment's start (samples; minus the opposite ray's exit position past the foot), and a
// code: ON_SEGMENT, ON_CARRY (the same through the opposite ray's carry), NO_SEGMENT (left
// out of the blend or walked), GRAZED_SEGMENT (walked). o_color = (value, start, code, 0).
#include "lib/corners.glsl"
#include "lib/rays.glsl"

uniform sampler2D u_scanned;  // (sum, event, position, alive) per sample
uniform sampler2D u_warp;     // (contribution, event, position, inside) per sample
uniform sampler2D u_field;    // (g, alpha) per sample
uniform sampler2D u_carry;    // polar: (integral to the first exit, exit position, grazed) per ray
uniform int u_full;           // polar with the foot on the layer: angles wrap, carry applies
uniform int u_rays;
uniform int u_samples;

out vec4 o_color;

const float GRAZED = -1e6;  // scan_warp.frag

int cornerValue(int a, int j, out float value, out float start) {
    value = 0.0;
    start = 0.0;
    int ja = j;
    float shift = 0.0;
    if (texelFetch(u_warp, ivec2(j, a), 0).w < 0.5) {
        if (j > 0 && texelFetch(u_warp, ivec2(j - 1, a), 0).w > 0.5) {
            ja = j - 1;
            shift = u_h * texelFetch(u_field, ivec2(j - 1, a), 0).x;
        } else if (j + 1 < u_samples && texelFetch(u_warp, ivec2(j + 1, a), 0).w > 0.5) {
            ja = j + 1;
            shift = -u_h * texelFetch(u_field, ivec2(j + 1, a), 0).x;
        } else {
            return NO_SEGMENT;
        }
    }
    vec4 s = texelFetch(u_scanned, ivec2(ja, a), 0);
    if (s.z < 0.5 * GRAZED) {
        return GRAZED_SEGMENT;
    }
    value = s.x + shift;
    start = s.z;
    if (u_full == 1 && s.w > 0.5) {
        int opposite = (a + u_rays / 2) % u_rays;
        vec4 carry = texelFetch(u_carry, ivec2(0, opposite), 0);
        if (carry.z > 0.5) {
            return GRAZED_SEGMENT;
        }
        value -= carry.x;
        start = -carry.y;
        return ON_CARRY;
    }
    return ON_SEGMENT;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    float value;
    float start;
    int code = cornerValue(texel.y, texel.x, value, start);
    o_color = vec4(value, start, float(code), 0.0);
}
