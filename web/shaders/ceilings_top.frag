// The highest of one light's tile ceilings (ceilings.frag), at texel (0, light): above it no
// casting solid reaches anywhere, and the march stops (passes.py ceiling_tiles).
const int TILE_PX = 8;   // passes.TILE_PX

uniform sampler2D u_tiles;  // ceilings.frag's tiles: light i's rows from i * tilesY
uniform ivec2 u_canvas;

out vec4 o_color;

void main() {
    ivec2 tiles = (u_canvas + TILE_PX - 1) / TILE_PX;
    int light = int(gl_FragCoord.y);
    float best = -1e30;
    for (int y = 0; y < tiles.y; ++y) {
        for (int x = 0; x < tiles.x; ++x) {
            best = max(best, texelFetch(u_tiles, ivec2(x, light * tiles.y + y), 0).x);
        }
    }
    o_color = vec4(best, 0.0, 0.0, 1.0);
}
