// @ts-check
/**
 * A 2-complex's faces as patches (DESIGN.md §7, docs/complex.md): the maths of
 * server/scene/complex_raster.py (with complex.py's face_corners) that complex_raster.js
 * rasterises with — edge vector functions, the Coons blend, the Bézier net, the default
 * corners from the silhouette, and Newton's (u, v) under a point. Names and order follow the
 * Python; web/tests/scene/complex_raster.test.js holds the two together. Patch layout as
 * there: corner k at (0, 0), (1, 0), (1, 1), (0, 1); edge 0 is v = 0, edge 1 u = 1, edge 2
 * v = 1 (run toward u = 0), edge 3 u = 0 (toward v = 0).
 */

import { faceCorners } from './complex.js';
import { clip, hypot } from './numeric.js';

export { faceCorners };

/** @typedef {import('./complex.js').Complex} Complex */
/** @typedef {import('./complex.js').Corner} Corner */
/** @typedef {{vector: number[], thickness: number}} FaceCorner a corner with its thickness */

/**
 * One edge's vector function (``_edge_vectors``), as data for {@link edgeVectorAt}.
 *
 * @typedef {object} EdgeVectors
 * @property {Float64Array} ctrl 8: the edge's (x, y) control points as the face runs it
 * @property {number} scale ``1 + max|ctrl|``
 * @property {boolean} collapsed its control points coincide: interpolate in the scene frame
 * @property {Float64Array} ends 4: the corner vectors at its start and end (scene frame)
 * @property {Float64Array} frame 4: the same in the end frames (tangent, normal): ``a0, a1``
 */

/**
 * One face as a patch over (u, v) ∈ [0, 1]² (Python's FacePatch).
 *
 * @typedef {object} FacePatch
 * @property {Float64Array} edges 4·4·3: edge k's control points (x, y, z) as the face runs it
 * @property {Float64Array} net 4·4·3: the Bézier net, ``net[(4i + j)·3 + c]``, i along u
 * @property {FaceCorner[]} corners the four corners it rasterises with
 * @property {EdgeVectors[]} vectors the four edge vector functions
 * @property {Float64Array} sides 12: field and thickness at the corners as Coons takes them
 *   (p00, p10, p01, p11)
 * @property {Float64Array} thickness 4: the corners' thickness
 * @property {Float64Array} xy 32: the net's x (16) then y (16), ``4i + j``: Newton's
 */

/** Newton iterations and the residual (px) under which a sample is on the patch. */
const NEWTON_STEPS = 24;
export const ON_PATCH_PX = 1e-5;

/**
 * One component of the bilinearly blended Coons patch from its four sides' values at
 * (u, v) and the corners (from bottom and top), grouped as Python groups it.
 *
 * @param {number} bottom @param {number} top @param {number} left @param {number} right
 * @param {number} p00 @param {number} p10 @param {number} p01 @param {number} p11
 * @param {number} u @param {number} v
 */
function blend(bottom, top, left, right, p00, p10, p01, p11, u, v) {
  return (1.0 - v) * bottom + v * top + (1.0 - u) * (left - (1.0 - v) * p00 - v * p01) + u * (right - (1.0 - v) * p10 - v * p11);
}

/**
 * The bilinearly blended Coons patch of four boundary functions at (u, v) (``coons``): on
 * each side that side's function (where they meet at the corners); the bilinear
 * interpolant for linear sides.
 *
 * @param {(u: number) => number[]} bottom on v = 0, u from 0 to 1
 * @param {(u: number) => number[]} top on v = 1
 * @param {(v: number) => number[]} left on u = 0, v from 0 to 1
 * @param {(v: number) => number[]} right on u = 1
 * @param {number} u @param {number} v
 * @returns {number[]}
 */
export function coons(bottom, top, left, right, u, v) {
  const [p00, p10, p01, p11] = [bottom(0), bottom(1), top(0), top(1)];
  const [b, t, l, r] = [bottom(u), top(u), left(v), right(v)];
  return b.map((_, c) => blend(b[c], t[c], l[c], r[c], p00[c], p10[c], p01[c], p11[c], u, v));
}

