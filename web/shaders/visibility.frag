// Visibility of up to 4 lights from one layer's front surface (DESIGN §3;
// server/scene/shadows.py): the segment toward each light is marched over its projection;
// between samples segment and solids are linear, and a piece is blocked where it is inside
// some casting layer's [F1, F0]. Soft lights: the fraction of rays across the light's
// angular diameter (in the vertical plane through the receiver and the light) that pass.
#include "lib/solids.glsl"
#include "lib/lights.glsl"
#include "lib/march.glsl"

const int MAX_LIGHTS = 4;
const int MAX_RAYS = 32;
// The layer loops' bound: the registry's visibility_layers4 defines it as 4, for documents of
// at most four layers. A constant bound lets CPU rasterisers such as llvmpipe unroll the
// loops and keep the per-layer arrays in registers, not memory (the demo's floor at 512²,
// quarter horizon AO level: 26 -> 14.5 ms).
#ifndef LAYER_LOOP
#define LAYER_LOOP 8  // MAX_LAYERS
#endif
const float SELF_EXCLUSION_PX = 1.0;
const float MAX_ELEVATION = 1.5706218;  // 89.99 degrees
const float BIG = 1e30;
const int TILE_PX = 8;                     // passes.TILE_PX

uniform vec2 u_origin;
uniform int u_receiver;
uniform int u_light_count;
uniform int u_light_kinds[MAX_LIGHTS];
uniform vec3 u_lights[MAX_LIGHTS];
uniform float u_light_radii[MAX_LIGHTS];   // point: radius (px); directional: angular radius (rad)
uniform int u_light_rays[MAX_LIGHTS];      // 1 = hard shadow
uniform float u_shadow_step;
uniform float u_ray_phase;                 // soft ray m at (m + u_ray_phase) / rays across the light (0.5: centred)
uniform float u_ceilings[MAX_LIGHTS];      // highest point of any casting solid, per light
uniform sampler2D u_tiles;                 // per light and tile, the highest any solid reaches near it (passes.ceilings)
uniform int u_light_skip[MAX_LIGHTS];      // 1: this light's shadows come from the band scan

out vec4 o_color;

// The height no casting solid exceeds within a march step of the tile holding q.
float tileCeiling(int light, vec2 q) {
    ivec2 tiles = (u_canvas + TILE_PX - 1) / TILE_PX;
    ivec2 tile = clamp(ivec2(floor(q / float(TILE_PX))), ivec2(0), tiles - 1);
    return texelFetch(u_tiles, tile + ivec2(0, light * tiles.y), 0).x;
}

// Distance from q along the unit e to the border of q's tile.
float tileExit(vec2 q, vec2 e) {
    vec2 low = floor(q / float(TILE_PX)) * float(TILE_PX);
    vec2 high = low + float(TILE_PX);
    float big = 1e30;
    float tx = e.x > 0.0 ? (high.x - q.x) / e.x : (e.x < 0.0 ? (low.x - q.x) / e.x : big);
    float ty = e.y > 0.0 ? (high.y - q.y) / e.y : (e.y < 0.0 ? (low.y - q.y) / e.y : big);
    return min(tx, ty);
}

