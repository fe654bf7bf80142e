// Heights premultiplied by their domain, for one bilinear fetch per sample (lib/solids.glsl
// solidAt with FILTERED_HEIGHTS, the reduced levels' AO and march): (F0·d, F1·d, alpha, d)
// of each texel (F0, F1, alpha, domain) of the heights atlas's rows drawn (the AO's: row 0),
// so that a filtered fetch gives maskedHeights' sums: masked F0 = x / w, masked F1 = y / w,
// alpha = z.
uniform sampler2D u_heights;

out vec4 o_color;

void main() {
    vec4 t = texelFetch(u_heights, ivec2(gl_FragCoord.xy), 0);
    o_color = vec4(t.xy * t.w, t.z, t.w);
}
