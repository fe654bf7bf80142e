// Edge-aware upsample of the reduced-resolution geometry (the "scale" quality knob;
// server/render/quality.py): heights, visibility and AO were computed on the document
// scaled by k < 1. At canvas point p, bilinear between the four nearest small texels, each
// weighted by whether it lies inside the layer's domain at the small size, so values never
// leak across the layer's rim (they extrapolate the nearest inside samples instead).
#ifndef LIB_UPSAMPLE_GLSL
#define LIB_UPSAMPLE_GLSL

#include "lib/sampling.glsl"

uniform sampler2D u_small_heights;  // small heights atlas: (F0, F1, alpha, domain)
uniform sampler2D u_small_vis;
uniform sampler2D u_small_ao;
uniform sampler2D u_small_merged;   // merge.frag: w * (base + F0, vis, AO, 1), filtered
uniform ivec2 u_small_size;         // the small canvas
uniform float u_k;                  // small canvas / full canvas
uniform sampler2D u_extra_merged;   // the lights past the first (upsampleMergedExtra)
uniform ivec2 u_extra_size;
uniform float u_extra_k;
uniform int u_extra_skip;

struct Upsampled {
    vec2 heights;   // (F0, F1) in canvas pixels
    vec4 vis;       // light 0..3 (1 where no small texel of the layer is near)
    float ao;
    bool inside;    // some small texel of the layer is near
};

// Layer `layer`, light row `light` (vis and AO exist for the layer only: light row 0).
Upsampled upsampleAt(vec2 p, int layer, int light, bool withShading) {
    ivec2 corner;
    vec2 f;
    bilinearSetup(p * u_k, corner, f);
    ivec2 heightsOrigin = ivec2(layer * u_small_size.x, light * u_small_size.y);
    ivec2 layerOrigin = ivec2(layer * u_small_size.x, 0);
    vec2 heights = vec2(0.0);
    vec2 plain = vec2(0.0);
    vec4 vis = vec4(0.0);
    float ao = 0.0;
    float total = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        ivec2 texel = clamp(corner + offset, ivec2(0), u_small_size - 1);
        float w = (offset.x == 1 ? f.x : 1.0 - f.x) * (offset.y == 1 ? f.y : 1.0 - f.y);
        vec4 value = texelFetch(u_small_heights, heightsOrigin + texel, 0);
        float inside = w * step(0.5, value.w);
        heights += inside * value.xy;
        plain += w * value.xy;
        total += inside;
        if (withShading) {
            vis += inside * texelFetch(u_small_vis, layerOrigin + texel, 0);
            ao += inside * texelFetch(u_small_ao, layerOrigin + texel, 0).x;
        }
    }
    Upsampled result;
    result.inside = total > 1e-6;
    // no small texel inside (a sliver thinner than a small pixel): the plain bilinear
    result.heights = (result.inside ? heights / total : plain) / u_k;
    result.vis = result.inside ? vis / total : vec4(1.0);
    result.ao = result.inside ? ao / total : 1.0;
    return result;
}

// upsampleAt(p, layer, light, true) from a merged atlas (merge.frag), but heights.x is
// base + F0 (the front's height) and vis.x the light's visibility: one bilinear fetch (the
// atlas is filtered) in place of twelve texel fetches of three atlases and their weights,
// for the real-time paint variants. Inside texels outweigh outside ones a million to one,
// which stands in for upsampleAt's weights; the footprint is clamped to the layer's column
// and the light's row as it clamps texels. `size` is the atlas's canvas and `k` its
// fraction of the full one.
Upsampled mergedAt(sampler2D atlas, ivec2 size, float k, vec2 p, int layer, int row) {
    vec2 small = clamp(p * k, vec2(0.5), vec2(size) - 0.5);
    vec2 column = vec2(float(layer * size.x), float(row * size.y));
    vec2 at = (column + small) / vec2(textureSize(atlas, 0));
    vec4 m = textureLod(atlas, at, 0.0);
    vec3 value = m.xyz / m.w;
    Upsampled result;
    result.inside = true;
    result.heights = vec2(value.x, 0.0) / k;
    result.vis = vec4(value.y, 1.0, 1.0, 1.0);
    result.ao = value.z;
    return result;
}

// Light `light`'s row of the merged small atlas.
Upsampled upsampleMerged(vec2 p, int layer, int light) {
    return mergedAt(u_small_merged, u_small_size, u_k, p, layer, light);
}

// Light `light` (past the first) from the extra lights' merged atlas: computed at the
// smaller canvas u_extra_size (Quality.extra_lights_scale), its row light - u_extra_skip;
// the orchestrators bind u_small_merged, its size and 0 where every light is at one size.
// Its AO is not the layer's: take the AO from light 0's row.
Upsampled upsampleMergedExtra(vec2 p, int layer, int light) {
    return mergedAt(u_extra_merged, u_extra_size, u_extra_k, p, layer, light - u_extra_skip);
}

#endif
