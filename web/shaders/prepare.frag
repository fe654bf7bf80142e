// A layer sampled on the canvas grid (server/scene/prepare.py): canvas-frame field,
// coverage alpha and base depth, into the prepared atlas.
#include "lib/shape.glsl"

uniform vec2 u_origin;   // this target rectangle's corner in the atlas (pixels)
uniform float u_z;
uniform vec2 u_tilt;
uniform vec2 u_centre;   // the layer centre on the canvas (tilt pivot)

out vec4 o_color;

void main() {
    vec2 p = gl_FragCoord.xy - u_origin;
    ShapeSample s = sampleShape(p);
    vec2 field = s.alpha > 0.0 ? s.field : vec2(0.0);
    float base = u_z + dot(u_tilt, p - u_centre);
    o_color = vec4(field, s.alpha, base);
}
