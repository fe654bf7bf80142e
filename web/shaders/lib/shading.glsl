// Per-pixel shading terms (DESIGN §4; server/scene/shading.py and shapemap.shading_normals).
#ifndef LIB_SHADING_GLSL
#define LIB_SHADING_GLSL

const float SLIDE_Z_BIAS = 0.1;

vec3 shadingNormal(vec2 field, float s) {
    vec2 scaled = s * field;
    float nz = sqrt(max(0.0, 1.0 - dot(scaled, scaled)));
    vec3 n = vec3(scaled, nz);
    float len = length(n);
    return len > 0.0 ? n / len : n;
}

float ramp(float x, vec2 knots) {
    return clamp((x - knots.x) / (knots.y - knots.x), 0.0, 1.0);
}

// Piecewise-linear curve through 4 knots with ascending positions xs (np.interp).
float knotCurve(float c, vec4 xs, vec4 ys) {
    if (c <= xs.x) {
        return ys.x;
    }
    if (c >= xs.w) {
        return ys.w;
    }
    for (int i = 0; i < 3; ++i) {
        float x0 = xs[i];
        float x1 = xs[i + 1];
        if (c < x1) {
            return x1 - x0 > 0.0 ? ys[i] + (c - x0) / (x1 - x0) * (ys[i + 1] - ys[i]) : ys[i + 1];
        }
    }
    return ys.w;
}

// mode 0: knots (xs ascending, ys); mode 1: Schlick with f0 = ys.x. Then the bias phi.
float fresnelWeight(float c, int mode, vec4 xs, vec4 ys, float phi) {
    c = clamp(c, 0.0, 1.0);
    float f = mode == 1 ? ys.x + (1.0 - ys.x) * pow(1.0 - c, 5.0) : knotCurve(c, xs, ys);
    return phi > 0.0 ? phi + (1.0 - phi) * f : (1.0 + phi) * f;
}

// mode 0 linear: -a * thick * N; mode 1 snell: refract (0, 0, -1) with eta = 1/ior.
vec2 refractionOffset(int mode, float a, float ior, float gap, vec2 field, vec3 n, float thick) {
    if (mode == 0) {
        return -a * thick * field;
    }
    float eta = 1.0 / ior;
    float cosI = n.z;
    float k = 1.0 - eta * eta * (1.0 - cosI * cosI);
    vec3 t = eta * vec3(0.0, 0.0, -1.0) + (eta * cosI - sqrt(max(k, 0.0))) * n;
    return t.xy / max(abs(t.z), 1e-6) * (thick + gap);
}

#endif
