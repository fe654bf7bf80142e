// Copy a texture into a rectangle of a larger one (the viewport is the rectangle).
uniform sampler2D u_source;
uniform ivec2 u_offset;   // the rectangle's corner in the target

out vec4 o_color;

void main() {
    o_color = texelFetch(u_source, ivec2(gl_FragCoord.xy) - u_offset, 0);
}
