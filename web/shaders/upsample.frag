// Edge-aware upsample of a reduced-resolution atlas rectangle (the "scale" quality knob:
// scans, shadows and AO run on the document scaled by k < 1; server/render/quality.py).
// Bilinear between the four nearest small texels, each weighted by whether it lies inside
// its layer's domain at the small size (so values never leak across the layer's rim), with
// the full-resolution coverage deciding where the layer is:
// u_mode 0, heights: (F0/k, F1/k, alpha, domain) with alpha and domain of the full canvas;
// u_mode 1, visibility / AO: the channels as they are (1 = lit, unoccluded, where no small
// texel of the layer is near).
#include "lib/sampling.glsl"

uniform sampler2D u_small;          // the small atlas
uniform sampler2D u_small_domain;   // small heights atlas: .w = domain of the layer there
uniform sampler2D u_prepared;       // full prepared atlas: .z = coverage alpha
uniform vec2 u_origin;              // full target rectangle corner (pixels)
uniform ivec2 u_small_origin;       // the small rectangle's corner (texels)
uniform ivec2 u_small_size;         // its size
uniform ivec2 u_domain_origin;      // corner of the layer's rectangle in u_small_domain
uniform ivec2 u_prepared_origin;    // corner of the layer's rectangle in u_prepared
uniform float u_k;                  // small canvas / full canvas
uniform int u_mode;

out vec4 o_color;

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    float alpha = texelFetch(u_prepared, u_prepared_origin + ivec2(p), 0).z;
    if (u_mode == 0 && alpha <= 0.0) {
        o_color = vec4(0.0);
        return;
    }
    ivec2 corner;
    vec2 f;
    bilinearSetup(p * u_k, corner, f);
    vec4 sum = vec4(0.0);
    vec4 plain = vec4(0.0);
    float total = 0.0;
    for (int k = 0; k < 4; ++k) {
        ivec2 offset = ivec2(k & 1, k >> 1);
        ivec2 texel = clamp(corner + offset, ivec2(0), u_small_size - 1);
        float w = (offset.x == 1 ? f.x : 1.0 - f.x) * (offset.y == 1 ? f.y : 1.0 - f.y);
        vec4 value = texelFetch(u_small, u_small_origin + texel, 0);
        float inside = step(0.5, texelFetch(u_small_domain, u_domain_origin + texel, 0).w);
        sum += w * inside * value;
        plain += w * value;
        total += w * inside;
    }
    if (u_mode == 0) {
        // no small texel inside (a sliver thinner than a small pixel): the plain bilinear
        vec2 heights = (total > 1e-6 ? sum.xy / total : plain.xy) / u_k;
        o_color = vec4(heights, alpha, alpha >= 0.5 ? 1.0 : 0.0);
    } else {
        o_color = total > 1e-6 ? sum / total : vec4(1.0);
    }
}
