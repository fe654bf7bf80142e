// One triangle that covers the viewport, generated from gl_VertexID (no buffers):
// vertices (-1,-1), (3,-1), (-1,3). v_uv runs 0..1 across the viewport.
out vec2 v_uv;

void main() {
    vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    v_uv = corner;
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
