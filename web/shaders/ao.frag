// Ambient occlusion of one layer (DESIGN §3; server/scene/ao.py), heights of the primary
// light (row 0 of the heights atlas). Horizon mode: along each direction every casting
// layer is one band of elevations (its lowest to its highest sample); the occlusion is the
// measure in sin(elevation) of the union of the bands above the receiver's tangent.
// Divergence mode: the ShapeMap prototype's filter on the prepared field.
#include "lib/solids.glsl"

// CASTERS 1 and 2: the ao_one and ao_two variants, for documents where one layer or two
// (u_casters) cast: the bands' union written out (no arrays, no sort: a CPU rasteriser pays
// for each indexed array as memory; the demo's floor at 1024², quarter horizon AO level,
// llvmpipe: 28 -> 17 ms with two). 0: any number, up to MAX_LAYERS.
#ifndef CASTERS
#define CASTERS 0
#endif
// SLOPE_GRADIENT 1 (ao_gradient*, the reduced levels): the receiver's slope along each
// direction from its gradient (frontGradient: 4 samples a pixel in place of 2 a direction).
// FILTERED_HEIGHTS 1 (ao_filtered*, ao_gradient*; lib/solids.glsl): one filtered fetch a
// sample.
#ifndef SLOPE_GRADIENT
#define SLOPE_GRADIENT 0
#endif
// HOIST_BASE 1: a sample's layer base as base(p) + r tilt.e, worked out once a direction (in
// place of layerBase at every sample). With the filtered fetch and the slopes along each
// direction (ao_filtered*: the full level and its frames at rest) llvmpipe's frame takes
// 30 % less (512², relight lit from inside, 125 -> 80 ms; the demo 368 -> 274); with the
// gradient's slopes (ao_gradient*) the same code is slower there (1024², quarter level,
// 6.8 -> 12.4 ms), so those keep layerBase.
#ifndef HOIST_BASE
#define HOIST_BASE (FILTERED_HEIGHTS == 1 && SLOPE_GRADIENT == 0)
#endif

const int MAX_DIRECTIONS = 64;
// AO_DIRECTION_LOOP, AO_SAMPLE_LOOP: the constant bounds of the direction and sample loops,
// which stop at u_directions and u_samples (the orchestrators pick the variant whose bounds
// are the first to reach those: passes.ao_loops_suffix). llvmpipe unrolls the sample loop
// and runs the body of every sample up to its bound, taken or not: the reduced levels take
// 4 or 8 samples of 16 (and 4 or 8 directions), and their *_d4s4, *_d8s4, *_d8s8 variants
// cost the relight scene's AO at 1024², quarter level, 10.2 -> 6.8 ms, the same to the bit.
#ifndef AO_DIRECTION_LOOP
#define AO_DIRECTION_LOOP 64  // MAX_DIRECTIONS (a macro: the variants define it)
#endif
#ifndef AO_SAMPLE_LOOP
#define AO_SAMPLE_LOOP 16
#endif
const float PI = 3.14159265358979;

uniform vec2 u_origin;
uniform int u_receiver;
uniform int u_mode;          // 1 horizon, 2 divergence
uniform float u_radius;      // R_ao (px)
uniform int u_directions;
uniform int u_samples;
uniform float u_strength;
uniform float u_phase;       // direction k at 2 pi (k + u_phase) / u_directions (0.5: centred)
uniform ivec2 u_casters;     // CASTERS 1, 2: the casting layers (the first, the second)
uniform sampler2D u_prepared; // atlas: (field.xy, alpha, base) per layer at (l*W, 0)

out vec4 o_color;

// Length of the union of the first `count` intervals [lo, hi] above floorValue.
float unionAbove(float lo[MAX_LAYERS], float hi[MAX_LAYERS], int count, float floorValue) {
    // insertion sort by lo (at most 8 bands; loops bounded by the layer count, which CPU
    // rasterisers such as llvmpipe pay for per iteration)
    for (int i = 1; i < MAX_LAYERS; ++i) {
        if (i >= count) {
            break;
        }
        for (int j = i; j > 0; --j) {
            if (lo[j] >= lo[j - 1]) {
                break;
            }
            float tl = lo[j];
            lo[j] = lo[j - 1];
            lo[j - 1] = tl;
            float th = hi[j];
            hi[j] = hi[j - 1];
            hi[j - 1] = th;
        }
    }
    float reach = floorValue;
    float total = 0.0;
    for (int i = 0; i < MAX_LAYERS; ++i) {
        if (i >= count) {
            break;
        }
        float top = min(hi[i], 1.0);
        total += max(top - max(lo[i], reach), 0.0);
        reach = max(reach, max(top, floorValue));
    }
    return total;
}