/**
 * One coordinate of a cubic Bézier (control points at ``ctrl[o + stride·i]``) at t.
 *
 * @param {ArrayLike<number>} ctrl @param {number} o @param {number} stride @param {number} t
 */
function bezier(ctrl, o, stride, t) {
  const s = 1.0 - t;
  return s * s * s * ctrl[o] + 3.0 * s * s * t * ctrl[o + stride] + 3.0 * s * t * t * ctrl[o + 2 * stride] + t * t * t * ctrl[o + 3 * stride];
}

const TANGENT = new Float64Array(2);

/**
 * The unit tangent of an edge at t into TANGENT (``_unit_tangent``); where the derivative
 * vanishes (a control point on its end point), the direction of a short chord.
 *
 * @param {{ctrl: Float64Array, scale: number}} edge
 * @param {number} t
 */
function unitTangent({ ctrl, scale }, t) {
  const s = 1.0 - t;
  const d0 = -3.0 * s * s, d1 = 3.0 * s * (s - 2.0 * t), d2 = 3.0 * t * (2.0 * s - t), d3 = 3.0 * t * t;
  let dx = d0 * ctrl[0] + d1 * ctrl[2] + d2 * ctrl[4] + d3 * ctrl[6];
  let dy = d0 * ctrl[1] + d1 * ctrl[3] + d2 * ctrl[5] + d3 * ctrl[7];
  let length = Math.sqrt(dx * dx + dy * dy);
  if (length < 1e-9 * scale) {
    const hi = Math.min(t + 1e-3, 1.0), lo = Math.max(t - 1e-3, 0.0);
    dx = bezier(ctrl, 0, 2, hi) - bezier(ctrl, 0, 2, lo);
    dy = bezier(ctrl, 1, 2, hi) - bezier(ctrl, 1, 2, lo);
    length = Math.sqrt(dx * dx + dy * dy);
  }
  const safe = length > 0.0 ? length : 1.0;
  TANGENT[0] = dx / safe;
  TANGENT[1] = dy / safe;
}

/**
 * Edge k's (x, y) control points of a face's edges (4·4·3), and their scale.
 *
 * @param {Float64Array} edges @param {number} k
 */
function edgeXY(edges, k) {
  const ctrl = new Float64Array(8);
  for (let i = 0; i < 4; i++) [ctrl[2 * i], ctrl[2 * i + 1]] = [edges[12 * k + 3 * i], edges[12 * k + 3 * i + 1]];
  const scale = 1.0 + Math.max(...ctrl.map(Math.abs));
  const [xs, ys] = [[0, 2, 4, 6].map((i) => ctrl[i]), [1, 3, 5, 7].map((i) => ctrl[i])];
  const ptp = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
  return { ctrl, scale, collapsed: ptp < 1e-9 * scale };
}

/**
 * The vector function along one edge (``_edge_vectors``).
 *
 * @param {Float64Array} edges a face's edges (4·4·3) @param {number} k
 * @param {number[]} start the corner vector at its start @param {number[]} end at its end
 * @returns {EdgeVectors}
 */
function edgeVectors(edges, k, start, end) {
  const { ctrl, scale, collapsed } = edgeXY(edges, k);
  const edge = { ctrl, scale, collapsed, ends: Float64Array.of(start[0], start[1], end[0], end[1]), frame: new Float64Array(4) };
  if (!edge.collapsed) {
    for (const [t, vector, o] of /** @type {const} */ ([[0.0, start, 0], [1.0, end, 2]])) {
      unitTangent(edge, t);
      const tx = TANGENT[0], ty = TANGENT[1];
      edge.frame[o] = vector[0] * tx + vector[1] * ty;
      edge.frame[o + 1] = vector[0] * -ty + vector[1] * tx;
    }
  }
  return edge;
}

/**
 * An edge's vector at t (its parameter as the face runs it) into ``out[o], out[o + 1]``: the
 * end vectors in the end frames, interpolated linearly and turned with the frame.
 *
 * @param {EdgeVectors} edge @param {number} t @param {Float64Array} out @param {number} o
 */
