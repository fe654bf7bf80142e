// Every layer's solid for one light, read from the heights atlas (shadows.Blocker).
#ifndef LIB_SOLIDS_GLSL
#define LIB_SOLIDS_GLSL

#include "lib/sampling.glsl"

const int MAX_LAYERS = 8;

uniform sampler2D u_heights;     // atlas: layer l, light i at (l*W, i*H), texel (F0, F1, alpha, domain)
uniform ivec2 u_canvas;          // W, H
uniform int u_layer_count;
uniform float u_layer_z[MAX_LAYERS];
uniform vec2 u_layer_tilt[MAX_LAYERS];
uniform vec2 u_layer_centre[MAX_LAYERS];
uniform float u_layer_casts[MAX_LAYERS];  // 1: casts shadows and occludes ambient light

Grid heightsGrid(int layer, int light) {
    return Grid(ivec2(layer * u_canvas.x, light * u_canvas.y), u_canvas);
}

float layerBase(int layer, vec2 p) {
    return u_layer_z[layer] + dot(u_layer_tilt[layer], p - u_layer_centre[layer]);
}

#ifndef FILTERED_HEIGHTS
#define FILTERED_HEIGHTS 0  // 1: the *_filtered variants (a reduced level's AO and march)
#endif
#if FILTERED_HEIGHTS == 1
// premultiply.frag's (F0·d, F1·d, alpha, d) of the heights atlas's rows (the AO's: row 0
// only), filtered: one fetch is maskedHeights
uniform sampler2D u_heights_filtered;

vec3 filteredHeights(int layer, int light, vec2 p) {
    // clamping to the texel centres of the layer's block is clamp-to-edge within it
    vec2 q = clamp(p, vec2(0.5), vec2(u_canvas) - 0.5)
        + vec2(float(layer * u_canvas.x), float(light * u_canvas.y));
    vec4 m = textureLod(u_heights_filtered, q / vec2(textureSize(u_heights_filtered, 0)), 0.0);
    return vec3(m.w > 0.0 ? m.xy / m.w : vec2(0.0), m.z);
}
#endif

// (inside, bottom, top) of a layer's solid at canvas point p, for light `light`.
void solidAt(int layer, int light, vec2 p, out bool inside, out float bottom, out float top) {
#if FILTERED_HEIGHTS == 1
    vec3 s = filteredHeights(layer, light, p);
#else
    vec3 s = maskedHeights(u_heights, heightsGrid(layer, light), p);
#endif
    float base = layerBase(layer, p);
    inside = s.z >= 0.5;
    top = base + s.x;
    bottom = base + s.y;
}

// Slope of a layer's front surface along e at p (its top there is z; server/scene/ao.py:
// _slope): central differences over 1 px, one-sided where the layer ends on one side, 0 where
// it ends on both.
float frontSlope(int layer, vec2 p, float z, vec2 e) {
    bool inF;
    bool inB;
    float bottom;
    float topF;
    float topB;
    solidAt(layer, 0, p + e, inF, bottom, topF);
    solidAt(layer, 0, p - e, inB, bottom, topB);
    if (inF && inB) {
        return 0.5 * (topF - topB);
    }
    if (inF) {
        return topF - z;
    }
    if (inB) {
        return z - topB;
    }
    return 0.0;
}

// frontSlope along x and along y: with it, the slope along e is dot(gradient, e) (the
// reduced levels' AO: 4 samples a pixel in place of 2 a direction).
vec2 frontGradient(int layer, vec2 p, float z) {
    return vec2(frontSlope(layer, p, z, vec2(1.0, 0.0)), frontSlope(layer, p, z, vec2(0.0, 1.0)));
}

#endif
