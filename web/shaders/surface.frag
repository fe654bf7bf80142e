// What shading needs of a layer that no light changes (server/scene/paint.py), once per
// document: the dark and light paintings on the canvas grid, opacity, the shading normal,
// the specular strength. paint.frag reads it every frame.
// o_colors  = (dark.rgb, opacity), (light.rgb, coverage), (n.xyz, base), (ks.rgb, F0 - F1):
// the layer's thickness s2 T size (heights.frag's F1 = F0 - s2 T size, whatever the light),
// which the reduced paint of transmitting layers reads (paint.frag, GEOMETRY 2).
// SURFACE_PACKED 1 (registry: surface_packed, for paint_over_packed): one output,
// (light, dark, n) packed (lib/pack.glsl) and coverage, for layers without a specular image.
#ifndef SURFACE_PACKED
#define SURFACE_PACKED 0
#endif
#include "lib/pack.glsl"
#include "lib/shape.glsl"
#include "lib/sampling.glsl"
#include "lib/shading.glsl"

uniform vec2 u_origin;
uniform int u_layer;
uniform ivec2 u_canvas;
uniform sampler2D u_prepared;   // atlas (field.xy, alpha, base) at (l*W, 0)

uniform int u_paint_mode;       // 0 dark + light, 1 albedo, 2 material colour
uniform sampler2D u_dark_image;
uniform sampler2D u_light_image;
uniform vec3 u_color;
uniform vec3 u_shadow_tint;
uniform int u_has_specular_image;
uniform sampler2D u_specular_image;
uniform int u_has_transparency_image;
uniform sampler2D u_transparency_image;
uniform float u_s;
uniform float u_specular;       // 0 when specular is off
uniform float u_opacity;
uniform vec3 u_material_opacity;
uniform float u_s2;
uniform float u_size_px;  // D_layer: the layer's larger side in canvas pixels

#if SURFACE_PACKED == 1
layout(location = 0) out vec4 o_packed;
#else
layout(location = 0) out vec4 o_dark;
layout(location = 1) out vec4 o_light;
layout(location = 2) out vec4 o_normal;
layout(location = 3) out vec4 o_specular;
#endif

vec3 paintingAt(sampler2D image, vec2 uv) {
    ivec2 size = textureSize(image, 0);
    return bilinearGrid(image, Grid(ivec2(0), size), uv * vec2(size)).rgb;
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    vec4 prepared = texelFetch(u_prepared, ivec2(u_layer * u_canvas.x, 0) + ivec2(p), 0);
    if (prepared.z <= 0.0) {
#if SURFACE_PACKED == 1
        o_packed = vec4(0.0);
#else
        o_dark = vec4(0.0);
        o_light = vec4(0.0);
        o_normal = vec4(0.0);
        o_specular = vec4(0.0);
#endif
        return;
    }
    vec2 uv = toLocal(p) / vec2(textureSize(u_shape, 0));
    vec3 dark;
    vec3 light;
    if (u_paint_mode == 0) {
        dark = paintingAt(u_dark_image, uv);
        light = paintingAt(u_light_image, uv);
    } else {
        vec3 albedo = u_paint_mode == 1 ? paintingAt(u_light_image, uv) : u_color;
        dark = albedo * u_shadow_tint;
        light = albedo;
    }
    vec3 ks = vec3(u_specular);
    if (u_has_specular_image == 1) {
        ks *= paintingAt(u_specular_image, uv);
    }
    float opacity = u_opacity;
    if (u_has_transparency_image == 1) {
        vec3 m = paintingAt(u_transparency_image, uv);
        vec3 factors = 1.0 - m + u_material_opacity * m;
        opacity *= factors.r * factors.g * factors.b;
    }
    float coverage = clamp(prepared.z, 0.0, 1.0);
    vec3 n = shadingNormal(prepared.xy, u_s);
#if SURFACE_PACKED == 1
    o_packed = vec4(packColor(light), packColor(dark), packNormal(n), coverage);
#else
    o_dark = vec4(dark, opacity);
    o_light = vec4(light, coverage);
    o_normal = vec4(n, prepared.w);
    o_specular = vec4(ks, u_s2 * sampleShape(p).thickness * u_size_px);
#endif
}