function edgeVectorAt(edge, t, out, o) {
  if (edge.collapsed) {
    const e = edge.ends;
    out[o] = (1.0 - t) * e[0] + t * e[2];
    out[o + 1] = (1.0 - t) * e[1] + t * e[3];
    return;
  }
  unitTangent(edge, t);
  const tx = TANGENT[0], ty = TANGENT[1];
  const f = edge.frame;
  const a = (1.0 - t) * f[0] + t * f[2], b = (1.0 - t) * f[1] + t * f[3];
  out[o] = a * tx + b * -ty;
  out[o + 1] = a * ty + b * tx;
}

/**
 * Face ``f``'s edges' control points, each as the face runs it (``_face_edges``).
 *
 * @param {Complex} complex @param {number} f
 * @returns {Float64Array} 4·4·3
 */
function faceEdges(complex, f) {
  const { reversed } = faceCorners(complex, f);
  const edges = new Float64Array(48);
  complex.faces[f].edges.forEach((e, k) => {
    const ids = complex.edges[e].points;
    (reversed[k] ? [...ids].reverse() : ids).forEach((p, i) => edges.set(complex.points[p], 12 * k + 3 * i));
  });
  return edges;
}

/**
 * The 4×4 net (``_net``): boundary rows from the edges, inner points given or by the Coons
 * rule (then the net is the Coons patch of its edges).
 *
 * @param {Complex} complex @param {number} f @param {Float64Array} edges
 * @returns {Float64Array} 4·4·3, ``(4i + j)·3 + c``
 */
function net(complex, f, edges) {
  const out = new Float64Array(48);
  /** @param {number} i @param {number} j @param {number} k @param {number} q */
  const put = (i, j, k, q) => out.set(edges.subarray(12 * k + 3 * q, 12 * k + 3 * q + 3), 3 * (4 * i + j));
  for (let q = 0; q < 4; q++) {
    put(q, 0, 0, q); // v = 0, u along edge 0
    put(3, q, 1, q); // u = 1, v along edge 1
    put(3 - q, 3, 2, q); // v = 1: edge 2 runs from u = 1 to u = 0
    put(0, 3 - q, 3, q); // u = 0: edge 3 runs from v = 1 to v = 0
  }
  const interior = complex.faces[f].interior;
  /** @param {number} i @param {number} j @param {number} c */
  const at = (i, j, c) => out[3 * (4 * i + j) + c];
  [[1, 1], [2, 1], [1, 2], [2, 2]].forEach(([i, j], k) => {
    for (let c = 0; c < 3; c++) {
      const [a, b] = [i / 3.0, j / 3.0];
      out[3 * (4 * i + j) + c] = interior
        ? complex.points[interior[k]][c]
        : (1 - b) * at(i, 0, c) + b * at(i, 3, c) + (1 - a) * at(0, j, c) + a * at(3, j, c) -
          (1 - a) * (1 - b) * at(0, 0, c) - a * (1 - b) * at(3, 0, c) - (1 - a) * b * at(0, 3, c) - a * b * at(3, 3, c);
    }
  });
  return out;
}

/**
 * Shoelace area of a face's boundary, each edge sampled 16 times (``_signed_area``).
 *
 * @param {Float64Array} edges
 */
function signedArea(edges) {
  /** @type {number[][]} */
  const loop = [];
  for (let k = 0; k < 4; k++) {
    for (let q = 0; q < 16; q++) loop.push([bezier(edges, 12 * k, 3, q / 16), bezier(edges, 12 * k + 1, 3, q / 16)]);
  }
  let sum = 0.0;
  loop.forEach(([x, y], i) => { const [xn, yn] = loop[(i + 1) % loop.length]; sum += x * yn - xn * y; });
  return 0.5 * sum;
}

/**
 * The corners each face rasterises with (``default_corners``): its own, or (left out) the
 * unit vector along the sum of the outward unit normals of the silhouette edges (used by
 * exactly one visible face) at each vertex on the silhouette, 0 elsewhere; thickness 1.
 *
 * @param {Complex} complex
 * @returns {FaceCorner[][]}
 */
