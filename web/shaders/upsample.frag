// The reduced-resolution geometry brought back to the canvas (lib/upsample.glsl), for one
// layer and light row: o_heights = (F0, F1, alpha, domain) with coverage from the full
// canvas; o_vis, o_ao (light row 0 only: rows past it write only heights that matter).
#include "lib/upsample.glsl"

uniform sampler2D u_prepared;       // full prepared atlas: .z = coverage alpha
uniform vec2 u_origin;              // full target rectangle corner (pixels)
uniform int u_layer;
uniform int u_light;
uniform ivec2 u_canvas;

layout(location = 0) out vec4 o_heights;
layout(location = 1) out vec4 o_vis;
layout(location = 2) out vec4 o_ao;

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    float alpha = texelFetch(u_prepared, ivec2(u_layer * u_canvas.x, 0) + ivec2(p), 0).z;
    Upsampled g = upsampleAt(p, u_layer, u_light, u_light == 0);
    o_heights = alpha > 0.0 ? vec4(g.heights, alpha, alpha >= 0.5 ? 1.0 : 0.0) : vec4(0.0);
    o_vis = g.vis;
    o_ao = vec4(g.ao);
}
