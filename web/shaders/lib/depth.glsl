// The optional depth channel Z of a layer (DESIGN §2, G1), as server/scene/geometry.py
// samples it: alpha-weighted bilinear at its own resolution, in canvas pixels.
#ifndef LIB_DEPTH_GLSL
#define LIB_DEPTH_GLSL

#include "lib/shape.glsl"

uniform sampler2D u_depth;   // first channel = depth in [0, 1]
uniform int u_has_depth;
uniform float u_size_px;     // D_layer: the layer's larger side in canvas pixels

// The shape's alpha at the centre of a depth texel (the mask of the depth samples).
float depthMask(ivec2 texel, vec2 scale) {
    ivec2 size = textureSize(u_depth, 0);
    if (texel.x < 0 || texel.y < 0 || texel.x >= size.x || texel.y >= size.y) {
        return 0.0;
    }
    return shapePremultiplied((vec2(texel) + 0.5) * scale).z;
}

float depthAtLocal(vec2 local) {
    ivec2 dsize = textureSize(u_depth, 0);
    ivec2 ssize = textureSize(u_shape, 0);
    vec2 scale = vec2(ssize) / vec2(dsize);   // depth texel -> shape pixels
    vec2 u = local / scale - 0.5;
    vec2 base = floor(u);
    vec2 f = u - base;
    ivec2 c = ivec2(base);
    float sum = 0.0;
    float total = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        ivec2 texel = c + offset;
        float w = (offset.x == 1 ? f.x : 1.0 - f.x) * (offset.y == 1 ? f.y : 1.0 - f.y);
        float m = w * depthMask(texel, scale);
        ivec2 clamped = clamp(texel, ivec2(0), dsize - 1);
        sum += m * texelFetch(u_depth, clamped, 0).r;
        total += m;
    }
    return total > 0.0 ? sum / total * u_size_px : 0.0;
}

#endif
