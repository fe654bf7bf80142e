// Heights of one layer for one light from the scanned rays (server/scene/scan.py:
// scan_heights): bilinear between the two nearest rays and samples, plus, for a polar
// family with the foot on the layer, the carry past the foot (minus the opposite ray's
// integral to its first exit). Where the four corners' segments start far apart (rays
// meeting an edge at a slant, restarts), or a corner's segment grazed an edge between
// samples (scan_warp.frag), the pixel takes the exact walk instead.
// G1 (a depth channel, n = 0): K1 = G1 - Z is level along a segment, minus Z where the
// segment starts (the opposite ray's first exit, past the foot), so each corner's K1 is
// read there; the pixel adds its own Z, and takes the walk where the corners' K1 differ by
// more than u_depth_spread. (Quantised depth, n > 0, is walked: scan_passes.py.)
// Output (F0, F1, alpha, domain), into the heights atlas.
// The rasterisers run the code of every branch and the body of every loop at least once,
// taken or not: the walk's loops are not unrolled (one step where no pixel walks), and the
// depth lookups (the walk's too) compile only into the _depth variant.
#ifndef LOOKUP_DEPTH
#define LOOKUP_DEPTH 0
#endif
#define WALK_DEPTH LOOKUP_DEPTH
#include "lib/walk.glsl"
#include "lib/corners.glsl"
#include "lib/rays.glsl"

uniform vec2 u_origin;
uniform sampler2D u_corners;  // scan_corners.frag: (value, start, code, 0) per sample
uniform int u_full;           // polar with the foot on the layer: angles wrap, carry applies
uniform float u_oversample;   // largest spread of the corners' segment starts (samples)
uniform float u_depth_spread; // largest spread of the corners' K1 = G1 - Z (px)
uniform int u_blend_edges;    // 1: corners on no segment are left out of the blend, 0: walk
uniform int u_rays;
uniform int u_samples;

out vec4 o_color;

const float PI2 = 6.28318530717959;
const float FLOOR_WEIGHT = 1e-4;  // rayscan.py: _FLOOR_WEIGHT
const float BORDER_PX = 1.0;


// Corner (a, j) from scan_corners.frag: G0 and the segment start (in samples; and as ray
// and sample, `origin`), and whether a segment serves it.
int cornerValue(int a, int j, out float value, out float start, out vec2 origin) {
    value = 0.0;
    start = 0.0;
    origin = vec2(0.0);
    if (j < 0 || j >= u_samples) {
        return NO_SEGMENT;
    }
    vec4 corner = texelFetch(u_corners, ivec2(j, a), 0);
    int code = int(corner.z + 0.5);
    value = corner.x;
    start = corner.y;
    bool carried = code == ON_CARRY;
    origin = vec2(float(carried ? (a + u_rays / 2) % u_rays : a), abs(start));
    return carried ? ON_SEGMENT : code;
}

// Largest minus smallest of the components of v where `on` is 1 (-1 where none is).
float spreadOn(vec4 v, vec4 on) {
    vec4 high = mix(vec4(-1e30), v, on);
    vec4 low = mix(vec4(1e30), v, on);
    return max(max(high.x, high.y), max(high.z, high.w)) - min(min(low.x, low.y), min(low.z, low.w));
}

// Whether a canvas point is on the border of the layer's shape map (where rays entering
// the whole image start: the canvas border of a full-canvas layer).
bool onBorder(vec2 point) {
    vec2 local = toLocal(point);
    vec2 gap = min(abs(local), abs(local - vec2(textureSize(u_shape, 0))));
    return min(gap.x, gap.y) <= BORDER_PX;
}

// The point of p's own ray at sample j (the rays' layout, through p rather than on a ray).
vec2 ownRayPoint(vec2 p, float j) {
    if (u_parallel == 1) {
        return p + (u_v0 + j * u_h - dot(p, u_ray_dir)) * u_ray_dir;
    }
    vec2 offset = p - u_foot;
    float r = length(offset);
    vec2 dir = r < 1e-6 ? u_default_dir : offset / r;
    return u_foot + (u_r0 + j * u_h) * dir;
}

