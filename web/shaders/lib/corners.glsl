// What a lookup corner of the scanned rays is (scan_corners.frag writes it per ray sample,
// heights_lookup.frag reads it): on a segment, on one through the opposite ray's carry past
// the foot, on none (left out of the blend, or walked), or on a segment that grazed an edge
// (walked).
#ifndef LIB_CORNERS_GLSL
#define LIB_CORNERS_GLSL

const int ON_SEGMENT = 0;
const int NO_SEGMENT = 1;
const int GRAZED_SEGMENT = 2;
const int ON_CARRY = 3;

#endif
