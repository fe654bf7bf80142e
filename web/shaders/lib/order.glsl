// The back-to-front order of the layers at a pixel (DESIGN §4; server/scene/compose.py):
// list order, or a stable sort of the depth keys z_b + F0 (z_b where the layer does not
// cover the pixel; F0 of the primary light, row 0 of the heights atlas).
#ifndef LIB_ORDER_GLSL
#define LIB_ORDER_GLSL

const int MAX_LAYERS = 8;

uniform ivec2 u_canvas;
uniform int u_layer_count;
uniform int u_depth_order;       // 0: list order, 1: per-pixel order by z_b + F0
uniform sampler2D u_prepared;    // atlas (field.xy, alpha, base) at (l*W, 0)
uniform sampler2D u_heights;     // atlas (F0, F1, alpha, domain), primary light in row 0

float depthKey(int layer, ivec2 texel) {
    ivec2 at = ivec2(layer * u_canvas.x, 0) + texel;
    vec4 prepared = texelFetch(u_prepared, at, 0);
    float f0 = texelFetch(u_heights, at, 0).x;
    return prepared.w + (prepared.z > 0.0 ? f0 : 0.0);
}

// The layer at position `step` of the back-to-front order at this pixel (-1: none).
int layerAtStep(ivec2 texel, int step) {
    if (u_depth_order == 0) {
        return step;
    }
    float keys[MAX_LAYERS];
    for (int l = 0; l < MAX_LAYERS; ++l) {
        keys[l] = l < u_layer_count ? depthKey(l, texel) : 0.0;
    }
    for (int l = 0; l < MAX_LAYERS; ++l) {
        if (l >= u_layer_count) {
            break;
        }
        int rank = 0;
        for (int j = 0; j < MAX_LAYERS; ++j) {
            if (j < u_layer_count && (keys[j] < keys[l] || (keys[j] == keys[l] && j < l))) {
                rank += 1;
            }
        }
        if (rank == step) {
            return l;
        }
    }
    return -1;
}

#endif
