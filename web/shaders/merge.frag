// The reduced-resolution geometry of light 0 in one texture, for the real-time paint
// variants (lib/upsample.glsl: upsampleMerged): per texel of the small atlases,
// (base + F0 of light 0: the front's height, visibility of light 0, AO, domain).
uniform sampler2D u_small_heights;  // (F0, F1, alpha, domain), light 0 in row 0
uniform sampler2D u_small_prepared; // (field.xy, alpha, base)
uniform sampler2D u_small_vis;
uniform sampler2D u_small_ao;

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 heights = texelFetch(u_small_heights, texel, 0);
    o_color = vec4(
        texelFetch(u_small_prepared, texel, 0).w + heights.x,
        texelFetch(u_small_vis, texel, 0).x,
        texelFetch(u_small_ao, texel, 0).x,
        heights.w
    );
}
