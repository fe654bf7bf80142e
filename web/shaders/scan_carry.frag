// Per polar ray: the integral of N·e from the foot to the ray's first exit, where that exit
// is, and whether the ray grazed an edge on the way (server/scene/scan.py,
// rayscan.first_exit_integral). The scanned .w is "every sample so far inside", monotone
// along the ray, so the last such sample is found by bisection.
#include "lib/shape.glsl"
#include "lib/rays.glsl"
#include "lib/rows.glsl"

const float INSIDE = 0.5;
const int BISECTIONS = 16;
const float GRAZED = -1e6;  // scan_warp.frag

uniform sampler2D u_scanned;   // (sum, event, position, alive) per sample
uniform sampler2D u_field;     // (g, alpha) per sample
uniform int u_samples;

out vec4 o_color;

void main() {
    int a = int(gl_FragCoord.y);
    int samples = min(u_samples, rowEnd(a));  // the ray's samples past its end are not drawn
    if (texelFetch(u_scanned, ivec2(0, a), 0).w < 0.5) {
        o_color = vec4(0.0);
        return;
    }
    int lo = 0;              // alive
    int hi = samples;        // not alive (or past the end)
    for (int i = 0; i < 24; ++i) {
        if (hi - lo <= 1) {
            break;
        }
        int mid = (lo + hi) / 2;
        if (texelFetch(u_scanned, ivec2(mid, a), 0).w > 0.5) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    vec2 e = rayDir(a);
    float tlo = 0.0;
    float thi = 1.0;
    for (int i = 0; i < BISECTIONS; ++i) {
        float mid = 0.5 * (tlo + thi);
        if (sampleShape(rayPoint(a, float(lo) + mid)).alpha >= INSIDE) {
            tlo = mid;
        } else {
            thi = mid;
        }
    }
    float t = 0.5 * (tlo + thi);
    float gb = dot(sampleShape(rayPoint(a, float(lo) + t)).field, e);
    float gl = texelFetch(u_field, ivec2(lo, a), 0).x;
    vec4 last = texelFetch(u_scanned, ivec2(lo, a), 0);
    float total = last.x + t * u_h * 0.5 * (gl + gb);
    // a graze on the way makes the exit uncertain: the lookups that carry it take the walk
    o_color = vec4(total, float(lo) + t, last.z < 0.5 * GRAZED ? 1.0 : 0.0, 1.0);
}
