// @ts-check
/**
 * The geometry helpers of the ray families; mirrors the parts of server/scene/rayscan.py
 * that the layouts use (layer_corners, segment_distance, sector). Points are [x, y].
 */

import { clip } from './numeric.js';

/** @typedef {import('./geometry.js').LayerGeometry} LayerGeometry */
/** @typedef {[number, number]} Point */

/**
 * The layer rectangle's corners on the canvas, grown by 1 px (``layer_corners``), in the
 * order (−1, −1), (cols + 1, −1), (−1, rows + 1), (cols + 1, rows + 1).
 *
 * @param {LayerGeometry} geometry
 * @returns {Point[]}
 */
export function layerCorners(geometry) {
  const { rows, cols } = geometry.shape;
  const m = geometry.toCanvas;
  /** @type {Point[]} */
  const local = [[-1.0, -1.0], [cols + 1.0, -1.0], [-1.0, rows + 1.0], [cols + 1.0, rows + 1.0]];
  return local.map(([u, v]) => [u * m[0][0] + v * m[0][1] + m[0][2], u * m[1][0] + v * m[1][1] + m[1][2]]);
}

/**
 * ``a·b`` of 2-vectors.
 *
 * @param {Point} a
 * @param {Point} b
 * @returns {number}
 */
export function dot(a, b) {
  return a[0] * b[0] + a[1] * b[1];
}

/**
 * Distance from ``c`` to the segment ``ab`` (``segment_distance``).
 *
 * @param {Point} c
 * @param {Point} a
 * @param {Point} b
 * @returns {number}
 */
export function segmentDistance(c, a, b) {
  /** @type {Point} */
  const ab = [b[0] - a[0], b[1] - a[1]];
  const raw = dot([c[0] - a[0], c[1] - a[1]], ab) / Math.max(dot(ab, ab), 1e-12);
  const t = clip(raw, 0.0, 1.0);
  /** @type {Point} */
  const off = [c[0] - (a[0] + t * ab[0]), c[1] - (a[1] + t * ab[1])];
  return Math.sqrt(dot(off, off));
}

/**
 * The angle ``x`` wrapped into (−π, π] as numpy's ``angle(exp(1j·x))`` computes it.
 *
 * @param {number} x
 * @returns {number}
 */
export function wrapAngle(x) {
  return Math.atan2(Math.sin(x), Math.cos(x));
}

/**
 * The fan of rays from ``foot`` (outside the convex polygon ``corners``) that covers it:
 * first angle, angle step and ray count, with 2 px of margin at ``rMax`` (``sector``).
 *
 * @param {Point[]} corners
 * @param {Point} foot
 * @param {number} rMax
 * @param {number} oversample
 * @returns {{theta0: number, dtheta: number, count: number}}
 */
export function sector(corners, foot, rMax, oversample) {
  // corners.mean(axis=0): summed in order from the first row, then divided by the count
  const sx = corners.slice(1).reduce((sum, p) => sum + p[0], corners[0][0]);
  const sy = corners.slice(1).reduce((sum, p) => sum + p[1], corners[0][1]);
  const centre = [sx / corners.length - foot[0], sy / corners.length - foot[1]];
  const phi = Math.atan2(centre[1], centre[0]);
  const rel = corners.map((p) => wrapAngle(Math.atan2(p[1] - foot[1], p[0] - foot[0]) - phi));
  const lo = Math.min(...rel) - 2.0 / rMax;
  const hi = Math.max(...rel) + 2.0 / rMax;
  const count = Math.ceil((hi - lo) * rMax * oversample) + 2;
  return { theta0: phi + lo, dtheta: (hi - lo) / (count - 1), count };
}
