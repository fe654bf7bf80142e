// @ts-check
/**
 * Light geometry: ray directions in the canvas plane and 3D light vectors; mirrors
 * server/scene/lights.py (default_direction, parallel_direction, light_vectors, OVERHEAD).
 *
 * For a point light the rays in the canvas plane start at its foot ``(x, y)``; for a
 * directional light they are parallel, ``d = −ω_xy/|ω_xy|`` (DESIGN.md §2).
 */

import { hypot, radians } from './numeric.js';

/** @typedef {import('./model.js').Light} Light */
/** @typedef {import('./model.js').DirectionalLight} DirectionalLight */

/** Below this horizontal distance (px) from a point light's foot the ray direction is undefined. */
export const DEGENERATE_PX = 1e-6;
/** Below this |ω_xy| a directional light is straight overhead (its rays take the default angle). */
export const OVERHEAD_XY = 1e-6;

/**
 * Rays for AO and ordering when a document has no light: straight overhead, so the
 * document's ``default_ray_angle_deg`` gives their direction (frozen: shared).
 *
 * @type {Readonly<DirectionalLight>}
 */
export const OVERHEAD = Object.freeze({
  kind: /** @type {const} */ ('directional'),
  direction: /** @type {[number, number, number]} */ (Object.freeze([0.0, 0.0, 1.0])),
  color: /** @type {[number, number, number]} */ (Object.freeze([1.0, 1.0, 1.0])),
  intensity: 1.0,
  angular_radius_deg: 0.0,
});

/**
 * Unit ray direction for ``default_ray_angle_deg`` (scene frame: 90° points down).
 *
 * @param {number} angleDeg
 * @returns {[number, number]}
 */
export function defaultDirection(angleDeg) {
  const theta = radians(angleDeg);
  return [Math.cos(theta), Math.sin(theta)];
}

/**
 * The common ray direction ``d = −ω_xy/|ω_xy|`` of a directional light (the default
 * angle's direction when it is straight overhead).
 *
 * @param {DirectionalLight} light
 * @param {number} defaultRayAngleDeg
 * @returns {[number, number]}
 */
export function parallelDirection(light, defaultRayAngleDeg) {
  const [wx, wy] = light.direction;
  const norm = hypot(wx, wy);
  if (norm < OVERHEAD_XY) return defaultDirection(defaultRayAngleDeg);
  return [-wx / norm, -wy / norm];
}

/**
 * The unit vector from the 3D point ``(x, y, z)`` toward the light, and the distance to
 * it (``light_vectors`` at one point; ``(0, 0, 1)`` at the light itself).
 *
 * @param {Light} light
 * @param {number} x
 * @param {number} y
 * @param {number} z
 * @returns {{toward: [number, number, number], distance: number}} distance Infinity for a
 *   directional light
 */
export function lightVectors(light, x, y, z) {
  if (light.kind === 'directional') {
    const [dx, dy, dz] = light.direction;
    return { toward: [dx, dy, dz], distance: Infinity };
  }
  const delta = [light.position[0] - x, light.position[1] - y, light.position[2] - z];
  // np.linalg.norm over the last axis: the root of the squares summed in order
  const distance = Math.sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2]);
  if (!(distance > 0.0)) return { toward: [0.0, 0.0, 1.0], distance };
  return { toward: [delta[0] / distance, delta[1] / distance, delta[2] / distance], distance };
}
