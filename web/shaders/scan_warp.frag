// Resample a layer on a ray family (server/scene/rayscan.py: Rays._scan_chunk, _starts,
// _grazes): per sample the trapezoid of N·e from the previous sample, or where a segment
// starts the piece from the alpha crossing (bisection, as the walk finds its exit).
// o_color = (contribution, event, position, inside): event 2 where a segment starts (at
// `position`, in samples), 1 where the ray grazes an edge unseen between samples (position
// GRAZED: lookups after it on the segment take the walk), else 0; o_field = (g, alpha).
#include "lib/shape.glsl"
#include "lib/rays.glsl"

const float INSIDE = 0.5;
const int BISECTIONS = 16;
const float GRAZE_PREFILTER = 0.25;  // rayscan.GRAZE_PREFILTER
const float GRAZE_MARGIN = 1e-3;     // rayscan.GRAZE_MARGIN
const int GOLDEN_STEPS = 16;
const float GRAZED = -1e6;

layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_field;

// The rare work of a sample, in one loop that only the samples needing it enter, one
// shape sample per step. The rasterisers run the code of both sides of an if, and a loop's
// body at least once even where no pixel of a block is in it (a loop nested in that body
// would run all its steps): so one loop, not one per search.
// - A segment start (the sample before is outside): bisection for the alpha crossing
//   between them, as the walk finds its exit, then (the last step) the field there.
// - A graze candidate (below 0.5 + GRAZE_PREFILTER and no higher than the inside sample
//   before it): whether it is the lowest of three inside samples and the ray comes within
//   GRAZE_MARGIN of 0.5 on the two steps around it (golden-section search for the minimum).
struct Rare {
    bool starts;
    float t;   // starts: the crossing, as a fraction of the step from j - 1
    float gb;  // starts: N·e at the crossing
    bool grazed;
};

Rare rareWork(Ray ray, int j, float here, float before) {
    Rare rare;
    rare.starts = before < INSIDE;
    bool candidate = !rare.starts && here <= before && here < INSIDE + GRAZE_PREFILTER;
    int steps = rare.starts ? BISECTIONS + 1 : (candidate ? GOLDEN_STEPS + 3 : 0);
    // the bisection's bracket, in fractions of the step from j - 1
    float below = 0.0;
    float above = 1.0;
    rare.gb = 0.0;
    // the golden-section search: step 0 the sample after; 1, 2 the first two points; then
    // one point per step
    float ratio = 0.6180339887498949;
    float lo = float(j - 1);
    float hi = float(j + 1);
    float c = hi - ratio * (hi - lo);
    float d = lo + ratio * (hi - lo);
    float fc = 1.0;
    float fd = 1.0;
    float lowest = here;
    for (int i = 0; i < steps; ++i) {
        if (!rare.starts && !candidate) {
            break;
        }
        bool left = fc < fd;  // the minimum lies in [lo, d]
        float at = float(j + 1);
        if (rare.starts) {
            at = float(j - 1) + 0.5 * (below + above);
        } else if (i == 1) {
            at = c;
        } else if (i == 2) {
            at = d;
        } else if (i > 2) {
            if (left) {
                hi = d;
                d = c;
                fd = fc;
                c = hi - ratio * (hi - lo);
                at = c;
            } else {
                lo = c;
                c = d;
                fc = fd;
                d = lo + ratio * (hi - lo);
                at = d;
            }
        }
        ShapeSample s = sampleShape(rayPoint(ray, at));
        float f = s.alpha;
        if (rare.starts) {
            float mid = 0.5 * (below + above);
            if (i == BISECTIONS) {
                rare.gb = dot(s.field, ray.dir);
            } else if (f >= INSIDE) {
                above = mid;
            } else {
                below = mid;
            }
        } else if (i == 0) {
            candidate = f >= INSIDE && here <= f;
        } else {
            lowest = min(lowest, f);
            if (i == 1 || (i > 2 && left)) {
                fc = f;
            } else {
                fd = f;
            }
        }
    }
    rare.t = 0.5 * (below + above);
    rare.grazed = candidate && lowest < INSIDE + GRAZE_MARGIN;
    return rare;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    int j = texel.x;
    Ray ray = rayAt(texel.y);
    vec2 e = ray.dir;
    ShapeSample here = sampleShape(rayPoint(ray, float(j)));
    float g = dot(here.field, e);
    bool inside = here.alpha >= INSIDE;
    o_field = vec4(g, here.alpha, 0.0, 0.0);
    float contribution = 0.0;
    float event = 0.0;
    float position = 0.0;
    if (inside) {
        if (j == 0) {
            event = 2.0;
        } else {
            ShapeSample before = sampleShape(rayPoint(ray, float(j - 1)));
            Rare rare = rareWork(ray, j, here.alpha, before.alpha);
            if (rare.starts) {
                contribution = (1.0 - rare.t) * u_h * 0.5 * (rare.gb + g);
                event = 2.0;
                position = float(j - 1) + rare.t;
            } else {
                contribution = 0.5 * u_h * (dot(before.field, e) + g);
                if (rare.grazed) {
                    event = 1.0;
                    position = GRAZED;
                }
            }
        }
    }
    o_color = vec4(contribution, event, position, inside ? 1.0 : 0.0);
}
