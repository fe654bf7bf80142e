// One mip level from the one above it: the 2x2 box filter, clamped at the edges (which is
// numpy's "repeat the last row or column" on odd sizes).
uniform sampler2D u_source;

out vec4 o_color;

void main() {
    ivec2 size = textureSize(u_source, 0);
    ivec2 base = 2 * ivec2(gl_FragCoord.xy);
    vec4 sum = vec4(0.0);
    for (int k = 0; k < 4; ++k) {
        ivec2 texel = clamp(base + ivec2(k & 1, k >> 1), ivec2(0), size - 1);
        sum += texelFetch(u_source, texel, 0);
    }
    o_color = 0.25 * sum;
}
