// The upper envelope of the casting layers for multi-scale AO (server/scene/ao.py:
// upper_envelope): the highest front surface z_b + F0 (primary light) of the casting layers
// covering the pixel, as (E, 1, x, y) * w, so that its mip chain gives masked box means and
// the centroids of what they cover.
#include "lib/solids.glsl"

out vec4 o_color;

void main() {
    vec2 p = gl_FragCoord.xy;
    ivec2 texel = ivec2(p);
    float top = 0.0;
    float weight = 0.0;
    for (int l = 0; l < MAX_LAYERS; ++l) {
        if (l >= u_layer_count) {
            break;
        }
        vec4 h = texelFetch(u_heights, heightsGrid(l, 0).origin + texel, 0);
        if (u_layer_casts[l] > 0.5 && h.w > 0.5) {
            float z = layerBase(l, p) + h.x;
            top = weight > 0.0 ? max(top, z) : z;
            weight = 1.0;
        }
    }
    o_color = vec4(top, 1.0, p) * weight;
}
