// The visibility march's tile ceilings (passes.py ceiling_tiles), on the GPU so that a frame
// reads nothing back: per light and TILE_PX tile of the canvas, a height that no casting
// layer's solid exceeds within a march step of the tile, or -1e30 where no solid comes near.
// Every texel within u_reach px of the tile counts (a march piece reaches a step from its far
// end, and a bilinear sample 1 px further), its top base + F0 raised by the tilt's reach
// over a pixel (bilinear samples never exceed their corners), plus 1e-3 for the rounding of
// the march's own sums. Texel (x, i * tilesY + y) is light i's tile (x, y).
#include "lib/solids.glsl"

const int TILE_PX = 8;   // passes.TILE_PX
const float NONE = -1e30;

uniform int u_reach;     // px past the tile that count: ceil(shadow step) + 1

out vec4 o_color;

void main() {
    ivec2 tiles = (u_canvas + TILE_PX - 1) / TILE_PX;
    ivec2 at = ivec2(gl_FragCoord.xy);
    int light = at.y / tiles.y;
    ivec2 tile = ivec2(at.x, at.y - light * tiles.y);
    ivec2 low = max(tile * TILE_PX - u_reach, ivec2(0));
    ivec2 high = min((tile + 1) * TILE_PX + u_reach, u_canvas);
    float best = NONE;
    for (int l = 0; l < MAX_LAYERS; ++l) {
        if (l >= u_layer_count) {
            break;
        }
        if (u_layer_casts[l] < 0.5) {
            continue;
        }
        vec2 tilt = u_layer_tilt[l];
        float slack = abs(tilt.x) + abs(tilt.y);
        ivec2 origin = heightsGrid(l, light).origin;
        for (int y = low.y; y < high.y; ++y) {
            for (int x = low.x; x < high.x; ++x) {
                vec4 t = texelFetch(u_heights, origin + ivec2(x, y), 0);
                float top = layerBase(l, vec2(float(x), float(y)) + 0.5) + t.x + slack;
                best = t.w > 0.5 ? max(best, top) : best;
            }
        }
    }
    o_color = vec4(best > NONE ? best + 1e-3 : NONE, 0.0, 0.0, 1.0);
}
