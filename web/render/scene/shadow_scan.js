// @ts-check
/**
 * The ray family of the hard-shadow band scans; mirrors server/scene/shadow_scan.py
 * (ray_family, with the fields server/render/shadow_passes.py reads). The band scans
 * themselves run on the GPU (web/shaders/band_*.frag).
 *
 * Rays are ``origin + s·e``, ``s = s0 + j·h``: polar about a point light's foot (every
 * angle when the foot is over the canvas, else the sector the canvas subtends, from a
 * sample before its nearest point), or parallel lines for a directional light.
 */

import { parallelDirection } from './lights.js';
import { hypot } from './numeric.js';
import { sector, segmentDistance } from './rayscan.js';
import { EDGES } from './scan.js';

/** @typedef {import('./model.js').Light} Light */
/** @typedef {import('./rayscan.js').Point} Point */

/**
 * Python's ``_Family``, less the per-ray origins and directions (``rays`` counts them).
 * Fields that do not apply to the kind keep the Python defaults.
 *
 * @typedef {object} RayFamily
 * @property {'polar' | 'parallel'} kind
 * @property {number} rays origins.shape[0]: rays (polar) or lines (parallel)
 * @property {number} h step along a ray and between lines
 * @property {number} samples per ray
 * @property {number} s0 first sample's distance from the foot (polar; 0 for parallel)
 * @property {number} u0 first line's offset across (parallel; 0 for polar)
 * @property {number} v0 first sample's offset along (parallel; 0 for polar)
 * @property {Point} normal ``(−d_y, d_x)`` (parallel; (0, 0) for polar)
 * @property {Point} d ray direction (parallel; (0, 0) for polar)
 * @property {number} tan ``ω_z/|ω_xy|``, the light's elevation slope (parallel; 0 for polar)
 * @property {Point} foot the light's foot (polar; (0, 0) for parallel)
 * @property {number} z the light's height (polar; Infinity for parallel)
 * @property {number} dtheta angle step (polar; 1 for parallel)
 * @property {number} theta0 first angle (polar; 0 for parallel)
 * @property {boolean} wrap whether the rays go all round (polar over the canvas; true for parallel)
 */

/**
 * The ray family covering a ``width × height`` canvas (``ray_family``): polar rays
 * ``angular`` per sample spacing at their far end (Quality.angular).
 *
 * @param {Light} light
 * @param {number} width
 * @param {number} height
 * @param {number} oversample samples per pixel, along and across rays
 * @param {number} [angular]
 * @returns {RayFamily}
 */
export function rayFamily(light, width, height, oversample, angular = 1.0) {
  const h = 1.0 / oversample;
  /** @type {Point[]} */
  const corners = [[0.0, 0.0], [width, 0.0], [0.0, height], [width, height]];
  const defaults = { s0: 0.0, u0: 0.0, v0: 0.0, normal: /** @type {Point} */ ([0.0, 0.0]), d: /** @type {Point} */ ([0.0, 0.0]), tan: 0.0, foot: /** @type {Point} */ ([0.0, 0.0]), z: Infinity, dtheta: 1.0, theta0: 0.0, wrap: true };
  if (light.kind === 'directional') {
    const d = parallelDirection(light, 90.0);
    const [wx, wy, wz] = light.direction;
    const norm = hypot(wx, wy);
    // Python divides by it (ZeroDivisionError); overhead lights are marched, never scanned
    if (norm === 0.0) throw new Error('light: straight overhead (|ω_xy| = 0); there are no parallel rays to scan');
    /** @type {Point} */
    const normal = [-d[1], d[0]];
    const u = corners.map(([x, y]) => x * normal[0] + y * normal[1]);
    const v = corners.map(([x, y]) => x * d[0] + y * d[1]);
    const [umin, vmin] = [Math.min(...u), Math.min(...v)];
    const rays = Math.ceil((Math.max(...u) - umin) / h) + 2;
    const samples = Math.ceil((Math.max(...v) - vmin) / h) + 3;
    return { ...defaults, kind: 'parallel', rays, h, samples, u0: umin, v0: vmin - h, normal, d, tan: wz / norm };
  }
  /** @type {Point} */
  const foot = [light.position[0], light.position[1]];
  const rMax = Math.max(...corners.map(([x, y]) => Math.sqrt((x - foot[0]) * (x - foot[0]) + (y - foot[1]) * (y - foot[1])))) + 1.0;
  const outside = !(foot[0] >= 0.0 && foot[0] <= width && foot[1] >= 0.0 && foot[1] <= height);
  let theta0 = 0.0;
  let dtheta;
  let rays;
  let s0 = 0.0;
  if (outside) {
    // only the sector of angles the canvas subtends (a far light needs few rays), from a
    // sample before the canvas's nearest point (nothing nearer casts)
    ({ theta0, dtheta, count: rays } = sector(corners, foot, rMax, oversample * angular));
    const rMin = Math.min(...EDGES.map(([i, j]) => segmentDistance(foot, corners[i], corners[j])));
    s0 = Math.max(0.0, rMin - h);
  } else {
    rays = 2 * Math.ceil(Math.PI * rMax * oversample * angular);
    dtheta = (2.0 * Math.PI) / rays;
  }
  const samples = Math.ceil((rMax - s0) / h) + 2;
  return { ...defaults, kind: 'polar', rays, h, samples, s0, foot, z: light.position[2], dtheta, theta0, wrap: !outside };
}
