// The reduced-resolution geometry in one texture per light, for the real-time paint
// variants (lib/upsample.glsl: upsampleMerged), premultiplied for one bilinear fetch: row i
// (of the small canvas's height, as the heights atlas's rows) holds, per texel of the small
// atlases, w * (base + F0 of light i: the front's height, visibility of light i, AO, 1),
// w = 1 inside the layer's domain and OUTSIDE_WEIGHT outside it (there visibility and AO are
// 1), so that a bilinear fetch divided by its .w is the inside texels' blend wherever one is
// near, and the plain blend of the heights where none is. u_with_ao 0: the AO is 1 (the
// merged atlas of the lights past the first, Quality.extra_lights_scale: paint takes the
// AO from the first light's atlas, and that canvas has none).
uniform int u_with_ao;
uniform sampler2D u_small_heights;  // (F0, F1, alpha, domain), light i in row i
uniform sampler2D u_small_vis;      // light i in channel i
uniform sampler2D u_small_ao;
uniform sampler2D u_small_prepared; // (field.xy, alpha, base): one row

out vec4 o_color;

const float OUTSIDE_WEIGHT = 1e-6;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    int rows = textureSize(u_small_prepared, 0).y;
    int light = texel.y / rows;
    ivec2 layerTexel = ivec2(texel.x, texel.y - light * rows);
    vec4 heights = texelFetch(u_small_heights, texel, 0);
    bool inside = heights.w > 0.5;
    vec4 value = vec4(
        texelFetch(u_small_prepared, layerTexel, 0).w + heights.x,
        inside ? texelFetch(u_small_vis, layerTexel, 0)[light] : 1.0,
        inside && u_with_ao == 1 ? texelFetch(u_small_ao, layerTexel, 0).x : 1.0,
        1.0
    );
    o_color = (inside ? 1.0 : OUTSIDE_WEIGHT) * value;
}
