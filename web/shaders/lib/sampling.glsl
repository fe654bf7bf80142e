// Manual bilinear sampling with texelFetch, matching server/scene/sampling.py exactly.
// Float textures are never filtered by the GPU (WebGL2 would need OES_texture_float_linear),
// and doing the weights here keeps the GPU and the numpy oracle on the same arithmetic.
// Scene points are pixel units with pixel (row, col) centred at (col + 0.5, row + 0.5).
#ifndef LIB_SAMPLING_GLSL
#define LIB_SAMPLING_GLSL

// A grid of `size` texels stored at `origin` in a (possibly larger) atlas texture.
struct Grid {
    ivec2 origin;
    ivec2 size;
};

vec4 gridTexel(sampler2D atlas, Grid grid, ivec2 texel) {
    ivec2 clamped = clamp(texel, ivec2(0), grid.size - 1);
    return texelFetch(atlas, grid.origin + clamped, 0);
}

// Bilinear weights and the lower corner for a scene point.
void bilinearSetup(vec2 p, out ivec2 corner, out vec2 f) {
    vec2 u = p - 0.5;
    vec2 base = floor(u);
    f = u - base;
    corner = ivec2(base);
}

// Clamp-to-edge bilinear sample of a grid at scene point p.
vec4 bilinearGrid(sampler2D atlas, Grid grid, vec2 p) {
    ivec2 c;
    vec2 f;
    bilinearSetup(p, c, f);
    vec4 a = gridTexel(atlas, grid, c);
    vec4 b = gridTexel(atlas, grid, c + ivec2(1, 0));
    vec4 d = gridTexel(atlas, grid, c + ivec2(0, 1));
    vec4 e = gridTexel(atlas, grid, c + ivec2(1, 1));
    return (1.0 - f.x) * (1.0 - f.y) * a + f.x * (1.0 - f.y) * b + (1.0 - f.x) * f.y * d + f.x * f.y * e;
}

// Bilinear of channels 0 and 1 weighted by channel 3 (normalised convolution), plus the
// clamp-to-edge bilinear of channel 2: for a heights texel (F0, F1, alpha, domain) this is
// (masked F0, masked F1, alpha) as in shadows.Blocker.solid_at.
vec3 maskedHeights(sampler2D atlas, Grid grid, vec2 p) {
    ivec2 c;
    vec2 f;
    bilinearSetup(p, c, f);
    vec4 t0 = gridTexel(atlas, grid, c);
    vec4 t1 = gridTexel(atlas, grid, c + ivec2(1, 0));
    vec4 t2 = gridTexel(atlas, grid, c + ivec2(0, 1));
    vec4 t3 = gridTexel(atlas, grid, c + ivec2(1, 1));
    // written out, not a loop over the corners: SwiftShader runs a constant loop as a loop,
    // and this is sampled inside other loops (a loop's overhead there is the pass's cost)
    vec4 w = vec4((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
    vec4 m = w * vec4(t0.w, t1.w, t2.w, t3.w);
    float total = dot(m, vec4(1.0));
    vec2 sum = m.x * t0.xy + m.y * t1.xy + m.z * t2.xy + m.w * t3.xy;
    float alpha = dot(w, vec4(t0.z, t1.z, t2.z, t3.z));
    vec2 masked = total > 0.0 ? sum / total : vec2(0.0);
    return vec3(masked, alpha);
}

// Bilinear of a 2-vector stored in .xy weighted by a mask in .z (the prepared-layer field).
vec2 maskedField(sampler2D atlas, Grid grid, vec2 p, float maskChannelIsDomain) {
    ivec2 c;
    vec2 f;
    bilinearSetup(p, c, f);
    vec2 sum = vec2(0.0);
    float total = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        vec4 texel = gridTexel(atlas, grid, c + offset);
        float wx = offset.x == 1 ? f.x : 1.0 - f.x;
        float wy = offset.y == 1 ? f.y : 1.0 - f.y;
        float mask = maskChannelIsDomain > 0.5 ? step(0.5, texel.z) : texel.z;
        sum += wx * wy * mask * texel.xy;
        total += wx * wy * mask;
    }
    return total > 0.0 ? sum / total : vec2(0.0);
}

#endif
