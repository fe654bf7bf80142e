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

float alphaAt(Ray ray, float j) {
    return sampleShape(rayPoint(ray, j)).alpha;
}

// Whether sample j, below 0.5 + GRAZE_PREFILTER and no higher than the inside sample before
// it, is the lowest of three inside samples and has the ray come within GRAZE_MARGIN of 0.5
// on the two steps around it (golden-section search for the minimum). One alpha per loop
// step, and no lane stays in the loop unless it is a candidate (llvmpipe still runs one
// step: it runs the code of every branch and loop step, taken or not).
bool grazes(Ray ray, int j, float here, float before) {
    bool candidate = before >= INSIDE && here <= before && here < INSIDE + GRAZE_PREFILTER;
    float ratio = 0.6180339887498949;
    float lo = float(j - 1);
    float hi = float(j + 1);
    float c = hi - ratio * (hi - lo);
    float d = lo + ratio * (hi - lo);
    float fc = 1.0;
    float fd = 1.0;
    float lowest = here;
    // step 0: the sample after; 1, 2: the first two points; then one point per step
    for (int i = 0; i < GOLDEN_STEPS + 3; ++i) {
        if (!candidate) {
            break;
        }
        bool left = fc < fd;  // the minimum lies in [lo, d]
        float at = float(j + 1);
        if (i == 1) {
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
        float f = alphaAt(ray, at);
        if (i == 0) {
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
    return candidate && lowest < INSIDE + GRAZE_MARGIN;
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
            if (before.alpha >= INSIDE) {
                contribution = 0.5 * u_h * (dot(before.field, e) + g);
                if (grazes(ray, j, here.alpha, before.alpha)) {
                    event = 1.0;
                    position = GRAZED;
                }
            }
            // a segment start: the bisection, then (its last step) the field at the
            // crossing, in one loop that only starting samples are in. The rasterisers run
            // the code of both sides of an if, and a loop's body at least once even where
            // no pixel is in it: a loop nested in that body would run all its steps.
            int steps = before.alpha < INSIDE ? BISECTIONS + 1 : 0;
            float lo = 0.0;
            float hi = 1.0;
            float gb = 0.0;
            for (int i = 0; i < steps; ++i) {
                float mid = 0.5 * (lo + hi);
                ShapeSample crossing = sampleShape(rayPoint(ray, float(j - 1) + mid));
                if (i == BISECTIONS) {
                    gb = dot(crossing.field, e);
                } else if (crossing.alpha >= INSIDE) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            if (steps > 0) {
                float t = 0.5 * (lo + hi);
                contribution = (1.0 - t) * u_h * 0.5 * (gb + g);
                event = 2.0;
                position = float(j - 1) + t;
            }
        }
    }
    o_color = vec4(contribution, event, position, inside ? 1.0 : 0.0);
}
