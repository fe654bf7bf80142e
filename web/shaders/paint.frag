// Shade one layer's covered pixels (DESIGN §4; server/scene/paint.py): barycentric
// diffuse between the dark and light paintings, Blinn-Phong specular, opacity, Fresnel,
// the reflected environment and where refraction looks behind. Three outputs per pixel;
// or (u_over = 1, list order, layers that let nothing through) the layer premultiplied,
// coverage * (FI, 1), drawn with "over" blending straight onto the presented background
// (so in the present pass's flipped rows) where no layer transmits, or onto the compositing
// buffer (u_scene_rows 1: scene rows) where some other layer does.
// What no light changes comes from the surface atlas (surface.frag, once per document).
#include "lib/mips.glsl"
#include "lib/pack.glsl"
#include "lib/shading.glsl"
#include "lib/upsample.glsl"

const int MAX_LIGHTS = 4;
// The light loop's bound: the registry's paint_one_light variant defines it as 1, for
// documents with at most one light (a loop with a constant bound of one costs CPU
// rasterisers such as llvmpipe far less than one bounded by a uniform), and the
// *_two_lights variants as 2 (the unrolled bodies past the light count run anyway: the
// demo's two-light paint at 1024², quarter level, 41 -> 29 ms).
#ifndef LIGHT_LOOP
#define LIGHT_LOOP 4  // MAX_LIGHTS (a macro: #if compares it)
#endif
// The real-time variants (registry: paint_over, paint_over_merged) compile only what they
// use, since llvmpipe runs both sides of every branch. PAINT_OVER 1: only the "over"
// output (u_over is 1). GEOMETRY: where heights, visibility and AO come from: 0 and 1 the
// canvas-size atlases, 2 the merged small atlas (upsampleMerged: a row per light; every
// reduced frame painted straight onto the composite reads it).
#ifndef PAINT_OVER
#define PAINT_OVER 0
#endif
#ifndef GEOMETRY
#define GEOMETRY 0
#endif
// SURFACE_PACKED 1 (with GEOMETRY 2): the surface from surface_packed's one texel (8-bit
// colours, 12-bit normals; layers without a specular image). BACKGROUND 1: the background
// is the colour u_background_color (no texture fetch).
#ifndef SURFACE_PACKED
#define SURFACE_PACKED 0
#endif
#ifndef BACKGROUND
#define BACKGROUND 0
#endif
// SPECULAR 0: no specular term (layers with specular 0 and no specular image; the pow and
// the half vector cost llvmpipe a quarter of the packed paint).
#ifndef SPECULAR
#define SPECULAR 1
#endif
const int LIGHT_POINT = 0;

uniform vec2 u_origin;
uniform int u_layer;
uniform ivec2 u_canvas;
uniform sampler2D u_prepared;   // atlas (field.xy, alpha, base) at (l*W, 0)
uniform sampler2D u_heights;    // atlas (F0, F1, alpha, domain) at (l*W, i*H)
uniform sampler2D u_vis;        // atlas (vis of lights 0..3) at (l*W, 0)
uniform sampler2D u_ao;         // atlas (ao) at (l*W, 0)

uniform int u_light_count;
uniform int u_light_kinds[MAX_LIGHTS];
uniform vec3 u_lights[MAX_LIGHTS];
uniform vec3 u_light_colors[MAX_LIGHTS];   // colour * intensity
uniform float u_light_decays[MAX_LIGHTS];
uniform float u_ambient;
uniform vec3 u_toward;          // unit vector from the canvas centre toward the primary light

uniform sampler2D u_surface_dark;      // (dark.rgb, opacity)
uniform sampler2D u_surface_light;     // (light.rgb, coverage)
uniform sampler2D u_surface_normal;    // (n.xyz, base)
uniform sampler2D u_surface_specular;  // (ks.rgb, F0 - F1)
uniform int u_over;
uniform int u_scene_rows;       // over: 1 onto the compositing buffer (scene rows, no flip)
uniform int u_under;            // over: 1 for the bottom layer, drawn unblended over u_background
uniform sampler2D u_background; // premultiplied, texel row i = scene row i
uniform vec4 u_background_color;  // BACKGROUND 1: the premultiplied background colour
uniform sampler2D u_surface_packed;  // SURFACE_PACKED 1: (light, dark, n packed, coverage)

