// One Hillis-Steele step of the segmented scan along rows (texel (j, a) = sample j of ray
// a): out(j) = in(j - offset) (+) in(j). The operator keeps (sum since the last segment
// start, the strongest event seen (2 a segment start, 1 a graze), the position of the
// latest event, whether every sample was inside): exact, since the offsets are whole
// texels.
uniform sampler2D u_source;
uniform int u_offset;

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 right = texelFetch(u_source, texel, 0);
    if (texel.x < u_offset) {
        o_color = right;
        return;
    }
    vec4 left = texelFetch(u_source, texel - ivec2(u_offset, 0), 0);
    bool restart = right.y > 1.5;
    o_color = vec4(
        restart ? right.x : left.x + right.x,
        max(left.y, right.y),
        right.y > 0.5 ? right.z : left.z,
        min(left.w, right.w)
    );
}
