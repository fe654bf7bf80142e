// Mip chains packed in one texture ("mip atlas"), sampled trilinearly by hand
// (server/scene/sampling.py: mip_pyramid, sample_lod, wrap_uv). Level 0 sits at (0, 0);
// level k >= 1 at x = width0, y = sum of the heights of levels 1 .. k-1. Each level halves
// its size rounding up (2x2 box filter, the last row or column repeated on odd sizes).
#ifndef LIB_MIPS_GLSL
#define LIB_MIPS_GLSL

#include "lib/sampling.glsl"

const int MAX_MIP_LEVELS = 16;

Grid mipLevel(ivec2 size0, int level) {
    ivec2 size = size0;
    ivec2 origin = ivec2(0);
    for (int k = 1; k < MAX_MIP_LEVELS; ++k) {
        if (k > level) {
            break;
        }
        origin = ivec2(size0.x, k == 1 ? 0 : origin.y + size.y);
        size = max((size + 1) / 2, ivec2(1));
    }
    return Grid(origin, size);
}

vec2 wrapMirror(vec2 uv) {
    return 1.0 - abs(mod(uv, 2.0) - 1.0);
}

// Trilinear sample at texture coordinates uv in [0, 1] (already wrapped) and mip `lod`.
// Bilinear at one whole level (sampleLod's two-level blend costs twice the fetches on
// llvmpipe, which runs both sides of its branch).
vec4 sampleLevel(sampler2D atlas, ivec2 size0, vec2 uv, int level) {
    Grid a = mipLevel(size0, level);
    return bilinearGrid(atlas, a, uv * vec2(a.size));
}

vec4 sampleLod(sampler2D atlas, ivec2 size0, int levels, vec2 uv, float lod) {
    float l = clamp(lod, 0.0, float(levels - 1));
    int low = int(floor(l));
    int high = min(low + 1, levels - 1);
    float frac = l - float(low);
    Grid a = mipLevel(size0, low);
    vec4 result = (1.0 - frac) * bilinearGrid(atlas, a, uv * vec2(a.size));
    if (frac > 0.0) {
        Grid b = mipLevel(size0, high);
        result += frac * bilinearGrid(atlas, b, uv * vec2(b.size));
    }
    return result;
}

#endif
