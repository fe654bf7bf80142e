// One list-order compositing step of a layer that lets nothing through (opacity 1, no
// transparency image; shade_passes.compose_pass): with a = 1 compose.frag's step is only
// CI = coverage*(FI, 1) + (1 - coverage)*CI, which needs nothing of other pixels. So the
// step is drawn over the layer's covered rectangle alone, in place, under "over" blending
// (its output is coverage*(FI, 1), 0 outside the layer); or, as compose_under (UNDER 1), the
// bottom step over the background (u_previous) into a new buffer, every pixel.
#ifndef UNDER
#define UNDER 0
#endif

uniform ivec2 u_canvas;
uniform int u_layer;
uniform sampler2D u_prepared;      // atlas (field.xy, alpha, base) at (l*W, 0)
uniform sampler2D u_paint_color;   // atlas (FI, opacity)
uniform sampler2D u_paint_refract; // atlas (T(p), blur LOD, coverage)
#if UNDER == 1
uniform sampler2D u_previous;      // the background (W x H)
#endif

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    ivec2 at = ivec2(u_layer * u_canvas.x, 0) + texel;
    vec4 layer = vec4(0.0);
    if (texelFetch(u_prepared, at, 0).z > 0.0) {
        float coverage = texelFetch(u_paint_refract, at, 0).w;
        layer = coverage * vec4(texelFetch(u_paint_color, at, 0).rgb, 1.0);
    }
#if UNDER == 1
    o_color = layer + (1.0 - layer.a) * texelFetch(u_previous, texel, 0);
#else
    o_color = layer;
#endif
}
