// The exact walk of DESIGN §2 for one pixel (server/scene/heights.py): from p toward the
// light until the walk leaves the domain, trapezoidal N·d and q_n(dZ/ds), the exit found by
// bisection on the bilinear alpha. Used by heights.frag, and by heights_lookup.frag for the
// pixels the scan cannot serve.
#ifndef LIB_WALK_GLSL
#define LIB_WALK_GLSL

#include "lib/shape.glsl"
#include "lib/depth.glsl"
#include "lib/lights.glsl"

uniform int u_light_kind;
uniform vec3 u_light;         // point: position; directional: unit direction toward it
uniform vec2 u_default_dir;   // ray direction where the light gives none
uniform float u_step;         // march step (px)
uniform int u_max_steps;
uniform float u_s0;
uniform float u_s1;
uniform float u_s2;
uniform float u_n;            // quantisation of dZ/ds (0 = none)

const float INSIDE = 0.5;
const int BISECTIONS = 18;

float quantise(float slope) {
    return u_n > 0.0 ? floor(u_n * slope + 0.5) / u_n : slope;
}

float depthStep(float zNear, float zFar, float len) {
    return len > 1e-12 ? quantise((zNear - zFar) / len) * len : 0.0;
}

// WALK_DEPTH 0 (a variant for layers without depth): no depth lookups compiled, since the
// rasterisers run the code of every branch, and a depth lookup costs 20 fetches
#ifndef WALK_DEPTH
#define WALK_DEPTH 1
#endif

float depthAt(vec2 p) {
#if WALK_DEPTH == 1
    if (u_has_depth == 1) {
        return depthAtLocal(toLocal(p));
    }
#endif
    return 0.0;
}

float along(vec2 p, vec2 d, out float alpha) {
    ShapeSample s = sampleShape(p);
    alpha = s.alpha;
    return dot(s.field, d);
}

float exitFraction(vec2 pos, vec2 d) {
    float lo = 0.0;
    float hi = 1.0;
    // a bound the compiler cannot fold, so the loop is not unrolled: where no pixel of a
    // block exits, the rasterisers run one step of it (its body), not BISECTIONS
    int bisections = BISECTIONS + min(u_max_steps, 0);
    for (int i = 0; i < bisections; ++i) {
        float mid = 0.5 * (lo + hi);
        float a;
        along(pos - mid * u_step * d, d, a);
        if (a >= INSIDE) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5 * (lo + hi);
}

// A walk under way from `start` toward the light: its sums, where it stands, its steps so
// far, and whether it has left the domain.
struct Walk {
    vec2 start;
    vec2 d;
    vec2 pos;
    float g0;
    float g1;
    float fPrev;
    float zPrev;
    int i;
    bool exited;
};

// A walk from `start` (inside the domain, where the field is `field`), no step taken.
Walk walkFrom(vec2 start, vec2 field) {
    vec2 d = rayDirection(u_light_kind, u_light, start, u_default_dir);
    return Walk(start, d, start, 0.0, 0.0, dot(field, d), depthAt(start), 0, false);
}

// One step of `w`: the trapezoid of N·d to the next sample, or, where that sample is out
// of the domain, the piece to the exit (bisection), and `exited`.
void walkStep(inout Walk w) {
    // each step from the start itself, not from the last one: float32 sums of 0.25 px steps
    // drift by ~1e-4 px over a long walk, enough to flip a step that grazes an edge
    vec2 q = w.start - float(w.i + 1) * u_step * w.d;
    float a;
    float f = along(q, w.d, a);
    if (a < INSIDE) {
        float h = exitFraction(w.pos, w.d) * u_step;
        vec2 b = w.pos - h * w.d;
        float ab;
        w.g0 += h * 0.5 * (w.fPrev + along(b, w.d, ab));
        if (u_has_depth == 1) {
            w.g1 += depthStep(w.zPrev, depthAt(b), h);
        }
        w.exited = true;
        return;
    }
    w.g0 += u_step * 0.5 * (w.fPrev + f);
    if (u_has_depth == 1) {
        float z = depthAt(q);
        w.g1 += depthStep(w.zPrev, z, u_step);
        w.zPrev = z;
    }
    w.pos = q;
    w.fPrev = f;
    w.i += 1;
}

// -s0*G0 + s1*G1 so far.
float walkValue(Walk w) {
    return -u_s0 * w.g0 + u_s1 * w.g1;
}

// -s0*G0 + s1*G1 at a pixel inside the domain whose field there is `field`, in at most
// `steps` steps (u_max_steps; 0 for pixels a caller does not walk, so that they do not keep
// a block in the loop where the rasteriser runs masked-out pixels along).
float walkHeight(vec2 p, vec2 field, int steps) {
    Walk w = walkFrom(p, field);
    for (int i = 0; i < steps; ++i) {
        walkStep(w);
        if (w.exited) {
            break;
        }
    }
    return walkValue(w);
}

#endif
