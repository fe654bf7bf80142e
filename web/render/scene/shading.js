// @ts-check
/**
 * Shading constants the renderer uploads; mirrors server/scene/shading.py (fresnel_knots).
 */

import { repr } from './numeric.js';

/** @typedef {import('./model.js').Material} Material */

/** The ShapeMap prototype's light slide for the ``field`` reflection (0.2/(0.1 + |l_z|)). */
export const SLIDE_Z_BIAS = 0.1;

/**
 * Knot positions (in ``c = n_z``, decreasing from 1) and values of the 4-knot Fresnel
 * curve (``fresnel_knots``).
 *
 * ``mock3d`` (companion §3.5): knots ``(1, A), (k1, 0), (k2, C), (0, 1)`` with
 * ``ν = (a + 1)/2``, ``A = lerp(0.02, 0.30, ν)``, ``C = lerp(0.4, 1, ν)``,
 * ``k = sqrt(1 − β²), sqrt(1 − γ²)``. ``shapemap`` (companion §1.3): its Chebyshev angle
 * proxy read as ``sin θ``, so a proxy value ``k`` sits at ``c = sqrt(1 − k²)``, with the
 * prototype's /4. ``schlick`` has no knots (an Error, as in Python).
 *
 * @param {Material} material
 * @returns {{positions: [number, number, number, number], values: [number, number, number, number]}}
 */
export function fresnelKnots(material) {
  const a = material.refraction_a;
  // x**2 in Python is pow(x, 2.0), which is x*x correctly rounded
  if (material.fresnel === 'mock3d') {
    const nu = (a + 1.0) / 2.0;
    const beta = material.fresnel_beta;
    const gamma = material.fresnel_gamma;
    return {
      positions: [1.0, Math.sqrt(1 - beta * beta), Math.sqrt(1 - gamma * gamma), 0.0],
      values: [0.02 + 0.28 * nu, 0.0, 0.4 + 0.6 * nu, 1.0],
    };
  }
  if (material.fresnel === 'shapemap') {
    const t = (1.0 + a) / 2.0;
    const [e, k2, k1, f0] = [0.8 + 0.2 * t, 0.6 + 0.1 * t, 0.5 - 0.3 * t, 1.0 - 0.9 * t];
    return {
      positions: [1.0, Math.sqrt(1 - k1 * k1), Math.sqrt(1 - k2 * k2), Math.sqrt(1 - e * e)],
      values: [f0 / 4.0, 0.0, 0.0, 0.25],
    };
  }
  throw new Error(`fresnel: ${repr(material.fresnel)} is not a piecewise-linear preset`);
}
