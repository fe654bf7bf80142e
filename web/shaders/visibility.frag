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
// FILTERED_HEIGHTS 1 (lib/solids.glsl; visibility_filtered*, the reduced levels): the march
// reads the heights premultiplied and filtered by the GPU, one fetch a solid in place of
// four.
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
uniform sampler2D u_tiles;                 // per light and tile, the highest any solid reaches near it (ceilings.frag)
uniform sampler2D u_tops;                  // at (0, light): the highest any casting solid reaches (ceilings_top.frag)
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

// The rays (bits of the mask, 0 .. rays - 1) that enter a solid between two samples of the
// march at ta and tb (inside flag, bottom, top at each end; pieceHits' piece, for every ray
// at once). Ray m leaves the receiver's height z at the elevation beta + alpha * offset(m),
// offset(m) = (m + u_ray_phase) / rays * 2 - 1, clamped to +-MAX_ELEVATION. Where the solid
// covers both ends it is the convex quadrilateral of the four (t, height) corners, and a
// ray from (0, z) meets it exactly where its slope lies between the corners' slopes; where
// it covers one end, between that end's two; so the rays that hit are those whose
// elevation lies in [atan of the lowest slope, atan of the highest]: one interval of m.
// A corner at t = 0 (the receiver's own column) is straight above or below, or holds the
// receiver, which blocks every ray.
uint raysHitting(bool inA, float bottomA, float topA, bool inB, float bottomB, float topB,
                 float z, float ta, float tb, float beta, float alpha, int rays, uint everyRay) {
    float low = BIG;  // the interval of slopes; empty to begin with
    float high = -BIG;
    if (inA) {
        if (ta > 0.0) {
            low = (bottomA - z) / ta;
            high = (topA - z) / ta;
        } else if (z >= bottomA && z <= topA) {
            return everyRay;
        } else {
            low = z < bottomA ? BIG : -BIG;
            high = low;
        }
    }
    if (inB) {
        low = min(low, (bottomB - z) / tb);
        high = max(high, (topB - z) / tb);
    }
    if (!(inA || inB) || high < low) {
        return 0u;
    }
    // elevations: the rays' are clamped to +-MAX_ELEVATION, so an interval reaching past it
    // takes in every ray beyond, and one wholly past it none
    float lowAngle = atan(low);
    float highAngle = atan(high);
    if (lowAngle > MAX_ELEVATION || highAngle < -MAX_ELEVATION) {
        return 0u;
    }
    lowAngle = lowAngle <= -MAX_ELEVATION ? -BIG : lowAngle;
    highAngle = highAngle >= MAX_ELEVATION ? BIG : highAngle;
    if (rays == 1 || alpha <= 0.0) {
        // every ray at beta
        float angle = clamp(beta, -MAX_ELEVATION, MAX_ELEVATION);
        return angle >= lowAngle && angle <= highAngle ? everyRay : 0u;
    }
    // beta + alpha offset(m) in [lowAngle, highAngle], offset(m) = (m + phase) 2 / rays - 1
    float halfRays = 0.5 * float(rays);
    float first = ceil(((lowAngle - beta) / alpha + 1.0) * halfRays - u_ray_phase);
    float last = floor(((highAngle - beta) / alpha + 1.0) * halfRays - u_ray_phase);
    int m0 = int(clamp(first, 0.0, 32.0));
    int m1 = int(clamp(last, -1.0, float(rays - 1)));
    if (m1 < m0) {
        return 0u;
    }
    uint upTo = m1 >= 31 ? 0xffffffffu : (2u << uint(m1)) - 1u;
    return upTo & ~((1u << uint(m0)) - 1u);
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
    // ray 0, the lowest (the offsets rise with m)
    float lowestOffset = rays == 1 ? 0.0 : u_ray_phase / float(rays) * 2.0 - 1.0;
    float lowest = tan(clamp(beta + alpha * lowestOffset, -MAX_ELEVATION, MAX_ELEVATION));
    int steps = int(ceil(reach / u_shadow_step));
    float highest = texelFetch(u_tops, ivec2(0, light), 0).x;
    int s = 0;  // the piece [s, s + 1] steps from the receiver
    for (int iteration = 0; iteration < steps; ++iteration) {
        float ta = float(s) * u_shadow_step;
        float tb = min(reach, ta + u_shadow_step);
        // once the lowest ray has risen above every solid nothing can block it any more
        if (s >= steps || tb <= ta || blocked == full || z + ta * lowest > highest) {
            break;
        }
        vec2 q = p + tb * e;
        // Where even the lowest ray passes above every solid near q's tile, no piece whose
        // far end lies in the tile can block a ray: jump to the piece that leaves the tile
        // (to the next piece where the lowest ray dips below the ceiling before the exit).
        // The pieces tested are those the plain march tests, each with the same samples.
        float ceiling = tileCeiling(light, q);
        bool skip = z + min(ta * lowest, tb * lowest) > ceiling;
        int next = s + 1;
        if (skip) {
            float leave = tb + tileExit(q, e);
            float skipTo = z + leave * lowest > ceiling ? min(leave, reach) : tb;
            next = max(s + 1, int(floor(skipTo / u_shadow_step)));
        }
        // One sampling a caster an iteration (CPU rasterisers run every branch: a refresh
        // of its own after each skip took 40 % of the pass): the piece's far end, or, where
        // it is skipped, the next piece's start, as the step before that would have left it
        // (tested alone there: the piece tests it again as its start).
        float tq = skip ? min(reach, float(next - 1) * u_shadow_step + u_shadow_step) : tb;
        float tTest = skip ? float(next) * u_shadow_step : tb;
        vec2 at = p + tq * e;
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
            solidAt(k, light, at, inside, bottom, top);
            float from = skip ? tTest : ta;  // where the tested piece or point begins
            if ((k != u_receiver || from >= SELF_EXCLUSION_PX) && !(skip && next >= steps)) {
                blocked |= raysHitting(prevIn[k] && !skip, prevBottom[k], prevTop[k], inside,
                    bottom, top, z, ta, tTest, beta, alpha, rays, full);
            }
            prevIn[k] = inside;
            prevBottom[k] = bottom;
            prevTop[k] = top;
        }
        s = next;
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
