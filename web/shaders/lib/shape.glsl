// Shape maps (DESIGN §1): decoding and sampling a layer's raw RGBA shape texture.
// Mirrors server/scene/shapemap.py and geometry.py.
#ifndef LIB_SHAPE_GLSL
#define LIB_SHAPE_GLSL

// How the layer's pixels are read.
uniform float u_code_max;   // 255 or 65535 for integer images (dead zone), 0 for floats
uniform int u_convention;   // 0 normal_gl, 1 normal_dx, 2 painted_lit_left
uniform int u_blue;         // 0 thickness, 1 nz_signed, 2 nz_unsigned

// Where the layer lies: canvas point -> local shape-map point, and local field -> canvas.
uniform vec3 u_to_local_x;  // u = dot(u_to_local_x, vec3(p, 1))
uniform vec3 u_to_local_y;
uniform vec2 u_vectors_x;   // N_canvas.x = dot(u_vectors_x, N_local)
uniform vec2 u_vectors_y;

uniform sampler2D u_shape;  // raw shape map, unit floats, no flip: texel row i = image row i

// 2c - 1, with the two integer codes nearest the middle read as exactly 0.
float signedCode(float c) {
    if (u_code_max > 0.0) {
        float code = floor(c * u_code_max + 0.5);
        if (abs(2.0 * code - u_code_max) <= 1.0) {
            return 0.0;
        }
    }
    return 2.0 * c - 1.0;
}

// The one GLSL function that turns GL-convention components into the scene frame (y down).
vec2 decodeField(vec4 texel) {
    float n0 = signedCode(texel.r);
    float n1 = signedCode(texel.g);
    if (u_convention == 1) {
        n1 = -n1;
    } else if (u_convention == 2) {
        n0 = -n0;
    }
    return vec2(n0, -n1);
}

float decodeThickness(vec4 texel) {
    if (u_blue == 1) {
        return clamp(signedCode(texel.b), 0.0, 1.0);
    }
    return texel.b;
}

// Premultiplied (alpha N0, alpha N1, alpha, alpha T) of one texel; 0 outside the image.
vec4 shapeTexel(ivec2 texel) {
    ivec2 size = textureSize(u_shape, 0);
    if (texel.x < 0 || texel.y < 0 || texel.x >= size.x || texel.y >= size.y) {
        return vec4(0.0);
    }
    vec4 raw = texelFetch(u_shape, texel, 0);
    float a = raw.a;
    return vec4(a * decodeField(raw), a, a * decodeThickness(raw));
}

vec2 toLocal(vec2 p) {
    return vec2(dot(u_to_local_x, vec3(p, 1.0)), dot(u_to_local_y, vec3(p, 1.0)));
}

// Bilinear premultiplied sample at a local point: the ratio gives the alpha-weighted field
// and thickness (the zero ring outside the image cancels out of the ratio).
vec4 shapePremultiplied(vec2 local) {
    vec2 u = local - 0.5;
    vec2 base = floor(u);
    vec2 f = u - base;
    ivec2 c = ivec2(base);
    return (1.0 - f.x) * (1.0 - f.y) * shapeTexel(c) + f.x * (1.0 - f.y) * shapeTexel(c + ivec2(1, 0))
        + (1.0 - f.x) * f.y * shapeTexel(c + ivec2(0, 1)) + f.x * f.y * shapeTexel(c + ivec2(1, 1));
}

struct ShapeSample {
    float alpha;
    vec2 field;      // canvas frame
    float thickness; // T in [0, 1]
};

ShapeSample sampleShape(vec2 p) {
    vec4 s = shapePremultiplied(toLocal(p));
    ShapeSample result;
    result.alpha = s.z;
    vec2 local = s.z > 0.0 ? s.xy / s.z : vec2(0.0);
    result.field = vec2(dot(u_vectors_x, local), dot(u_vectors_y, local));
    result.thickness = s.z > 0.0 ? s.w / s.z : 0.0;
    return result;
}

#endif
