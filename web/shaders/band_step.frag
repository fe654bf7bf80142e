// Scans along rows for the band test (server/scene/shadow_scan.py: _stretch_prefixes).
// u_mode 0: prefix count of stretch starts in .w (other channels pass through);
// u_mode 1: from (low, high, inside, stretch) make the per-stretch bands (stretches 1-4,
//           later ones merged into 4) into two outputs, (lo1, hi1, lo2, hi2), (lo3, hi3, lo4, hi4);
// u_mode 2: one Hillis-Steele step of the prefix min (lo) / max (hi) over both outputs.
uniform sampler2D u_source;
uniform sampler2D u_second;
uniform int u_mode;
uniform int u_offset;

layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_second;

const float BIG = 1e30;

vec4 pairsFor(vec4 s, int first) {
    vec4 out4 = vec4(BIG, -BIG, BIG, -BIG);
    if (s.z > 0.5) {
        int q = min(int(s.w + 0.5), 4);
        if (q == first) {
            out4.xy = s.xy;
        } else if (q == first + 1) {
            out4.zw = s.xy;
        }
    }
    return out4;
}

vec4 combine(vec4 l, vec4 r) {
    return vec4(min(l.x, r.x), max(l.y, r.y), min(l.z, r.z), max(l.w, r.w));
}

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 right = texelFetch(u_source, texel, 0);
    if (u_mode == 0) {
        if (texel.x >= u_offset) {
            right.w += texelFetch(u_source, texel - ivec2(u_offset, 0), 0).w;
        }
        o_color = right;
        o_second = vec4(0.0);
    } else if (u_mode == 1) {
        o_color = pairsFor(right, 1);
        o_second = pairsFor(right, 3);
    } else {
        vec4 right2 = texelFetch(u_second, texel, 0);
        if (texel.x >= u_offset) {
            ivec2 left = texel - ivec2(u_offset, 0);
            right = combine(texelFetch(u_source, left, 0), right);
            right2 = combine(texelFetch(u_second, left, 0), right2);
        }
        o_color = right;
        o_second = right2;
    }
}
