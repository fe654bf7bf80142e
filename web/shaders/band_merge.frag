// Visibility of one light from the accumulated blocked flags (written to one channel of the
// visibility atlas through the colour mask).
uniform sampler2D u_blocked;
uniform vec2 u_origin;

out vec4 o_color;

void main() {
    float blocked = texelFetch(u_blocked, ivec2(gl_FragCoord.xy - u_origin), 0).x;
    o_color = vec4(1.0 - blocked);
}
