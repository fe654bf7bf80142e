// Pieces of the shadow march (server/scene/shadows.py: _piece_hits, _exit_distance), shared
// by the march and by the band scan's exact stretch next to each receiver.
#ifndef LIB_MARCH_GLSL
#define LIB_MARCH_GLSL

// Distance from p (on the canvas) along the unit e to the canvas border.
float exitDistance(vec2 p, vec2 e, ivec2 canvas) {
    float big = 1e30;
    float tx = e.x > 0.0 ? (float(canvas.x) - p.x) / e.x : (e.x < 0.0 ? -p.x / e.x : big);
    float ty = e.y > 0.0 ? (float(canvas.y) - p.y) / e.y : (e.y < 0.0 ? -p.y / e.y : big);
    return min(tx, ty);
}

// Whether a straight piece of segment, from height za to zb, enters a solid between two
// samples (inside flag, bottom, top at each end). Segment and surfaces are linear over the
// piece; min(z - bottom, top - z) is concave, so its maximum is at an end or where the two
// are equal; where the solid covers only one end, that end is tested alone. Where the two
// are equal each is half the thickness top - bottom, so that point is tested as the
// thickness there: for a sheet of no thickness (a flat ground, F1 = F0) it is exactly 0,
// where z - bottom would be 0 only up to rounding, and crossing the sheet would pass or
// not by chance.
bool pieceHits(bool inA, float bottomA, float topA, bool inB, float bottomB, float topB,
               float za, float zb) {
    float ua = za - bottomA;
    float wa = topA - za;
    float ub = zb - bottomB;
    float wb = topB - zb;
    bool hitA = inA && ua >= 0.0 && wa >= 0.0;
    bool hitB = inB && ub >= 0.0 && wb >= 0.0;
    float da = ua - wa;
    float db = ub - wb;
    bool crosses = inA && inB && da * db < 0.0;
    float lambda = crosses ? da / (da - db) : 0.0;
    bool hitMid = crosses && mix(topA - bottomA, topB - bottomB, lambda) >= 0.0;
    return hitA || hitB || hitMid;
}

#endif