uniform float u_s;
uniform vec2 u_ramp;
uniform float u_specular;       // 0 when specular is off (ks is in the surface)
uniform float u_shininess;
uniform int u_refraction_mode;  // -1 off, 0 linear, 1 snell
uniform float u_refraction_a;
uniform float u_ior;
uniform float u_gap;
uniform int u_reflection_mode;  // -1 off, 0 field, 1 plane
uniform float u_env_distance;
uniform float u_env_slide;
uniform float u_gloss;
uniform float u_translucency;
uniform float u_translucency_blur;
uniform int u_fresnel_mode;     // 0 knots, 1 schlick
uniform vec4 u_fresnel_x;
uniform vec4 u_fresnel_y;
uniform float u_fresnel_bias;

uniform int u_opaque_document;  // 1: no layer transmits, only o_color is used

uniform sampler2D u_env;        // mip atlas of the environment
uniform ivec2 u_env_size;
uniform int u_env_levels;

layout(location = 0) out vec4 o_color;     // (FI, opacity)
#if PAINT_OVER == 0
layout(location = 1) out vec4 o_reflect;   // (EI(R), Fresnel f)
layout(location = 2) out vec4 o_refract;   // (T(p), blur LOD, coverage)
#endif

// One light's diffuse ramp (and Blinn-Phong specular) at `point`, added to total and spec.
// A point light at `light`, or a directional one along it: one formula for both, the
// direction toward `light - w * point` (w = 0 for a directional light), so that no branch on
// the kind runs both its sides on the CPU rasterisers.
void addLight(int kind, vec3 light, vec3 gain, float decay, vec3 point, vec3 n, vec3 ks,
              float maxSide, inout vec3 total, inout vec3 spec) {
    float w = kind == LIGHT_POINT ? 1.0 : 0.0;
    vec3 delta = light - w * point;
    float distance = length(delta);
    vec3 l = distance > 0.0 ? delta / distance : vec3(0.0, 0.0, 1.0);
    gain /= 1.0 + w * decay * distance / maxSide;
    float cosine = dot(n, l);
    total += ramp(cosine, u_ramp) * gain;
#if SPECULAR == 1
    if (u_specular > 0.0 && cosine > 0.0) {
        vec3 h = l + vec3(0.0, 0.0, 1.0);
        h /= max(length(h), 1e-12);
        spec += ks * pow(clamp(dot(n, h), 0.0, 1.0), u_shininess) * gain;
    }
#endif
}

