// One compositing step (DESIGN §4; server/scene/compose.py): each pixel composites its
// step-th layer from the back over the buffer, premultiplied:
// CI = a*(FI, 1) + (1 - a)*(f*(EI, 1) + (1 - f)*BI(T)) over the layer's coverage, where BI is
// the buffer as it stood after the previous step, sampled at the refracted position.
#include "lib/mips.glsl"
#include "lib/order.glsl"

uniform int u_step;
uniform sampler2D u_paint_color;   // atlas (FI, opacity)
uniform sampler2D u_paint_reflect; // atlas (EI(R), f)
uniform sampler2D u_paint_refract; // atlas (T(p), blur LOD, coverage)
uniform sampler2D u_previous;    // the buffer after the previous step (W x H)
uniform sampler2D u_behind;      // its mip atlas
uniform int u_behind_levels;

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 previous = texelFetch(u_previous, texel, 0);
    int layer = layerAtStep(texel, u_step);
    ivec2 at = ivec2(layer * u_canvas.x, 0) + texel;
    if (layer < 0 || texelFetch(u_prepared, at, 0).z <= 0.0) {
        o_color = previous;
        return;
    }
    vec4 paint = texelFetch(u_paint_color, at, 0);
    vec4 reflect = texelFetch(u_paint_reflect, at, 0);
    vec4 refract = texelFetch(u_paint_refract, at, 0);
    float alpha = paint.a;
    vec4 seen = vec4(0.0);
    if (alpha < 1.0) {
        vec2 uv = clamp(refract.xy / vec2(u_canvas), 0.0, 1.0);
        seen = sampleLod(u_behind, u_canvas, u_behind_levels, uv, refract.z);
    }
    float f = reflect.a;
    vec4 result = alpha * vec4(paint.rgb, 1.0)
        + (1.0 - alpha) * (f * vec4(reflect.rgb, 1.0) + (1.0 - f) * seen);
    float coverage = refract.w;
    o_color = coverage * result + (1.0 - coverage) * previous;
}
