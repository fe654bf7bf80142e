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

// A walk under way from `start` toward the light: its sums, where it stands, its steps so
// far, its exit's bisection (`bisection` steps of it done, -1 while inside; the bracket
// [lo, hi] of the exit, in fractions of a step past `pos`), and whether it has left the
// domain.
struct Walk {
    vec2 start;
    vec2 d;
    vec2 pos;
    float g0;
    float g1;
    float fPrev;
    float zPrev;
    int i;
    int bisection;
    float lo;
    float hi;
    bool exited;
};

// Iterations of walkStep past a walk's steps that its exit takes: the bisection, then the
// piece to the exit.
const int WALK_EXIT = BISECTIONS + 1;

// A walk from `start` (inside the domain, where the field is `field`), no step taken.
Walk walkFrom(vec2 start, vec2 field) {
    vec2 d = rayDirection(u_light_kind, u_light, start, u_default_dir);
    return Walk(start, d, start, 0.0, 0.0, dot(field, d), depthAt(start), 0, -1, 0.0, 1.0,
        false);
}

// One shape sample of `w`: while inside, the trapezoid of N·d to the next sample; where
// that sample is out of the domain, the exit's BISECTIONS steps on the bilinear alpha from
// the last sample inside, then the piece to the exit, and `exited`. One sample a call, so
// that a caller's loop runs one sample, not a bisection's worth, for the pixels of a block
// that do not walk (the rasterisers run a loop's body at least once, and a nested loop's at
// least once per step).
void walkStep(inout Walk w) {
    bool bisecting = w.bisection >= 0;
    bool piece = w.bisection == BISECTIONS;
    float mid = 0.5 * (w.lo + w.hi);
    // each step from the start itself, not from the last one: float32 sums of 0.25 px steps
    // drift by ~1e-4 px over a long walk, enough to flip a step that grazes an edge
    vec2 q = bisecting ? w.pos - mid * u_step * w.d : w.start - float(w.i + 1) * u_step * w.d;
    float a;
    float f = along(q, w.d, a);
    float z = 0.0;
    if (u_has_depth == 1) {
        z = depthAt(q);
    }
    if (piece) {
        float h = mid * u_step;
        w.g0 += h * 0.5 * (w.fPrev + f);
        if (u_has_depth == 1) {
            w.g1 += depthStep(w.zPrev, z, h);
        }
        w.exited = true;
    } else if (bisecting) {
        if (a >= INSIDE) {
            w.lo = mid;
        } else {
            w.hi = mid;
        }
        w.bisection += 1;
    } else if (a < INSIDE) {
        w.bisection = 0;
    } else {
        w.g0 += u_step * 0.5 * (w.fPrev + f);
        if (u_has_depth == 1) {
            w.g1 += depthStep(w.zPrev, z, u_step);
            w.zPrev = z;
        }
        w.pos = q;
        w.fPrev = f;
        w.i += 1;
    }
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
    for (int k = 0; k < (steps > 0 ? steps + WALK_EXIT : 0); ++k) {
        // w.i reaches `steps` only between samples inside (an exit keeps it)
        if (w.exited || w.i >= steps) {
            break;
        }
        walkStep(w);
    }
    return walkValue(w);
}

#endif
