// 8-bit colours and 12-bit normals packed into float32 channels (integers below 2^24 are
// exact in a float), for the packed surface of the real-time paint (surface.frag with
// SURFACE_PACKED): one texel fetch in place of four on CPU rasterisers, which pay per fetch.
#ifndef LIB_PACK_GLSL
#define LIB_PACK_GLSL

float packColor(vec3 c) {
    vec3 q = floor(clamp(c, 0.0, 1.0) * 255.0 + 0.5);
    return q.r + 256.0 * q.g + 65536.0 * q.b;
}

// Unpacking with integer shifts and masks: floor, mod and division cost SwiftShader about
// a fifth of the real-time paint.
vec3 unpackColor(float bits) {
    int u = int(bits);
    return vec3(ivec3(u, u >> 8, u >> 16) & 255) * (1.0 / 255.0);
}

// A unit normal with n.z >= 0 (shading.glsl: shadingNormal) from its x and y.
float packNormal(vec3 n) {
    vec2 q = floor((clamp(n.xy, -1.0, 1.0) * 0.5 + 0.5) * 4095.0 + 0.5);
    return q.x + 4096.0 * q.y;
}

vec3 unpackNormal(float bits) {
    int u = int(bits);
    vec2 q = vec2(ivec2(u & 4095, u >> 12));
    vec2 xy = q * (2.0 / 4095.0) - 1.0;
    return vec3(xy, sqrt(max(0.0, 1.0 - dot(xy, xy))));
}

#endif