export function defaultCorners(complex) {
  const uses = new Int32Array(complex.edges.length);
  for (const face of complex.faces) if (face.visible !== false) for (const e of face.edges) uses[e] += 1;
  const normals = new Float64Array(2 * complex.points.length);
  complex.faces.forEach((face, f) => {
    if (face.visible === false || !face.edges.some((e) => uses[e] === 1)) return;
    const { corners } = faceCorners(complex, f);
    const edges = faceEdges(complex, f);
    const area = signedArea(edges);
    if (area === 0.0) return;
    const sign = area > 0.0 ? 1.0 : -1.0;
    face.edges.forEach((e, k) => {
      const edge = edgeXY(edges, k);
      if (uses[e] !== 1 || edge.collapsed) return;
      [corners[k], corners[(k + 1) % 4]].forEach((p, end) => {
        unitTangent(edge, end);
        normals[2 * p] += sign * TANGENT[1];
        normals[2 * p + 1] += sign * -TANGENT[0];
      });
    });
  });
  return complex.faces.map((face, f) => {
    if (face.corners) return face.corners.map((c) => ({ vector: [c.vector[0], c.vector[1]], thickness: c.thickness ?? 1.0 }));
    return faceCorners(complex, f).corners.map((p) => {
      const [n0, n1] = [normals[2 * p], normals[2 * p + 1]];
      const length = hypot(n0, n1);
      return { vector: length > 1e-9 ? [n0 / length, n1 / length] : [0.0, 0.0], thickness: 1.0 };
    });
  });
}

/**
 * Face ``f`` as a patch (``face_patch``).
 *
 * @param {Complex} complex
 * @param {number} f
 * @param {FaceCorner[]} [corners] default: {@link defaultCorners}'s
 * @returns {FacePatch}
 */
export function facePatch(complex, f, corners = defaultCorners(complex)[f]) {
  const edges = faceEdges(complex, f);
  const grid = net(complex, f, edges);
  const xy = new Float64Array(32);
  for (let q = 0; q < 16; q++) [xy[q], xy[16 + q]] = [grid[3 * q], grid[3 * q + 1]];
  const v = corners.map((c) => c.vector);
  const vectors = [0, 1, 2, 3].map((k) => edgeVectors(edges, k, v[k], v[(k + 1) % 4]));
  const thickness = Float64Array.from(corners, (c) => c.thickness ?? 1.0);
  // Coons takes the corners from bottom and top: e0(0), e0(1), e2(1), e2(0) (N0, N1, T)
  const sides = new Float64Array(12);
  [[0, 0.0], [0, 1.0], [2, 1.0], [2, 0.0]].forEach(([k, t], q) => {
    edgeVectorAt(vectors[k], t, sides, 3 * q);
    sides[3 * q + 2] = lerp(thickness[k], thickness[(k + 1) % 4], t);
  });
  return { edges, net: grid, corners, vectors, sides, thickness, xy };
}

/**
 * The vector function along edge k of the edge's parameter as the face runs it (``edge_field``).
 *
 * @param {FacePatch} patch @param {number} k
 * @returns {(t: number) => number[]}
 */
export function edgeField(patch, k) {
  const out = new Float64Array(2);
  return (t) => { edgeVectorAt(patch.vectors[k], t, out, 0); return [out[0], out[1]]; };
}

/**
 * Coordinate c of the tensor-product patch at (u, v): ``Σ_ij bu_i·bv_j·net[i, j, c]``
 * (``_tensor`` of ``_bernstein``s), written out.
 *
 * @param {Float64Array} grid 4·4·3 @param {number} c @param {number} u @param {number} v
 */
export function netAt(grid, c, u, v) {
  const su = 1.0 - u, sv = 1.0 - v;
  const v0 = sv * sv * sv, v1 = 3.0 * sv * sv * v, v2 = 3.0 * sv * v * v, v3 = v * v * v;
  let sum = 0.0;
  for (let i = 0, k = c; i < 4; i++, k += 12) {
    const bu = i === 0 ? su * su * su : i === 1 ? 3.0 * su * su * u : i === 2 ? 3.0 * su * u * u : u * u * u;
    sum += bu * (v0 * grid[k] + v1 * grid[k + 3] + v2 * grid[k + 6] + v3 * grid[k + 9]);
  }
  return sum;
}

