// The running mean of a pass's samples at rest (relight.py: Relighter.converge): the mean
// so far moved toward one more sample by its weight, 1 / (samples so far + 1).
uniform sampler2D u_mean;
uniform sampler2D u_sample;
uniform float u_weight;

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    o_color = mix(texelFetch(u_mean, texel, 0), texelFetch(u_sample, texel, 0), u_weight);
}
