// Multi-scale AO of one layer (server/scene/ao.py: multiscale_ao): at every mip level k of
// the upper envelope with 2^k <= R_ao (at least level 1), the rise of the envelope's box
// mean above what a plane tangent to the front surface shows at the centroid c of what the
// box covers, x = (mean - Z - grad Z . (c - p)) / 2^k, counts as the sine of its elevation,
// max(x, 0) / sqrt(1 + x^2); AO = 1 - strength * mean over the levels.
#include "lib/solids.glsl"
#include "lib/mips.glsl"

uniform vec2 u_origin;
uniform int u_receiver;
uniform float u_radius;          // R_ao (px)
uniform float u_strength;
uniform sampler2D u_envelope;    // mip atlas of (E, 1, x, y) * w, level 0 = the canvas
uniform int u_envelope_levels;

out vec4 o_color;

// solidAt's (inside, top) of the receiver at the pixel centre of `texel`, where the bilinear
// sample is that texel's: one fetch in place of four.
bool topAt(ivec2 texel, out float top) {
    vec4 t = gridTexel(u_heights, heightsGrid(u_receiver, 0), texel);
    top = layerBase(u_receiver, vec2(texel) + 0.5) + (t.w > 0.0 ? t.x : 0.0);
    return t.z >= 0.5;
}

// frontSlope (lib/solids.glsl) along a canvas axis at a pixel centre.
float axisSlope(ivec2 texel, float z, ivec2 axis) {
    float topF;
    float topB;
    bool inF = topAt(texel + axis, topF);
    bool inB = topAt(texel - axis, topB);
    if (inF && inB) {
        return 0.5 * (topF - topB);
    }
    if (inF) {
        return topF - z;
    }
    if (inB) {
        return z - topB;
    }
    return 0.0;
}

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    vec4 own = texelFetch(u_heights, heightsGrid(u_receiver, 0).origin + ivec2(p), 0);
    if (own.z <= 0.0) {
        o_color = vec4(1.0, 0.0, 0.0, 1.0);
        return;
    }
    float front = layerBase(u_receiver, p) + own.x;
    ivec2 texel = ivec2(p);
    vec2 slope = vec2(axisSlope(texel, front, ivec2(1, 0)), axisSlope(texel, front, ivec2(0, 1)));
    float occlusion = 0.0;
    int count = 0;
    // level k's grid from level k - 1's (lib/mips.glsl: mipLevel, without its loop inside
    // this one: SwiftShader pays for every loop step)
    Grid level = Grid(ivec2(0), u_canvas);
    for (int k = 1; k < MAX_MIP_LEVELS; ++k) {
        float r = exp2(float(k));
        if (count > 0 && (k >= u_envelope_levels || r > u_radius)) {
            break;
        }
        if (k < u_envelope_levels) {
            level.origin = ivec2(u_canvas.x, k == 1 ? 0 : level.origin.y + level.size.y);
            level.size = max((level.size + 1) / 2, ivec2(1));
        }
        vec4 mean = bilinearGrid(u_envelope, level, p / vec2(u_canvas) * vec2(level.size));
        float rise = 0.0;
        if (mean.y > 0.0) {
            float planar = front + dot(slope, mean.zw / mean.y - p);
            rise = max((mean.x / mean.y - planar) / r, 0.0);
        }
        occlusion += rise / sqrt(1.0 + rise * rise);
        count += 1;
    }
    float ao = clamp(1.0 - u_strength * occlusion / float(count), 0.0, 1.0);
    o_color = vec4(ao, 0.0, 0.0, 1.0);
}
