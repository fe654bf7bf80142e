// One compositing step (DESIGN §4; server/scene/compose.py): each pixel composites its
// step-th layer from the back over the buffer, premultiplied:
// CI = a*(FI, 1) + (1 - a)*(f*(EI, 1) + (1 - f)*BI(T)) over the layer's coverage, where BI is
// the buffer as it stood after the previous step, sampled at the refracted position.
#include "lib/mips.glsl"

const int MAX_LAYERS = 8;

uniform ivec2 u_canvas;
uniform int u_step;
uniform int u_layer_count;
uniform int u_depth_order;       // 0: list order, 1: per-pixel order by z_b + F0
uniform sampler2D u_prepared;    // atlas (field.xy, alpha, base) at (l*W, 0)
uniform sampler2D u_heights;     // atlas (F0, F1, alpha, domain), primary light in row 0
uniform sampler2D u_paint_color;   // atlas (FI, opacity)
uniform sampler2D u_paint_reflect; // atlas (EI(R), f)
uniform sampler2D u_paint_refract; // atlas (T(p), blur LOD, coverage)
uniform sampler2D u_previous;    // the buffer after the previous step (W x H)
uniform sampler2D u_behind;      // its mip atlas
uniform int u_behind_levels;

out vec4 o_color;

float depthKey(int layer, ivec2 texel) {
    ivec2 at = ivec2(layer * u_canvas.x, 0) + texel;
    vec4 prepared = texelFetch(u_prepared, at, 0);
    float f0 = texelFetch(u_heights, at, 0).x;
    return prepared.w + (prepared.z > 0.0 ? f0 : 0.0);
}

// The layer at position u_step of the stable back-to-front sort of this pixel's keys.
int layerAtStep(ivec2 texel) {
    if (u_depth_order == 0) {
        return u_step;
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
        if (rank == u_step) {
            return l;
        }
    }
    return -1;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 previous = texelFetch(u_previous, texel, 0);
    int layer = layerAtStep(texel);
    ivec2 at = ivec2(layer * u_canvas.x, 0) + texel;
    if (layer < 0 || texelFetch(u_prepared, at, 0).z <= 0.0) {
        o_color = previous;
        return;
    }
    vec4 paint = texelFetch(u_paint_color, at, 0);
    vec4 reflect = texelFetch(u_paint_reflect, at, 0);
    vec4 refract = texelFetch(u_paint_refract, at, 0);
    float alpha = paint.a;
    vec4 seen = vec4(0.0);
    if (alpha < 1.0) {
        vec2 uv = clamp(refract.xy / vec2(u_canvas), 0.0, 1.0);
        seen = sampleLod(u_behind, u_canvas, u_behind_levels, uv, refract.z);
    }
    float f = reflect.a;
    vec4 result = alpha * vec4(paint.rgb, 1.0)
        + (1.0 - alpha) * (f * vec4(reflect.rgb, 1.0) + (1.0 - f) * seen);
    float coverage = refract.w;
    o_color = coverage * result + (1.0 - coverage) * previous;
}
