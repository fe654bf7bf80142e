// Receivers of one layer against one casting layer (shadow_scan._answer): 1 where the
// receiver's segment is blocked (blended with MAX over the casting layers), 0 elsewhere.
// The first NEAR_PX or so of the segment is marched exactly as visibility.frag marches it
// (its own line, steps of u_shadow_step, the casting layer from t = 0 or, on the receiver's
// own layer, from SELF_EXCLUSION_PX): there the nearest ray's samples, up to h/2 to the side
// and up to h along, decide terminators and contacts differently from the march. Beyond,
// the receiver's segment value is tested against the nearest ray's bands up to the last
// sample at least NEAR_PX before the receiver, and the march ends exactly there (no gap).
#include "lib/solids.glsl"
#include "lib/rays.glsl"
#include "lib/march.glsl"

uniform int u_receiver;
uniform int u_layer;        // the casting layer these bands belong to
uniform int u_light_row;
uniform float u_light_z;
uniform float u_tan;
uniform int u_rays;
uniform int u_samples;
uniform int u_wrap;          // polar: 1 for a full circle of rays, 0 for a sector from u_theta0
uniform float u_shadow_step; // the march's step (px)
uniform sampler2D u_bands;   // band_step.frag: (low, high, start, older) per sample

out vec4 o_color;

const float PI2 = 6.28318530717959;
const float SELF_EXCLUSION_PX = 1.0;
const float NEAR_PX = 2.0;
const int MAX_NEAR_STEPS = 64;
const int STRETCHES = 4;  // shadow_scan.STRETCHES

// The march of visibility.frag over [0, end] of the segment from (p, z) along e, rising by
// `slope` per px, against the casting layer.
bool nearHits(vec2 p, float z, vec2 e, float slope, float end) {
    float first = u_layer == u_receiver ? SELF_EXCLUSION_PX : 0.0;
    bool inA;
    float bottomA;
    float topA;
    solidAt(u_layer, u_light_row, p, inA, bottomA, topA);
    for (int s = 0; s < MAX_NEAR_STEPS; ++s) {
        float ta = float(s) * u_shadow_step;
        float tb = min(end, ta + u_shadow_step);
        if (tb <= ta) {
            break;
        }
        bool inB;
        float bottomB;
        float topB;
        solidAt(u_layer, u_light_row, p + tb * e, inB, bottomB, topB);
        if (ta >= first
            && pieceHits(inA, bottomA, topA, inB, bottomB, topB, z + ta * slope, z + tb * slope)) {
            return true;
        }
        inA = inB;
        bottomA = bottomB;
        topA = topB;
    }
    return false;
}

void main() {
    vec2 p = gl_FragCoord.xy;
    ivec2 texel = ivec2(p);
    vec4 own = texelFetch(u_heights, heightsGrid(u_receiver, u_light_row).origin + texel, 0);
    o_color = vec4(0.0);
    if (own.z <= 0.0) {
        return;
    }
    float z = layerBase(u_receiver, p) + own.x;
    float dist;
    float q;
    int a;
    vec2 e;
    float slope;
    float reach;
    if (u_parallel == 1) {
        a = int(floor((dot(p, u_ray_normal) - u_u0) / u_h + 0.5));
        float v = dot(p, u_ray_dir);
        dist = v - u_v0;
        q = z + v * u_tan;
        e = -u_ray_dir;
        slope = u_tan;
        reach = exitDistance(p, e, u_canvas);
    } else {
        vec2 offset = p - u_foot;
        dist = length(offset);
        if (dist < 1e-9) {
            return;
        }
        float theta = atan(offset.y, offset.x);
        if (u_wrap == 1) {
            a = int(floor(mod(theta, PI2) / u_dtheta + 0.5)) % u_rays;
        } else {
            float rel = mod(theta - u_theta0 + 0.5 * PI2, PI2) - 0.5 * PI2;
            a = int(floor(rel / u_dtheta + 0.5));
        }
        q = (z - u_light_z) / dist;
        e = -offset / dist;
        slope = (u_light_z - z) / dist;
        reach = min(dist, exitDistance(p, e, u_canvas));
    }
    a = clamp(a, 0, u_rays - 1);
    int j = min(int(ceil((dist - u_r0 - NEAR_PX) / u_h)) - 1, u_samples - 1);
    float end = j >= 0 ? min(reach, dist - (u_r0 + float(j) * u_h)) : reach;
    bool hit = nearHits(p, z, e, slope, end);
    // the latest STRETCHES stretches' bands, each from the sample before the next one's
    // start, then below the highest band of the stretches before them (shadow_scan._answer)
    for (int k = 0; k < STRETCHES; ++k) {
        if (j >= 0) {
            vec4 b = texelFetch(u_bands, ivec2(j, a), 0);
            hit = hit || (b.x <= q && q <= b.y);
            j = int(b.z) - 1;
        }
    }
    if (j >= 0) {
        hit = hit || q <= texelFetch(u_bands, ivec2(j, a), 0).w;
    }
    o_color = vec4(hit ? 1.0 : 0.0);
}
