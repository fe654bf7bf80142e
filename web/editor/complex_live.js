// @ts-check
// Modeling mode's page-side work on a 2-complex (its interchange form, as the API stores
// it): the edits a drag makes, applied as the server applies them (PATCH …/complex:
// complex_ops.move_points, then the corners), the layer's channels rasterised in the page
// from the edited complex (scene/complex_raster.js, held to the server's rasteriser by its
// test) so that the relit result follows the pointer, and picking a face or an edge under
// a click.

import { defaultCorners, depthCodes, faceCorners, rasterize } from '../render/scene/complex_raster.js';
import { roundHalfEven } from '../render/scene/numeric.js';

/**
 * @typedef {{format: string, version: number, points: number[][],
 *   edges: {points: number[]}[], faces: any[]}} Complex
 * @typedef {import('../render/scene/validate.js').Image} Image
 */

/**
 * `complex` with points moved (server/scene/complex_ops.py move_points): `moves` maps a
 * point's index to [x, y, z], null keeping that coordinate.
 * @param {Complex} complex @param {Object<string, (number | null)[]>} moves @returns {Complex}
 */
export function movedPoints(complex, moves) {
  const points = complex.points.map((p) => [...p]);
  for (const [key, move] of Object.entries(moves)) {
    const i = Number(key);
    if (!Number.isInteger(i) || i < 0 || i >= points.length) {
      throw new Error(`point ${key} does not exist (${points.length} points)`);
    }
    points[i] = points[i].map((old, axis) => (move[axis] === null ? old : Number(move[axis])));
  }
  return { ...complex, points };
}

/**
 * `complex` with corners set (routes/complexes.py _with_corners): a face without corners of
 * its own takes the defaults first, then the edited one.
 * @param {Complex} complex
 * @param {{face: number, corner: number, vector: number[], thickness: number}[]} edits
 * @returns {Complex}
 */
export function withCorners(complex, edits) {
  const defaults = defaultCorners(complex);
  const faces = complex.faces.map((face) => ({ ...face }));
  for (const edit of edits) {
    const face = faces[edit.face];
    if (!face) throw new Error(`corners: face ${edit.face} does not exist (${faces.length} faces)`);
    const corners = (face.corners || defaults[edit.face]).map((/** @type {any} */ c) => ({ ...c }));
    corners[edit.corner] = { vector: [...edit.vector], thickness: edit.thickness };
    face.corners = corners;
  }
  return { ...complex, faces };
}

/**
 * The layer's shape and depth channels from `complex` at cols × rows, as the 16-bit images
 * the server stores (routes/complexes.py _channels).
 * @param {Complex} complex @param {number} cols @param {number} rows
 * @param {number} [supersample] odd: supersample² samples per pixel give the coverage
 * @returns {{shape: Image, depth: Image}}
 */
export function rasterisedChannels(complex, cols, rows, supersample = 5) {
  const raster = rasterize(complex, cols, rows, { supersample });
  const { codes, offset } = depthCodes(raster);
  if (offset !== 0) {
    // the server refuses it too (depth-out-of-range): the preview shows the last good one
    throw new Error(`the complex's z reaches below 0 (by ${-offset} px): keep z ≥ 0`);
  }
  const { shape } = raster;
  const data = new Uint16Array(shape.length);
  for (let i = 0; i < shape.length; i += 1) {
    data[i] = roundHalfEven(Math.min(1, Math.max(0, shape[i])) * 65535); // np.rint, as the server
  }
  return { shape: { rows, cols, channels: 4, data }, depth: { rows, cols, channels: 1, data: codes } };
}

/**
 * Cubic Bézier points of an edge, `count` + 1 of them from its start to its end.
 * @param {number[][]} ctrl four control points @param {number} count @returns {number[][]}
 */
function sampled(ctrl, count) {
  const out = [];
  for (let k = 0; k <= count; k += 1) {
    const t = k / count;
    const s = 1 - t;
    const w = [s * s * s, 3 * s * s * t, 3 * s * t * t, t * t * t];
    out.push([0, 1].map((axis) => w.reduce((sum, wi, i) => sum + wi * ctrl[i][axis], 0)));
  }
  return out;
}

/**
 * Face `f`'s boundary as a closed polyline (each edge run as the face runs it).
 * @param {Complex} complex @param {number} f @param {number} [perEdge] @returns {number[][]}
 */
export function faceLoop(complex, f, perEdge = 24) {
  const { reversed } = faceCorners(complex, f);
  /** @type {number[][]} */
  const loop = [];
  complex.faces[f].edges.forEach((/** @type {number} */ e, /** @type {number} */ k) => {
    const ids = complex.edges[e].points;
    const run = reversed[k] ? [...ids].reverse() : ids;
    loop.push(...sampled(run.map((i) => complex.points[i]), perEdge).slice(0, -1));
  });
  return loop;
}

/** Whether `point` is inside the polygon `loop` (even–odd).
 *  @param {number[][]} loop @param {number[]} point */
function inside(loop, point) {
  const [x, y] = point;
  let odd = false;
  for (let i = 0, j = loop.length - 1; i < loop.length; j = i, i += 1) {
    const [xi, yi] = loop[i];
    const [xj, yj] = loop[j];
    if ((yi > y) !== (yj > y) && x < xj + (y - yj) * (xi - xj) / (yi - yj)) odd = !odd;
  }
  return odd;
}

/** Distance from `point` to the segment a–b. @param {number[]} point @param {number[]} a
 *  @param {number[]} b */
function toSegment(point, a, b) {
  const dx = b[0] - a[0];
  const dy = b[1] - a[1];
  const length = dx * dx + dy * dy;
  const t = length > 0 ? Math.min(1, Math.max(0, ((point[0] - a[0]) * dx + (point[1] - a[1]) * dy) / length)) : 0;
  return Math.hypot(point[0] - a[0] - t * dx, point[1] - a[1] - t * dy);
}

/**
 * The face and the edge under `point` (the complex's own pixels): the last visible face
 * listed whose boundary holds it (later faces cover earlier ones, as they rasterise), and
 * the nearest edge within `reach` px; null where there is none.
 * @param {Complex} complex @param {number[]} point @param {number} reach
 * @returns {{face: number | null, edge: number | null}}
 */
export function pickAt(complex, point, reach) {
  let face = null;
  complex.faces.forEach((f, index) => {
    if (f.visible !== false && inside(faceLoop(complex, index), point)) face = index;
  });
  let edge = null;
  let best = reach;
  complex.edges.forEach((e, index) => {
    const line = sampled(e.points.map((i) => complex.points[i]), 24);
    for (let k = 1; k < line.length; k += 1) {
      const distance = toSegment(point, line[k - 1], line[k]);
      if (distance <= best) {
        best = distance;
        edge = index;
      }
    }
  });
  return { face, edge };
}
