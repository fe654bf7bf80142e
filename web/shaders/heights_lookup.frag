// Heights of one layer for one light from the scanned rays (server/scene/scan.py:
// scan_heights): bilinear between the two nearest rays and samples, plus, for a polar
// family with the foot on the layer, the carry past the foot (minus the opposite ray's
// integral to its first exit). Where the four corners' segments start far apart (rays
// grazing an edge, restarts) the pixel takes the exact walk instead.
// Output (F0, F1, alpha, domain), into the heights atlas.
#include "lib/walk.glsl"
#include "lib/rays.glsl"

uniform vec2 u_origin;
uniform sampler2D u_scanned;  // (sum, started, start, alive) per sample
uniform sampler2D u_warp;     // (contribution, starts, start, inside) per sample
uniform sampler2D u_field;    // (g, alpha) per sample
uniform sampler2D u_carry;    // polar: (integral to the first exit, exit position) per ray
uniform int u_full;           // polar with the foot on the layer: angles wrap, carry applies
uniform float u_oversample;   // largest spread of the corners' segment starts (samples)
uniform int u_rays;
uniform int u_samples;

out vec4 o_color;

const float PI2 = 6.28318530717959;

// G0 and the segment start of sample (j, a), extended one sample past a segment's ends.
bool cornerValue(int a, int j, out float value, out float start) {
    value = 0.0;
    start = 0.0;
    if (j < 0 || j >= u_samples) {
        return false;
    }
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
            return false;
        }
    }
    vec4 s = texelFetch(u_scanned, ivec2(ja, a), 0);
    value = s.x + shift;
    start = s.z;
    if (u_full == 1 && s.w > 0.5) {
        vec4 carry = texelFetch(u_carry, ivec2(0, (a + u_rays / 2) % u_rays), 0);
        value -= carry.x;
        start = -carry.y;
    }
    return true;
}

float scannedHeight(vec2 p, vec2 field) {
    float af;
    float jf;
    if (u_parallel == 1) {
        af = (dot(p, u_ray_normal) - u_u0) / u_h;
        jf = (dot(p, u_ray_dir) - u_v0) / u_h;
    } else {
        vec2 offset = p - u_foot;
        float r = length(offset);
        float theta = r < 1e-6 ? atan(u_default_dir.y, u_default_dir.x) : atan(offset.y, offset.x);
        if (u_full == 1) {
            af = mod(theta, PI2) / u_dtheta;
        } else {
            float rel = mod(theta - u_theta0 + 0.5 * PI2, PI2) - 0.5 * PI2;
            af = rel / u_dtheta;
        }
        jf = (r - u_r0) / u_h;
    }
    jf = clamp(jf, 0.0, float(u_samples - 1));
    int j0 = min(int(floor(jf)), u_samples - 2);
    float fj = jf - float(j0);
    int a0 = int(floor(af));
    float fa = af - float(a0);
    int a1 = a0 + 1;
    if (u_full == 1) {
        a0 = ((a0 % u_rays) + u_rays) % u_rays;
        a1 = ((a1 % u_rays) + u_rays) % u_rays;
    } else {
        a0 = clamp(a0, 0, u_rays - 1);
        a1 = clamp(a1, 0, u_rays - 1);
    }
    float v00;
    float v01;
    float v10;
    float v11;
    float s00;
    float s01;
    float s10;
    float s11;
    bool ok = cornerValue(a0, j0, v00, s00) && cornerValue(a0, j0 + 1, v01, s01)
        && cornerValue(a1, j0, v10, s10) && cornerValue(a1, j0 + 1, v11, s11);
    float spread = max(max(s00, s01), max(s10, s11)) - min(min(s00, s01), min(s10, s11));
    if (!ok || !(spread <= u_oversample)) {
        return walkHeight(p, field);
    }
    float g0 = (1.0 - fa) * ((1.0 - fj) * v00 + fj * v01) + fa * ((1.0 - fj) * v10 + fj * v11);
    return -u_s0 * g0;
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    ShapeSample here = sampleShape(p);
    if (here.alpha <= 0.0) {
        o_color = vec4(0.0);
        return;
    }
    float f0 = here.alpha >= INSIDE ? scannedHeight(p, here.field) : 0.0;
    float f1 = f0 - u_s2 * here.thickness * u_size_px;
    o_color = vec4(f0, f1, here.alpha, here.alpha >= INSIDE ? 1.0 : 0.0);
}
