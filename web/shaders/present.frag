// Present: the last pass, into a framebuffer meant to be seen (the browser canvas, or
// the server's output). Render targets keep scene row i in texel row i; a visible
// framebuffer's row 0 is the bottom of the screen, so scene row i goes to row H-1-i
// here. Python's readback flips once more (server/render/readback.py) to get row 0 = top.
uniform sampler2D u_source;

out vec4 o_color;

void main() {
    ivec2 size = textureSize(u_source, 0);
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    o_color = texelFetch(u_source, ivec2(pixel.x, size.y - 1 - pixel.y), 0);
}