/** @param {number} a @param {number} b @param {number} t */
function lerp(a, b, t) {
  return (1.0 - t) * a + t * b;
}

const SIDES = new Float64Array(12);
export const VALUES = new Float64Array(4);

/**
 * Field ``N0, N1``, thickness and z at (u, v) into VALUES (FacePatch's field, thickness and
 * position): the Coons patches of the edge functions and of the corners' thickness, the net.
 *
 * @param {FacePatch} patch @param {number} u @param {number} v
 */
export function valuesAt({ vectors, sides: p, thickness, net: grid }, u, v) {
  // bottom(u) = e0(u), top(u) = e2(1 − u), left(v) = e3(1 − v), right(v) = e1(v) (_sides),
  // each (N0, N1, T); one call site each, so that the JIT inlines them
  for (let side = 0; side < 4; side++) {
    const k = side === 0 ? 0 : side === 1 ? 2 : side === 2 ? 3 : 1;
    const t = side === 0 ? u : side === 1 ? 1.0 - u : side === 2 ? 1.0 - v : v;
    edgeVectorAt(vectors[k], t, SIDES, 3 * side);
    SIDES[3 * side + 2] = lerp(thickness[k], thickness[(k + 1) % 4], t);
  }
  for (let c = 0; c < 3; c++) VALUES[c] = blend(SIDES[c], SIDES[3 + c], SIDES[6 + c], SIDES[9 + c], p[c], p[3 + c], p[6 + c], p[9 + c], u, v);
  VALUES[3] = netAt(grid, 2, u, v);
}

/**
 * The Coons field at (u, v), scene frame (``FacePatch.field``).
 *
 * @param {FacePatch} patch @param {number} u @param {number} v
 * @returns {number[]}
 */
export function patchField(patch, u, v) {
  valuesAt(patch, u, v);
  return [VALUES[0], VALUES[1]];
}

/**
 * The Coons thickness at (u, v): the corners' bilinear interpolant (``FacePatch.thickness``).
 *
 * @param {FacePatch} patch @param {number} u @param {number} v
 */
export function patchThickness(patch, u, v) {
  valuesAt(patch, u, v);
  return VALUES[2];
}

/**
 * The tensor-product patch (x, y, z) at (u, v) (``FacePatch.position``).
 *
 * @param {FacePatch} patch @param {number} u @param {number} v
 * @returns {number[]}
 */
export function patchPosition(patch, u, v) {
  return [0, 1, 2].map((c) => netAt(patch.net, c, u, v));
}

export const UV = new Float64Array(2);
export const FOR_INVERT = 0, FOR_COVERAGE = 1, FOR_VALUES = 2;

/**
 * Newton's (u, v) under (x, y) from (u, v), kept in the unit square, into UV; whether the
 * point is on the patch (``FacePatch.invert`` for one point, step for step: at most 24 steps,
 * stopping when a step moves (u, v) by 1e-13 or less or the residual was 1e-11 px or less,
 * then the residual there). FOR_COVERAGE stops at the first (u, v) within the on-patch
 * residual (the point is then on the patch: only a sample whose values are used needs the
 * (u, v) it converges to); FOR_VALUES skips the final test (its start is on the patch).
 *
 * @param {Float64Array} xy the net's x then y @param {number} x @param {number} y
 * @param {number} u @param {number} v @param {number} mode FOR_INVERT, FOR_COVERAGE or FOR_VALUES
 */
