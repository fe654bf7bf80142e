// One Hillis-Steele step (radix 4) of the segmented scan along rows (texel (j, a) = sample j
// of ray a): out(j) = in(j - 3 offset) (+) in(j - 2 offset) (+) in(j - offset) (+) in(j).
// The operator keeps (sum since the last segment start, the strongest event seen (2 a
// segment start, 1 a graze), the position of the latest event, whether every sample was
// inside): exact, since the offsets are whole texels.
// The two-level scan (scan_passes.scan_rows): u_block > 0 folds only within aligned blocks of
// u_block samples (its first steps); JOIN 1 (registry: scan_join) is its last pass, each
// sample's in-block fold joined to the scanned totals of the blocks before its own.
#ifndef JOIN
#define JOIN 0
#endif
uniform sampler2D u_source;
uniform int u_offset;
uniform int u_block;          // samples a block (0: fold back to the ray's start)
uniform sampler2D u_blocks;   // JOIN: texel (b, a) = in(0) (+) .. (+) in(u_block (b + 1) - 1)

out vec4 o_color;

// in(left) (+) in(right), left before right along the ray.
vec4 combine(vec4 left, vec4 right) {
    bool restart = right.y > 1.5;
    return vec4(
        restart ? right.x : left.x + right.x,
        max(left.y, right.y),
        right.y > 0.5 ? right.z : left.z,
        min(left.w, right.w)
    );
}

// in(j - k offset) (+) right, or right where j - k offset is before the ray's start (before
// j's block).
vec4 fold(vec4 right, ivec2 texel, int k) {
    int at = texel.x - k * u_offset;
    int first = u_block > 0 ? texel.x - texel.x % u_block : 0;
    vec4 left = texelFetch(u_source, ivec2(max(at, first), texel.y), 0);
    return at >= first ? combine(left, right) : right;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 right = texelFetch(u_source, texel, 0);
#if JOIN == 1
    int block = texel.x / u_block;
    vec4 before = texelFetch(u_blocks, ivec2(max(block - 1, 0), texel.y), 0);
    o_color = block > 0 ? combine(before, right) : right;
#else
    // radix 4: in(j - 3o) (+) in(j - 2o) (+) in(j - o) (+) in(j), from the right, written
    // out and without branches (SwiftShader runs a constant loop as a loop; the rasterisers
    // fetch on both sides of an if anyway)
    right = fold(right, texel, 1);
    right = fold(right, texel, 2);
    right = fold(right, texel, 3);
    o_color = right;
#endif
}