// F0 at p (inside the domain), bilinear between the corners of the two nearest rays and
// samples; `exact` where they disagree (the walk's pixels).
// Where the only disagreement is that the four corners' segments start far apart along
// their rays, all on the shape map's border (rays entering a full-canvas layer at a slant),
// the pixel's own ray differs from theirs only before the last of those starts: past it
// (sample m), each corner's rise from m on is blended, and the pixel walks only from its
// own ray's sample m to its entry (`shortFrom`, at most `shortSteps` steps) and adds that
// walk; a walk that does not exit within them takes the whole walk. Pixels before sample
// m walk from themselves, with the same bound. (Not past restarts: near a hole's tangent
// rays the pixel's own ray can cross the hole where its neighbours do not.)
float scannedHeight(vec2 p, out bool exact, out vec2 shortFrom, out int shortSteps) {
    shortFrom = p;
    shortSteps = 0;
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
    vec4 v;  // G0 at the corners (a0, j0), (a0, j0 + 1), (a1, j0), (a1, j0 + 1)
    vec4 s;  // their segment starts (samples)
    vec2 o[4];  // and where (ray, sample)
    ivec4 code = ivec4(
        cornerValue(a0, j0, v.x, s.x, o[0]), cornerValue(a0, j0 + 1, v.y, s.y, o[1]),
        cornerValue(a1, j0, v.z, s.z, o[2]), cornerValue(a1, j0 + 1, v.w, s.w, o[3])
    );
    // corners on no segment (rays that miss the domain there) take the walk, or with
    // u_blend_edges are left out of the blend; a grazed segment, or no corner on one, takes
    // the walk (scan.py: edges)
    vec4 on = vec4(equal(code, ivec4(ON_SEGMENT)));
    float count = dot(on, on);
    bool walk = any(equal(code, ivec4(GRAZED_SEGMENT))) || count == 0.0
        || (u_blend_edges == 0 && count < 4.0);
    exact = walk || !(spreadOn(s, on) <= u_oversample);
    float floorWeight = count < 4.0 ? FLOOR_WEIGHT : 0.0;
    vec4 w = on * (vec4((1.0 - fa) * (1.0 - fj), (1.0 - fa) * fj, fa * (1.0 - fj), fa * fj)
        + floorWeight);
    w /= max(dot(w, vec4(1.0)), 1e-30);
    float height = -u_s0 * dot(w, v);
#if LOOKUP_DEPTH == 0
    if (exact && !walk && count == 4.0 && min(min(s.x, s.y), min(s.z, s.w)) >= 0.0) {
        float first = min(min(s.x, s.y), min(s.z, s.w));
        int m = int(ceil(max(max(s.x, s.y), max(s.z, s.w))));
        if (m <= j0) {
            float vm0;
            float vm1;
            vec4 sm;  // the starts at m: each ray's corners still on the segment they start
            vec2 unused;
            int c0 = cornerValue(a0, m, vm0, sm.x, unused);
            int c1 = cornerValue(a1, m, vm1, sm.z, unused);
            sm.yw = sm.xz;
            if (c0 == ON_SEGMENT && c1 == ON_SEGMENT && all(equal(sm, s))
                && onBorder(rayPoint(a0, s.x)) && onBorder(rayPoint(a1, s.z))) {
                height = -u_s0 * (dot(w, v) - (w.x + w.y) * vm0 - (w.z + w.w) * vm1);
                shortFrom = ownRayPoint(p, float(m));
                shortSteps = int(ceil((float(m) - first + 2.0) * u_h / u_step));
                exact = false;
            }
        } else {
            height = 0.0;
            shortSteps = int(ceil((jf - first + 2.0) * u_h / u_step));
            exact = false;
        }
    }
#endif
#if LOOKUP_DEPTH == 1
    // G1: the corners' K1 = G1 - Z is minus Z where their segments start, and the pixel adds
    // its own Z
    vec4 k;
    for (int c = 0; c < 4; ++c) {
        k[c] = -depthAt(rayPoint(int(o[c].x), o[c].y));
    }
    // a step between the corners' K1 is a depth step between their segments' starts: the
    // pixel's own ray decides (quantised depth, n > 0, is walked: scan_passes.py)
    exact = exact || !(spreadOn(k, on) <= u_depth_spread);
    height += u_s1 * (dot(w, k) + depthAt(p));
#endif
    return height;
}

// The walks a pixel may take, as one loop (the rasterisers run a loop's body at least once
// for every pixel, walking or not: one walkStep, one shape sample; two loops would cost
// every pixel two): first,
// where shortSteps > 0, the short walk from the pixel's own ray at the corners' last start
// (scannedHeight; `from`, its field `fromField`, `fromInside` whether it is in the domain),
// whose height is added to the lookup's `f0`; then, where that walk does not exit within its
// steps or where the lookup is not `exact`ly served, the whole walk from p in at most
// u_max_steps. Each walk is walkHeight's arithmetic, step for step. Returns the height.
float walked(vec2 p, vec2 field, float f0, bool exact, vec2 from, vec2 fromField,
             bool fromInside, int shortSteps) {
    bool second = shortSteps <= 0;  // the walk under way is the whole one
    Walk w = walkFrom(second ? p : from, second ? field : fromField);
    int steps = second ? (exact ? u_max_steps : 0) : (fromInside ? shortSteps : 0);
    // the short walk's steps and exit, then (at most) the whole one's; 0 where no walk is
    // taken (a rasteriser that skips a loop no pixel of a block enters, as SwiftShader may,
    // skips it there)
    int bound = second ? (steps > 0 ? steps + WALK_EXIT : 0)
        : steps + 2 * WALK_EXIT + 1 + u_max_steps;
    for (int k = 0; k < bound; ++k) {
        if (w.i >= steps) {
            if (second) {
                break;
            }
            // the short walk did not exit: the whole walk from p
            second = true;
            steps = u_max_steps;
            w = walkFrom(p, field);
            continue;
        }
        walkStep(w);
        if (w.exited) {
            break;
        }
    }
    float height = walkValue(w);
    if (second) {
        return exact || shortSteps > 0 ? height : f0;
    }
    return w.exited ? f0 + height : f0;
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    ShapeSample here = sampleShape(p);
    bool exact = false;
    vec2 shortFrom = p;
    int shortSteps = 0;
    float f0 = here.alpha >= INSIDE ? scannedHeight(p, exact, shortFrom, shortSteps) : 0.0;
    ShapeSample from = sampleShape(shortFrom);
    f0 = walked(p, here.field, f0, exact, shortFrom, from.field, from.alpha >= INSIDE,
        shortSteps);
    if (here.alpha <= 0.0) {
        o_color = vec4(0.0);
        return;
    }
    float f1 = f0 - u_s2 * here.thickness * u_size_px;
    o_color = vec4(f0, f1, here.alpha, here.alpha >= INSIDE ? 1.0 : 0.0);
}
