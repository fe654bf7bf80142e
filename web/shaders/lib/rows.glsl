// The rows of a ray grid drawn only as far along as the region the grid serves reaches
// (server/render/scan_passes.py: row_ends). The rays are cut into ROW_BANDS bands of
// u_band_rows rays each; band b's rays are drawn from sample 0 up to (not including)
// u_band_ends[b], which lies a margin past the farthest point of the region (the layer's
// rectangle, or the canvas) that its rays or their neighbours reach. Every reader of a grid
// reads a sample no farther along its ray than one it serves, or earlier samples of the
// same ray (the scans' steps), so the texels past the ends, never drawn, are never read.
#ifndef LIB_ROWS_GLSL
#define LIB_ROWS_GLSL

const int ROW_BANDS = 64;            // scan_passes.ROW_BANDS

uniform ivec2 u_grid;                // the grid: samples per ray, rays
uniform int u_band_rows;             // rays per band
uniform int u_band_ends[ROW_BANDS];  // samples drawn on each band's rays

// Samples drawn on ray a.
int rowEnd(int a) {
    return u_band_ends[min(a / u_band_rows, ROW_BANDS - 1)];
}

#endif