export function newton(xy, x, y, u, v, mode) {
  let last = false; // the iteration has stopped: this evaluation is the final residual
  for (let step = 0; ; step++) {
    // (x, y) and its partials at (u, v) (_xy_and_partials), written out: one evaluation a
    // step, so that nothing here is a call (which would box every double it passes)
    const su = 1.0 - u, sv = 1.0 - v;
    const u0 = su * su * su, u1 = 3.0 * su * su * u, u2 = 3.0 * su * u * u, u3 = u * u * u;
    const v0 = sv * sv * sv, v1 = 3.0 * sv * sv * v, v2 = 3.0 * sv * v * v, v3 = v * v * v;
    const du0 = -3.0 * su * su, du1 = 3.0 * su * (su - 2.0 * u), du2 = 3.0 * u * (2.0 * su - u), du3 = 3.0 * u * u;
    const dv0 = -3.0 * sv * sv, dv1 = 3.0 * sv * (sv - 2.0 * v), dv2 = 3.0 * v * (2.0 * sv - v), dv3 = 3.0 * v * v;
    let px = 0.0, py = 0.0, su0 = 0.0, su1 = 0.0, sv0 = 0.0, sv1 = 0.0;
    for (let i = 0, k = 0; i < 4; i++, k += 4) {
      const bu = i === 0 ? u0 : i === 1 ? u1 : i === 2 ? u2 : u3;
      const bd = i === 0 ? du0 : i === 1 ? du1 : i === 2 ? du2 : du3;
      const cx = v0 * xy[k] + v1 * xy[k + 1] + v2 * xy[k + 2] + v3 * xy[k + 3];
      const cy = v0 * xy[k + 16] + v1 * xy[k + 17] + v2 * xy[k + 18] + v3 * xy[k + 19];
      px += bu * cx;
      py += bu * cy;
      su0 += bd * cx;
      su1 += bd * cy;
      sv0 += bu * (dv0 * xy[k] + dv1 * xy[k + 1] + dv2 * xy[k + 2] + dv3 * xy[k + 3]);
      sv1 += bu * (dv0 * xy[k + 16] + dv1 * xy[k + 17] + dv2 * xy[k + 18] + dv3 * xy[k + 19]);
    }
    const r0 = px - x, r1 = py - y;
    const residual = Math.max(Math.abs(r0), Math.abs(r1));
    if (last || step === NEWTON_STEPS || (mode === FOR_COVERAGE && residual < ON_PATCH_PX)) return keep(u, v, residual < ON_PATCH_PX);
    const det = su0 * sv1 - su1 * sv0;
    const size = (su0 * su0 + su1 * su1) + (sv0 * sv0 + sv1 * sv1);
    let stepU;
    let stepV;
    if (Math.abs(det) > 1e-12 * (size + 1e-300)) {
      stepU = (sv1 * r0 - sv0 * r1) / det;
      stepV = (su0 * r1 - su1 * r0) / det;
    } else {
      // at a collapsed corner (a triangle's apex) the Jacobian is singular: descend
      const scale = size > 0.0 ? size : 1.0;
      stepU = (su0 * r0 + su1 * r1) / scale;
      stepV = (sv0 * r0 + sv1 * r1) / scale;
    }
    const nu = clip(u - stepU, 0.0, 1.0), nv = clip(v - stepV, 0.0, 1.0);
    const moved = Math.max(Math.abs(nu - u), Math.abs(nv - v));
    u = nu;
    v = nv;
    if (!(moved > 1e-13 && residual > 1e-11)) {
      if (mode === FOR_VALUES) return keep(u, v, true);
      last = true;
    }
  }
}

/** (u, v) into UV, and ``on``. @param {number} u @param {number} v @param {boolean} on */
function keep(u, v, on) {
  UV[0] = u;
  UV[1] = v;
  return on;
}

/**
 * The (u, v) on the patch under the point (x, y), by Newton from (u, v) (``FacePatch.invert``):
 * ``on`` when the residual is under 1e-5 px (a point off the patch ends on its boundary).
 *
 * @param {FacePatch} patch @param {number} x @param {number} y @param {number} u @param {number} v
 * @returns {{u: number, v: number, on: boolean}}
 */
export function invert(patch, x, y, u, v) {
  const on = newton(patch.xy, x, y, u, v, FOR_INVERT);
  return { u: UV[0], v: UV[1], on };
}
