// Light geometry (server/scene/lights.py): ray directions in the canvas plane.
#ifndef LIB_LIGHTS_GLSL
#define LIB_LIGHTS_GLSL

const int LIGHT_POINT = 0;
const int LIGHT_DIRECTIONAL = 1;
const float DEGENERATE_PX = 1e-6;
const float OVERHEAD_XY = 1e-6;

// Unit direction from the ray centre toward p; `fallback` where it is undefined.
vec2 rayDirection(int kind, vec3 light, vec2 p, vec2 fallback) {
    if (kind == LIGHT_DIRECTIONAL) {
        float norm = length(light.xy);
        return norm < OVERHEAD_XY ? fallback : -light.xy / norm;
    }
    vec2 offset = p - light.xy;
    float dist = length(offset);
    return dist < DEGENERATE_PX ? fallback : offset / dist;
}

#endif
