// Edge-aware upsample of the reduced-resolution geometry (the "scale" quality knob: heights,
// visibility and AO run on the document scaled by k < 1; server/render/quality.py), for
// one layer and light row. Bilinear between the four nearest small texels, each weighted by
// whether it lies inside the layer's domain at the small size (values never leak across
// the layer's rim); coverage comes from the full canvas:
// o_heights = (F0/k, F1/k, alpha, domain); o_vis, o_ao as they are (1 = lit, unoccluded
// where no small texel of the layer is near). Rows past the first light write only heights
// that matter (vis and AO exist for light row 0).
#include "lib/sampling.glsl"

uniform sampler2D u_small_heights;  // small heights atlas: (F0, F1, alpha, domain)
uniform sampler2D u_small_vis;
uniform sampler2D u_small_ao;
uniform sampler2D u_prepared;       // full prepared atlas: .z = coverage alpha
uniform vec2 u_origin;              // full target rectangle corner (pixels)
uniform ivec2 u_small_origin;       // the small rectangle's corner in the heights atlas
uniform ivec2 u_small_layer;        // the layer's corner in the small vis / AO atlases
uniform ivec2 u_small_size;         // its size
uniform ivec2 u_prepared_origin;    // corner of the layer's rectangle in u_prepared
uniform float u_k;                  // small canvas / full canvas

layout(location = 0) out vec4 o_heights;
layout(location = 1) out vec4 o_vis;
layout(location = 2) out vec4 o_ao;

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    float alpha = texelFetch(u_prepared, u_prepared_origin + ivec2(p), 0).z;
    ivec2 corner;
    vec2 f;
    bilinearSetup(p * u_k, corner, f);
    vec4 heights = vec4(0.0);
    vec4 plain = vec4(0.0);
    vec4 vis = vec4(0.0);
    float ao = 0.0;
    float total = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        ivec2 texel = clamp(corner + offset, ivec2(0), u_small_size - 1);
        float w = (offset.x == 1 ? f.x : 1.0 - f.x) * (offset.y == 1 ? f.y : 1.0 - f.y);
        vec4 value = texelFetch(u_small_heights, u_small_origin + texel, 0);
        float inside = w * step(0.5, value.w);
        heights += inside * value;
        plain += w * value;
        vis += inside * texelFetch(u_small_vis, u_small_layer + texel, 0);
        ao += inside * texelFetch(u_small_ao, u_small_layer + texel, 0).x;
        total += inside;
    }
    bool any = total > 1e-6;
    // no small texel inside (a sliver thinner than a small pixel): the plain bilinear
    vec2 f01 = (any ? heights.xy / total : plain.xy) / u_k;
    o_heights = alpha > 0.0 ? vec4(f01, alpha, alpha >= 0.5 ? 1.0 : 0.0) : vec4(0.0);
    o_vis = any ? vis / total : vec4(1.0);
    o_ao = vec4(any ? ao / total : 1.0);
}
