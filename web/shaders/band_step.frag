// One Hillis-Steele step (radix 4) of the segmented band scan along rows
// (server/scene/shadow_scan.py: _stretch_scan; texel (j, a) = sample j of ray a). State
// per sample: (low, high) of the latest stretch so far, the sample where it starts (-1
// before any), and the unsegmented prefix max of high. out(j) = in(j - 3 offset) (+) ..
// (+) in(j): exact, whole-texel offsets.
// BAND_FIRST 1 (registry: band_first): the first step, whose source is band_warp's (low,
// high, inside, 0), made state first (a stretch starts at an inside sample after an
// outside one).
// u_block and JOIN 1 (registry: band_join): the two-level scan, as in scan_step.frag.
#ifndef BAND_FIRST
#define BAND_FIRST 0
#endif
#ifndef JOIN
#define JOIN 0
#endif
uniform sampler2D u_source;
uniform int u_offset;
uniform int u_block;          // samples a block (0: fold back to the ray's start)
uniform sampler2D u_blocks;   // JOIN: texel (b, a) = in(0) (+) .. (+) in(u_block (b + 1) - 1)

out vec4 o_color;

const float BIG = 1e30;

vec4 stateAt(ivec2 texel) {
    vec4 s = texelFetch(u_source, texel, 0);
#if BAND_FIRST == 1
    bool inside = s.z > 0.5;
    bool starts = inside && (texel.x == 0 || texelFetch(u_source, texel - ivec2(1, 0), 0).z < 0.5);
    return inside ? vec4(s.x, s.y, starts ? float(texel.x) : -1.0, s.y)
        : vec4(BIG, -BIG, -1.0, -BIG);
#else
    return s;
#endif
}

vec4 combine(vec4 left, vec4 right) {
    bool restart = right.z >= 0.0;
    return vec4(
        restart ? right.xy : vec2(min(left.x, right.x), max(left.y, right.y)),
        restart ? right.z : left.z,
        max(left.w, right.w)
    );
}

// in(j - k offset) (+) right, or right where j - k offset is before the ray's start (before
// j's block).
vec4 fold(vec4 right, ivec2 texel, int k) {
    int at = texel.x - k * u_offset;
    int first = u_block > 0 ? texel.x - texel.x % u_block : 0;
    vec4 left = stateAt(ivec2(max(at, first), texel.y));
    return at >= first ? combine(left, right) : right;
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 right = stateAt(texel);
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
