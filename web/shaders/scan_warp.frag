// Resample a layer on a ray family (server/scene/scan.py: _Rays._scan_chunk, _starts):
// per sample the trapezoid of N·e from the previous sample, or where a segment starts the
// piece from the alpha crossing (bisection, as the walk finds its exit).
// o_color = (contribution, starts here, start position in samples, inside); o_field = (g, alpha).
#include "lib/shape.glsl"
#include "lib/rays.glsl"

const float INSIDE = 0.5;
const int BISECTIONS = 16;

layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_field;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    int j = texel.x;
    int a = texel.y;
    vec2 e = rayDir(a);
    ShapeSample here = sampleShape(rayPoint(a, float(j)));
    float g = dot(here.field, e);
    bool inside = here.alpha >= INSIDE;
    o_field = vec4(g, here.alpha, 0.0, 0.0);
    float contribution = 0.0;
    float starts = 0.0;
    float startAt = 0.0;
    if (inside) {
        if (j == 0) {
            starts = 1.0;
        } else {
            ShapeSample before = sampleShape(rayPoint(a, float(j - 1)));
            if (before.alpha >= INSIDE) {
                contribution = 0.5 * u_h * (dot(before.field, e) + g);
            } else {
                float lo = 0.0;
                float hi = 1.0;
                for (int i = 0; i < BISECTIONS; ++i) {
                    float mid = 0.5 * (lo + hi);
                    if (sampleShape(rayPoint(a, float(j - 1) + mid)).alpha >= INSIDE) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                float t = 0.5 * (lo + hi);
                float gb = dot(sampleShape(rayPoint(a, float(j - 1) + t)).field, e);
                contribution = (1.0 - t) * u_h * 0.5 * (gb + g);
                starts = 1.0;
                startAt = float(j - 1) + t;
            }
        }
    }
    o_color = vec4(contribution, starts, startAt, inside ? 1.0 : 0.0);
}