// The over output: the layer premultiplied, and the bottom layer over the background.
vec4 overColor(vec4 layer, float coverage, ivec2 texel) {
#if BACKGROUND == 1
    vec4 background = u_background_color;
#else
    vec4 background = texelFetch(u_background, texel, 0);
#endif
    return u_under == 1 ? layer + (1.0 - coverage) * background : layer;
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    if ((PAINT_OVER == 1 || u_over == 1) && u_scene_rows == 0) {
        // drawn over the presented background: framebuffer row r shows scene row H-1-r
        p.y = float(u_canvas.y) - p.y;
    }
    ivec2 texel = ivec2(p);
    ivec2 column = ivec2(u_layer * u_canvas.x, 0);
#if SURFACE_PACKED == 1
    vec4 surface = texelFetch(u_surface_packed, column + texel, 0);
    float coverage = surface.w;
#else
    vec4 lightCoverage = texelFetch(u_surface_light, column + texel, 0);
    float coverage = lightCoverage.a;
#endif
    if (coverage <= 0.0) {
        o_color = PAINT_OVER == 1 || u_over == 1 ? overColor(vec4(0.0), 0.0, texel) : vec4(0.0);
#if PAINT_OVER == 0
        o_reflect = vec4(0.0);
        o_refract = vec4(0.0);
#endif
        return;
    }
#if SURFACE_PACKED == 1
    vec3 light = unpackColor(surface.x);
    vec3 dark = unpackColor(surface.y);
    vec3 n = unpackNormal(surface.z);
    vec3 ks = vec3(u_specular);
#else
    vec3 light = lightCoverage.rgb;
    vec4 darkOpacity = texelFetch(u_surface_dark, column + texel, 0);
    vec3 dark = darkOpacity.rgb;
    vec4 normalBase = texelFetch(u_surface_normal, column + texel, 0);
    vec3 n = normalBase.xyz;
    vec4 specular = texelFetch(u_surface_specular, column + texel, 0);
    vec3 ks = specular.rgb;
#endif
#if GEOMETRY == 2
    float base = 0.0;  // the merged height is base + F0
    Upsampled g = upsampleMerged(p, u_layer, 0);
    vec4 vis = g.vis;
    float ao = g.ao;
    float firstHeight = g.heights.x;
#else
    float base = normalBase.w;
    vec4 vis = texelFetch(u_vis, column + texel, 0);
    float ao = texelFetch(u_ao, column + texel, 0).r;
    float firstHeight = texelFetch(u_heights, column + texel, 0).x;
#endif
    float maxSide = float(max(u_canvas.x, u_canvas.y));
    vec3 total = vec3(u_ambient);
    vec3 spec = vec3(0.0);
#if LIGHT_LOOP == 1
    // one light, straight-line code: SwiftShader pays for a loop's break and for indexing
    // the light arrays with its counter (1024², quarter level: 50 -> 30 ms for this pass)
    addLight(u_light_kinds[0], u_lights[0], u_light_colors[0] * vis.x, u_light_decays[0],
        vec3(p, base + firstHeight), n, ks, maxSide, total, spec);
#else
    for (int i = 0; i < LIGHT_LOOP; ++i) {
        if (i >= u_light_count) {
            break;
        }
        float f0 = firstHeight;
        float seen = vis[i];
#if GEOMETRY == 2
        if (i > 0) {
            // base + F0 and the visibility of light i (its merged atlas's row)
            Upsampled gi = upsampleMergedExtra(p, u_layer, i);
            f0 = gi.heights.x;
            seen = gi.vis.x;
        }
#else
        if (i > 0) {
            f0 = texelFetch(u_heights, ivec2(u_layer * u_canvas.x, i * u_canvas.y) + texel, 0).x;
        }
#endif
        addLight(u_light_kinds[i], u_lights[i], u_light_colors[i] * seen, u_light_decays[i],
            vec3(p, base + f0), n, ks, maxSide, total, spec);
    }
#endif
    vec3 w = clamp(total, 0.0, 1.0) * ao;
    vec3 fi = dark + (light - dark) * w + spec;
#if PAINT_OVER == 1
    o_color = overColor(coverage * vec4(fi, 1.0), coverage, texel);
}
#else
    float opacity = darkOpacity.a;
    if (u_over == 1) {
        o_color = overColor(coverage * vec4(fi, 1.0), coverage, texel);
        o_reflect = vec4(0.0);
        o_refract = vec4(0.0);
        return;
    }
    o_color = vec4(fi, opacity);
    if (u_opaque_document == 1) {
        // nothing transmits: compose_opaque reads only o_color
        o_reflect = vec4(0.0);
        o_refract = vec4(0.0);
        return;
    }
    vec4 prepared = texelFetch(u_prepared, column + texel, 0);
    vec2 field = prepared.xy;
#if GEOMETRY == 2
    float thick = specular.w;  // F0 - F1 does not depend on the light (surface.frag)
#else
    vec4 primary = texelFetch(u_heights, column + texel, 0);
    float thick = primary.x - primary.y;
#endif
    vec2 offset = u_refraction_mode < 0 ? vec2(0.0)
        : refractionOffset(u_refraction_mode, u_refraction_a, u_ior, u_gap, field, n, thick);
    vec2 envUv;
    if (u_reflection_mode == 1) {
        float nz = max(n.z, 1e-3);
        envUv = (p + u_env_distance * n.xy / nz) / vec2(u_canvas);
    } else {
        vec2 slide = u_env_slide * u_toward.xy / (SLIDE_Z_BIAS + abs(u_toward.z));
        envUv = 0.5 + 0.5 * u_s * field - slide;
    }
    vec3 reflected = sampleLod(u_env, u_env_size, u_env_levels, wrapMirror(envUv), u_gloss).rgb;
    float f = u_reflection_mode < 0 ? 0.0
        : fresnelWeight(n.z, u_fresnel_mode, u_fresnel_x, u_fresnel_y, u_fresnel_bias);
    float blur = u_translucency + u_translucency_blur * length(offset) / maxSide;
    o_reflect = vec4(reflected, f);
    o_refract = vec4(p + offset, blur, coverage);
}
#endif
