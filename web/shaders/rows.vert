// The drawn part of a ray grid (lib/rows.glsl), generated from gl_VertexID (no buffers):
// two triangles per band of rays, from sample 0 to the band's end, 6 * ROW_BANDS vertices
// in all (bands past the last ray, or with nothing to draw, are empty). The viewport is the
// grid, (0, 0, samples, rays); the corners lie on texel edges, so a band covers exactly the
// texels of its rays before its end.
#include "lib/rows.glsl"

void main() {
    int band = gl_VertexID / 6;
    int corner = gl_VertexID % 6;  // (0, 0) (1, 0) (0, 1), then (1, 0) (1, 1) (0, 1)
    bool right = corner == 1 || corner == 3 || corner == 4;
    bool top = corner == 2 || corner == 4 || corner == 5;
    float x = right ? float(u_band_ends[band]) : 0.0;
    float y = float(min((band + (top ? 1 : 0)) * u_band_rows, u_grid.y));
    gl_Position = vec4(2.0 * vec2(x, y) / vec2(u_grid) - 1.0, 0.0, 1.0);
}
