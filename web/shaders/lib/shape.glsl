// Shape maps (DESIGN §1): sampling a layer's decoded shape texture. Mirrors
// server/scene/geometry.py.
#ifndef LIB_SHAPE_GLSL
#define LIB_SHAPE_GLSL

// Where the layer lies: canvas point -> local shape-map point, and local field -> canvas.
uniform vec3 u_to_local_x;  // u = dot(u_to_local_x, vec3(p, 1))
uniform vec3 u_to_local_y;
uniform vec2 u_vectors_x;   // N_canvas.x = dot(u_vectors_x, N_local)
uniform vec2 u_vectors_y;

// The shape map decoded once, on the CPU (server/render/uniforms.py: layer_inputs, from
// server/scene/shapemap.py: decode_shape_map), premultiplied: (alpha N0, alpha N1, alpha,
// alpha T) in the scene frame, no flip: texel row i = image row i. (Decoding it here cost
// every sample of every pass: codes, dead zone, conventions.)
uniform sampler2D u_shape;

vec2 toLocal(vec2 p) {
    return vec2(dot(u_to_local_x, vec3(p, 1.0)), dot(u_to_local_y, vec3(p, 1.0)));
}

// Bilinear premultiplied sample at a local point: the ratio gives the alpha-weighted field
// and thickness (the zero ring outside the image cancels out of the ratio). Texels outside
// the image are 0: the fetches are clamped to it and their weights zeroed, which costs the
// CPU rasterisers less than a test per texel.
vec4 shapePremultiplied(vec2 local) {
    vec2 u = local - 0.5;
    vec2 base = floor(u);
    vec2 f = u - base;
    ivec2 c = ivec2(base);
    ivec2 last = textureSize(u_shape, 0) - 1;
    ivec2 c0 = clamp(c, ivec2(0), last);
    ivec2 c1 = clamp(c + 1, ivec2(0), last);
    // per axis, the weights of the lower and upper texel, 0 for one off the image
    vec2 w0 = (1.0 - f) * vec2(equal(c, c0));
    vec2 w1 = f * vec2(equal(c + 1, c1));
    return w0.y * (w0.x * texelFetch(u_shape, c0, 0) + w1.x * texelFetch(u_shape, ivec2(c1.x, c0.y), 0))
        + w1.y * (w0.x * texelFetch(u_shape, ivec2(c0.x, c1.y), 0) + w1.x * texelFetch(u_shape, c1, 0));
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
