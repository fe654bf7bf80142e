// Receivers of one layer against one casting layer's scanned bands (shadow_scan._answer):
// 1 where the receiver's segment value lies in a band between it and the light (blended
// with MAX over the casting layers), 0 elsewhere.
#include "lib/solids.glsl"
#include "lib/rays.glsl"

uniform int u_receiver;
uniform int u_layer;        // the casting layer these bands belong to
uniform int u_light_row;
uniform float u_light_z;
uniform float u_tan;
uniform int u_rays;
uniform int u_samples;
uniform int u_wrap;          // polar: 1 for a full circle of rays, 0 for a sector from u_theta0
uniform sampler2D u_bands;   // (lo1, hi1, lo2, hi2) prefixes
uniform sampler2D u_bands2;  // (lo3, hi3, lo4, hi4) prefixes

out vec4 o_color;

const float PI2 = 6.28318530717959;
const float SELF_EXCLUSION_PX = 1.0;

void main() {
    vec2 p = gl_FragCoord.xy;
    ivec2 texel = ivec2(p);
    vec4 own = texelFetch(u_heights, heightsGrid(u_receiver, u_light_row).origin + texel, 0);
    o_color = vec4(0.0);
    if (own.z <= 0.0) {
        return;
    }
    float z = layerBase(u_receiver, p) + own.x;
    float dist;
    float q;
    int a;
    if (u_parallel == 1) {
        a = int(floor((dot(p, u_ray_normal) - u_u0) / u_h + 0.5));
        float v = dot(p, u_ray_dir);
        dist = v - u_v0;
        q = z + v * u_tan;
    } else {
        vec2 offset = p - u_foot;
        dist = length(offset);
        if (dist < 1e-9) {
            return;
        }
        float theta = atan(offset.y, offset.x);
        if (u_wrap == 1) {
            a = int(floor(mod(theta, PI2) / u_dtheta + 0.5)) % u_rays;
        } else {
            float rel = mod(theta - u_theta0 + 0.5 * PI2, PI2) - 0.5 * PI2;
            a = int(floor(rel / u_dtheta + 0.5));
        }
        q = (z - u_light_z) / dist;
    }
    a = clamp(a, 0, u_rays - 1);
    float reach = u_layer == u_receiver ? dist - SELF_EXCLUSION_PX : dist;
    int j = int(ceil(reach / u_h)) - 1;
    if (j < 0) {
        return;
    }
    j = min(j, u_samples - 1);
    vec4 b1 = texelFetch(u_bands, ivec2(j, a), 0);
    vec4 b2 = texelFetch(u_bands2, ivec2(j, a), 0);
    bool hit = (b1.x <= q && q <= b1.y) || (b1.z <= q && q <= b1.w)
        || (b2.x <= q && q <= b2.y) || (b2.z <= q && q <= b2.w);
    o_color = vec4(hit ? 1.0 : 0.0);
}
