// The two-level scan's block totals (scan_passes.scan_rows): texel (b, a) is the in-block
// fold of block b's last sample, u_block (b + 1) - 1 (a last block past the ray's drawn
// end holds what is there: no sample of the ray reads it).
uniform sampler2D u_source;
uniform int u_block;

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    int last = min(texel.x * u_block + u_block - 1, textureSize(u_source, 0).x - 1);
    o_color = texelFetch(u_source, ivec2(last, texel.y), 0);
}
