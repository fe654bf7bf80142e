// @ts-check
/**
 * The ray families of the height scans (the layouts the GPU scan passes draw on);
 * mirrors server/scene/scan.py (polar_layout, parallel_layout, START_SPREAD_PX,
 * DEPTH_SPREAD_PX). The scans themselves run on the GPU (web/shaders/scan_*.frag).
 *
 * A layer is resampled on polar rays about a point light's foot — all angles from the
 * foot when the foot lies on the layer's rectangle, else only the sector the rectangle
 * subtends, from its nearest distance — or on parallel lines for a directional light.
 */

import { local } from './geometry.js';
import { layerCorners, sector, segmentDistance } from './rayscan.js';

/** @typedef {import('./geometry.js').LayerGeometry} LayerGeometry */
/** @typedef {import('./rayscan.js').Point} Point */

/**
 * Largest difference between the segment starts of the rays a lookup blends (px). Straight
 * edges met at a slant give differences of h/tan(angle); 2 px keeps edges met at more than
 * ~14° (and the common 2:1 slope, exactly at 1 px) interpolated, grazing ones walked.
 */
export const START_SPREAD_PX = 2.0;
/** Largest difference of K1 = G1 − Z between the rays a lookup blends (px). */
export const DEPTH_SPREAD_PX = 0.25;

/**
 * Polar rays about a point light's foot: angle ``theta0 + a·dtheta``, radius
 * ``s0 + j·h``; ``full`` when the foot lies on the layer (all angles, from the foot).
 *
 * @typedef {object} PolarLayout
 * @property {boolean} full
 * @property {number} count rays
 * @property {number} theta0
 * @property {number} dtheta
 * @property {number} s0
 * @property {number} h
 * @property {number} samples per ray
 */

/**
 * Parallel lines along ``d``: line ``a`` at ``u0 + a·h`` across, sample ``j`` at
 * ``v0 + j·h`` along.
 *
 * @typedef {object} ParallelLayout
 * @property {number} count lines
 * @property {number} u0
 * @property {number} v0
 * @property {number} h
 * @property {number} samples per line
 * @property {[number, number]} normal ``(−d_y, d_x)``
 */

/** The rectangle's edges as corner index pairs (corners in layerCorners' order). */
export const EDGES = [[0, 1], [1, 3], [3, 2], [2, 0]];

/**
 * The polar rays that cover a layer for a point light whose foot is ``foot``; their
 * spacing at their far end is ``h / angular`` (``polar_layout``; ``angular``: Quality.angular).
 *
 * @param {LayerGeometry} geometry
 * @param {Point} foot
 * @param {number} oversample samples per pixel, along and across rays
 * @param {number} [angular]
 * @returns {PolarLayout}
 */
export function polarLayout(geometry, foot, oversample, angular = 1.0) {
  const corners = layerCorners(geometry);
  const h = 1.0 / oversample;
  const rMax = Math.max(...corners.map(([x, y]) => Math.sqrt((x - foot[0]) * (x - foot[0]) + (y - foot[1]) * (y - foot[1])))) + 1.0;
  const [u, v] = local(geometry, foot[0], foot[1]);
  const { rows, cols } = geometry.shape;
  const full = -1.0 <= u && u <= cols + 1.0 && -1.0 <= v && v <= rows + 1.0;
  let theta0 = 0.0;
  let dtheta;
  let count;
  let s0 = 0.0;
  if (full) {
    count = 2 * Math.ceil(Math.PI * rMax * oversample * angular);
    dtheta = (2.0 * Math.PI) / count;
  } else {
    ({ theta0, dtheta, count } = sector(corners, foot, rMax, oversample * angular));
    const rMin = Math.min(...EDGES.map(([i, j]) => segmentDistance(foot, corners[i], corners[j])));
    s0 = Math.max(0.0, rMin - h);
  }
  const samples = Math.ceil((rMax - s0) / h) + 2;
  return { full, count, theta0, dtheta, s0, h, samples };
}

/**
 * The parallel lines along the unit direction ``d`` that cover a layer (``parallel_layout``).
 *
 * @param {LayerGeometry} geometry
 * @param {Point} d
 * @param {number} oversample samples per pixel, along and across lines
 * @returns {ParallelLayout}
 */
export function parallelLayout(geometry, d, oversample) {
  const corners = layerCorners(geometry);
  const h = 1.0 / oversample;
  /** @type {Point} */
  const normal = [-d[1], d[0]];
  const u = corners.map(([x, y]) => x * normal[0] + y * normal[1]);
  const v = corners.map(([x, y]) => x * d[0] + y * d[1]);
  const u0 = Math.min(...u);
  const v0 = Math.min(...v) - h;
  const count = Math.ceil((Math.max(...u) - u0) / h) + 2;
  const samples = Math.ceil((Math.max(...v) - v0) / h) + 2;
  return { count, u0, v0, h, samples, normal };
}