// The band of sin(elevation) that layer l's solid spans along e from the receiver's point
// (p, z): (lowest, highest) over the samples; (2, -2) where no sample is inside it.
vec2 bandAlong(int l, vec2 p, float z, vec2 e) {
    float bandLo = 2.0;
    float bandHi = -2.0;
#if HOIST_BASE == 1
    // solidAt's layer base along e: linear in r
    float base0 = layerBase(l, p);
    float rise = dot(u_layer_tilt[l], e);
#endif
    for (int j = 1; j <= AO_SAMPLE_LOOP; ++j) {
        if (j > u_samples) {
            break;
        }
        float r = u_radius * float(j) / float(u_samples);
        bool inside;
        float bottom;
        float top;
#if HOIST_BASE == 1
        vec3 h = filteredHeights(l, 0, p + r * e);
        float base = base0 + r * rise;
        inside = h.z >= 0.5;
        top = base + h.x;
        bottom = base + h.y;
#else
        solidAt(l, 0, p + r * e, inside, bottom, top);
#endif
        if (inside) {
            float riseLo = bottom - z;
            float riseHi = top - z;
            bandLo = min(bandLo, riseLo / sqrt(r * r + riseLo * riseLo));
            bandHi = max(bandHi, riseHi / sqrt(r * r + riseHi * riseHi));
        }
    }
    return vec2(bandLo, bandHi);
}

float horizonAo(vec2 p, float z) {
    float occlusion = 0.0;
#if SLOPE_GRADIENT == 1
    vec2 gradient = frontGradient(u_receiver, p, z);
#endif
    for (int k = 0; k < AO_DIRECTION_LOOP; ++k) {
        if (k >= u_directions) {
            break;
        }
        float theta = 2.0 * PI * (float(k) + u_phase) / float(u_directions);
        vec2 e = vec2(cos(theta), sin(theta));
#if SLOPE_GRADIENT == 1
        float tangent = dot(gradient, e);
#else
        float tangent = frontSlope(u_receiver, p, z, e);
#endif
        float floorValue = tangent / sqrt(1.0 + tangent * tangent);
#if CASTERS == 1
        // unionAbove of one band
        vec2 band = bandAlong(u_casters.x, p, z, e);
        occlusion += max(min(band.y, 1.0) - max(band.x, floorValue), 0.0);
#elif CASTERS == 2
        // unionAbove of two bands: each one's length above the floor, less their overlap
        vec2 a = bandAlong(u_casters.x, p, z, e);
        vec2 b = bandAlong(u_casters.y, p, z, e);
        float aTop = min(a.y, 1.0);
        float bTop = min(b.y, 1.0);
        float both = max(min(aTop, bTop) - max(max(a.x, b.x), floorValue), 0.0);
        occlusion += max(aTop - max(a.x, floorValue), 0.0) + max(bTop - max(b.x, floorValue), 0.0)
            - both;
#else
        float lo[MAX_LAYERS];
        float hi[MAX_LAYERS];
        for (int l = 0; l < MAX_LAYERS; ++l) {
            lo[l] = 2.0;
            hi[l] = 2.0;
            if (l >= u_layer_count) {
                break;
            }
            if (u_layer_casts[l] < 0.5) {
                continue;
            }
            vec2 band = bandAlong(l, p, z, e);
            if (band.y > -2.0) {
                lo[l] = band.x;
                hi[l] = band.y;
            }
        }
        occlusion += unionAbove(lo, hi, u_layer_count, floorValue);
#endif
    }
    return clamp(1.0 - u_strength * occlusion / float(u_directions), 0.0, 1.0);
}

// Bilinear of the 0/1 domain grid (prepared alpha >= 0.5 at pixel centres).
float domainBilinear(Grid grid, vec2 q) {
    ivec2 c;
    vec2 f;
    bilinearSetup(q, c, f);
    float sum = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        float w = (offset.x == 1 ? f.x : 1.0 - f.x) * (offset.y == 1 ? f.y : 1.0 - f.y);
        sum += w * step(0.5, gridTexel(u_prepared, grid, c + offset).z);
    }
    return sum;
}

float divergenceAo(vec2 p) {
    Grid grid = Grid(ivec2(u_receiver * u_canvas.x, 0), u_canvas);
    vec2 centre = texelFetch(u_prepared, grid.origin + ivec2(p), 0).xy;
    float numerator = 0.0;
    float denominator = 0.0;
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            vec2 o = vec2(float(i < 2 ? i - 2 : i - 1), float(j < 2 ? j - 2 : j - 1));
            o *= 0.5 * u_radius;   // offsets -R, -R/2, R/2, R
            vec2 q = p + o;
            float w = exp2(-dot(o, o) / (u_radius * u_radius)) * domainBilinear(grid, q);
            vec2 delta = maskedField(u_prepared, grid, q, 1.0) - centre;
            numerator += w * dot(delta, o);
            denominator += w * dot(o, o);
        }
    }
    float a = numerator / max(denominator, 1e-12);
    return clamp(1.0 + u_strength * u_radius * min(a, 0.0), 0.0, 1.0);
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    vec4 own = texelFetch(u_heights, heightsGrid(u_receiver, 0).origin + ivec2(p), 0);
    float ao = 1.0;
    if (own.z > 0.0) {
        ao = u_mode == 2 ? divergenceAo(p) : horizonAo(p, layerBase(u_receiver, p) + own.x);
    }
    o_color = vec4(ao, 0.0, 0.0, 1.0);
}