float lightVisibility(int light, vec2 p, float z) {
    int kind = u_light_kinds[light];
    vec3 l = u_lights[light];
    vec2 e;
    float reach;
    float beta;
    float alpha;
    float zTop;
    if (kind == LIGHT_DIRECTIONAL) {
        float horizontal = length(l.xy);
        bool vertical = horizontal < 1e-6;
        e = vertical ? vec2(0.0) : l.xy / horizontal;
        reach = vertical ? 0.0 : exitDistance(p, e, u_canvas);
        beta = atan(l.z, horizontal);
        alpha = u_light_radii[light];
        zTop = BIG;
    } else {
        vec2 o = l.xy - p;
        float tLight = length(o);
        e = tLight > 1e-9 ? o / tLight : vec2(0.0);
        reach = min(tLight, exitDistance(p, e, u_canvas));
        beta = atan(l.z - z, tLight);
        float distance = sqrt(tLight * tLight + (l.z - z) * (l.z - z));
        alpha = asin(clamp(u_light_radii[light] / max(distance, 1e-9), 0.0, 1.0));
        zTop = l.z;
    }
    int rays = u_light_rays[light];
    float slopes[MAX_RAYS];
    for (int m = 0; m < MAX_RAYS; ++m) {
        float offset = rays == 1 ? 0.0 : (float(m) + u_ray_phase) / float(rays) * 2.0 - 1.0;
        slopes[m] = tan(clamp(beta + alpha * offset, -MAX_ELEVATION, MAX_ELEVATION));
    }
    uint full = rays >= 32 ? 0xffffffffu : (1u << uint(rays)) - 1u;
    uint blocked = 0u;
    if (reach < 1e-9) {
        for (int k = 0; k < LAYER_LOOP; ++k) {
            if (k >= u_layer_count) {
                break;
            }
            if (u_layer_casts[k] < 0.5 || k == u_receiver) {
                continue;
            }
            bool inside;
            float bottom;
            float top;
            solidAt(k, light, p, inside, bottom, top);
            if (inside && zTop >= bottom && z <= top) {
                blocked = full;
            }
        }
    }
    bool prevIn[LAYER_LOOP];
    float prevBottom[LAYER_LOOP];
    float prevTop[LAYER_LOOP];
    for (int k = 0; k < LAYER_LOOP; ++k) {
        if (k >= u_layer_count) {
            break;
        }
        prevIn[k] = false;
        prevBottom[k] = 0.0;
        prevTop[k] = 0.0;
        if (u_layer_casts[k] > 0.5) {
            solidAt(k, light, p, prevIn[k], prevBottom[k], prevTop[k]);
        }
    }
    float lowest = slopes[0];
    for (int m = 1; m < MAX_RAYS; ++m) {
        if (m < rays) {
            lowest = min(lowest, slopes[m]);
        }
    }
    int steps = int(ceil(reach / u_shadow_step));
    bool prevValid = true;  // prevIn, prevBottom, prevTop hold the solids at the piece's start
    int s = 0;              // the piece [s, s + 1] steps from the receiver
    for (int iteration = 0; iteration < steps; ++iteration) {
        float ta = float(s) * u_shadow_step;
        float tb = min(reach, ta + u_shadow_step);
        // once the lowest ray has risen above every solid nothing can block it any more
        if (s >= steps || tb <= ta || blocked == full || z + ta * lowest > u_ceilings[light]) {
            break;
        }
        vec2 q = p + tb * e;
        // Where even the lowest ray passes above every solid near q's tile, no piece whose
        // far end lies in the tile can block a ray: jump to the piece that leaves the tile
        // (to the next piece where the lowest ray dips below the ceiling before the exit).
        // The pieces tested are those the plain march tests, each with the same samples.
        float ceiling = tileCeiling(light, q);
        if (z + min(ta * lowest, tb * lowest) > ceiling) {
            float leave = tb + tileExit(q, e);
            float skipTo = z + leave * lowest > ceiling ? min(leave, reach) : tb;
            s = max(s + 1, int(floor(skipTo / u_shadow_step)));
            prevValid = false;
            continue;
        }
        if (!prevValid) {
            // the solids at ta, as the step before would have left them
            vec2 a = p + min(reach, float(s - 1) * u_shadow_step + u_shadow_step) * e;
            for (int k = 0; k < LAYER_LOOP; ++k) {
                if (k >= u_layer_count) {
                    break;
                }
                if (u_layer_casts[k] > 0.5) {
                    solidAt(k, light, a, prevIn[k], prevBottom[k], prevTop[k]);
                }
            }
            prevValid = true;
        }
        s += 1;
        for (int k = 0; k < LAYER_LOOP; ++k) {
            if (k >= u_layer_count) {
                break;
            }
            if (u_layer_casts[k] < 0.5) {
                continue;
            }
            bool inside;
            float bottom;
            float top;
            solidAt(k, light, q, inside, bottom, top);
            if (k != u_receiver || ta >= SELF_EXCLUSION_PX) {
                for (int m = 0; m < MAX_RAYS; ++m) {
                    if (m >= rays) {
                        break;
                    }
                    float za = z + ta * slopes[m];
                    float zb = z + tb * slopes[m];
                    if (pieceHits(prevIn[k], prevBottom[k], prevTop[k], inside, bottom, top, za, zb)) {
                        blocked |= 1u << uint(m);
                    }
                }
            }
            prevIn[k] = inside;
            prevBottom[k] = bottom;
            prevTop[k] = top;
        }
    }
    int count = 0;
    for (int m = 0; m < MAX_RAYS; ++m) {
        if (m < rays && (blocked & (1u << uint(m))) != 0u) {
            count += 1;
        }
    }
    return 1.0 - float(count) / float(rays);
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    vec4 own = texelFetch(u_heights, heightsGrid(u_receiver, 0).origin + ivec2(p), 0);
    vec4 result = vec4(1.0);
    if (own.z > 0.0) {
        for (int i = 0; i < MAX_LIGHTS; ++i) {
            if (i >= u_light_count) {
                break;
            }
            if (u_light_skip[i] == 1) {
                continue;
            }
            vec4 mine = texelFetch(u_heights, heightsGrid(u_receiver, i).origin + ivec2(p), 0);
            result[i] = lightVisibility(i, p, layerBase(u_receiver, p) + mine.x);
        }
    }
    o_color = result;
}
