// A family of rays for scans (server/scene/scan.py layouts): polar about a point light's
// foot (ray a at angle theta0 + a*dtheta, sample j at radius r0 + j*h) or parallel lines
// along u_ray_dir (line a at u0 + a*h across, sample j at v0 + j*h along).
// Texel (j, a) of a scan texture is sample j of ray a.
#ifndef LIB_RAYS_GLSL
#define LIB_RAYS_GLSL

uniform int u_parallel;     // 0 polar, 1 parallel
uniform vec2 u_foot;        // polar: the light's foot
uniform float u_theta0;
uniform float u_dtheta;
uniform float u_r0;       // polar: the first radius
uniform vec2 u_ray_dir;     // parallel: the common direction d
uniform vec2 u_ray_normal;  // parallel: (-d.y, d.x)
uniform float u_u0;
uniform float u_v0;
uniform float u_h;          // sample spacing (px)

vec2 rayDir(int a) {
    if (u_parallel == 1) {
        return u_ray_dir;
    }
    float theta = u_theta0 + float(a) * u_dtheta;
    return vec2(cos(theta), sin(theta));
}

vec2 rayPoint(int a, float j) {
    if (u_parallel == 1) {
        return (u_u0 + float(a) * u_h) * u_ray_normal + (u_v0 + j * u_h) * u_ray_dir;
    }
    return u_foot + (u_r0 + j * u_h) * rayDir(a);
}

// Ray a, for passes that sample it many times: where its sample 0 lies, and its direction
// (rayPoint(rayAt(a), j) is rayPoint(a, j) up to rounding, without the sine, cosine and
// both layouts' arithmetic per sample).
struct Ray {
    vec2 origin;
    vec2 dir;
};

Ray rayAt(int a) {
    Ray ray;
    ray.dir = rayDir(a);
    ray.origin = rayPoint(a, 0.0);
    return ray;
}

vec2 rayPoint(Ray ray, float j) {
    return ray.origin + (j * u_h) * ray.dir;
}

#endif
