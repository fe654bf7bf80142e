// Every compositing step in one pass, for documents where no layer transmits (opacity 1,
// no transparency image; server/scene/compose.py): with a = 1 a step is only
// CI = coverage*(FI, 1) + (1 - coverage)*CI, which needs nothing of other pixels, so the
// L steps of compose.frag collapse into one loop over this pixel's layers, back to front.
#include "lib/order.glsl"

uniform sampler2D u_background;    // premultiplied (W x H)
uniform sampler2D u_paint_color;   // atlas (FI, opacity)

out vec4 o_color;

void main() {
    ivec2 texel = ivec2(gl_FragCoord.xy);
    vec4 result = texelFetch(u_background, texel, 0);
    for (int step = 0; step < MAX_LAYERS; ++step) {
        if (step >= u_layer_count) {
            break;
        }
        int layer = layerAtStep(texel, step);
        ivec2 at = ivec2(layer * u_canvas.x, 0) + texel;
        float alpha = layer < 0 ? 0.0 : texelFetch(u_prepared, at, 0).z;
        if (alpha > 0.0) {
            float coverage = min(alpha, 1.0);
            vec4 paint = texelFetch(u_paint_color, at, 0);
            result = coverage * vec4(paint.rgb, 1.0) + (1.0 - coverage) * result;
        }
    }
    o_color = result;
}
