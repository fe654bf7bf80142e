// 8-bit colours and 12-bit normals packed into float32 channels (integers below 2^24 are
// exact in a float), for the packed surface of the real-time paint (surface.frag with
// SURFACE_PACKED): one texel fetch in place of four on CPU rasterisers, which pay per fetch.
#ifndef LIB_PACK_GLSL
#define LIB_PACK_GLSL

float packColor(vec3 c) {
    vec3 q = floor(clamp(c, 0.0, 1.0) * 255.0 + 0.5);
    return q.r + 256.0 * q.g + 65536.0 * q.b;
}

vec3 unpackColor(float bits) {
    return mod(floor(bits / vec3(1.0, 256.0, 65536.0)), 256.0) / 255.0;
}

// A unit normal with n.z >= 0 (shading.glsl: shadingNormal) from its x and y.
float packNormal(vec3 n) {
    vec2 q = floor((clamp(n.xy, -1.0, 1.0) * 0.5 + 0.5) * 4095.0 + 0.5);
    return q.x + 4096.0 * q.y;
}

vec3 unpackNormal(float bits) {
    vec2 q = vec2(mod(bits, 4096.0), floor(bits / 4096.0));
    vec2 xy = q / 4095.0 * 2.0 - 1.0;
    return vec3(xy, sqrt(max(0.0, 1.0 - dot(xy, xy))));
}

#endif
