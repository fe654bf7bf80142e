// @ts-check
// Hard shadows on the GPU by band scans along rays (web/shaders/band_*.frag); mirrors
// server/render/shadow_passes.py, whose header explains the method.

import { SCAN_OVERSAMPLE } from './quality.js';
import { GRID_ROUND, parallelRowEnds, polarRowEnds, scanRows } from './scan_passes.js';
import { rayFamily } from './scene/shadow_scan.js';

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./uniforms.js').LayerInputs} LayerInputs
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 */

/**
 * Whether this light's shadows come from the band scan: every hard light but one straight
 * overhead, while its rays fit a texture (shadow_passes.py: scannable says why).
 * @param {Frame} frame @param {Document} document @param {Light} light
 * @param {number} [oversample] @param {number} [angular]
 */
export function scannable(frame, document, light, oversample = SCAN_OVERSAMPLE, angular = 1.0) {
  const { width, height } = document.canvas;
  let wanted;
  if (light.kind === 'point') {
    wanted = !(document.render.soft_shadows && light.radius_px > 0.0);
  } else {
    const hard = !(document.render.soft_shadows && light.angular_radius_deg > 0.0);
    wanted = hard && Math.hypot(light.direction[0], light.direction[1]) >= 1e-6;
  }
  if (!wanted) return false;
  const family = rayFamily(light, width, height, oversample, angular);
  // rays beyond the texture size: the march serves the light after all
  return Math.max(family.rays, family.samples) <= frame.maxTexture;
}

/**
 * @param {Light} light @param {number} width @param {number} height
 * @param {number} oversample @param {number} angular
 * @returns {[Object<string, any>, import('./scan_passes.js').RowEnds, number, number]}
 *   the family's uniforms, its grid's row ends (lib/rows.glsl; among the uniforms too),
 *   its rays and samples
 */
function familyUniforms(light, width, height, oversample, angular) {
  const family = rayFamily(light, width, height, oversample, angular);
  const uniforms = {
    u_parallel: family.kind === 'parallel' ? 1 : 0,
    u_foot: [family.foot[0], family.foot[1]],
    u_theta0: family.theta0,
    u_wrap: family.wrap ? 1 : 0,
    u_dtheta: family.dtheta,
    u_r0: family.s0,
    u_ray_dir: [family.d[0], family.d[1]],
    u_ray_normal: [family.normal[0], family.normal[1]],
    u_u0: family.u0,
    u_v0: family.v0,
    u_h: family.h,
    u_light_z: Number.isFinite(family.z) ? family.z : 0.0,
    u_tan: family.tan,
    u_rays: family.rays,
    u_samples: family.samples,
  };
  // the draws of the family's grid reach as far as the canvas does (lib/rows.glsl)
  /** @type {[number, number][]} */
  const canvas = [[-1.0, -1.0], [width + 1.0, -1.0], [width + 1.0, height + 1.0], [-1.0, height + 1.0]];
  const rows = family.kind === 'parallel'
    ? parallelRowEnds(canvas, family.normal, family.d, family.u0, family.v0, family.h,
      family.rays, family.samples)
    : polarRowEnds(canvas, family.foot, family.theta0, family.dtheta, family.s0, family.h,
      family.rays, family.samples);
  return [{ ...uniforms, ...rows }, rows, family.rays, family.samples];
}

/**
 * Write light `row`'s hard-shadow visibility of every receiving layer into its channel of
 * the visibility atlas (for a light that is scannable()).
 * @param {Frame} frame @param {LayerInputs[]} layers @param {Light} light @param {number} row
 * @param {Object<string, any>} common @param {Texture} heights @param {Framebuffer} visFbo
 * @param {number} width @param {number} height @param {number} [oversample] @param {number} [angular]
 */
export function scanLightInto(frame, layers, light, row, common, heights, visFbo, width, height,
  oversample = SCAN_OVERSAMPLE, angular = 1.0) {
  const [family, rows, rays, samples] = familyUniforms(light, width, height, oversample, angular);
  /** @type {Object<string, any>} */
  const uniforms = { ...common, ...family, u_light_row: row };
  /** @type {import('./frame.js').Rect} */
  const rect = [0, 0, samples, rays];
  /** @type {(Texture | Framebuffer)[]} */
  const owned = [];
  /** @type {number[]} */
  const receivers = [];
  layers.forEach((inputs, i) => {
    if (inputs.layer.material.receives_shadows) receivers.push(i);
  });
  try {
    /** @type {Map<number, [Texture, Framebuffer]>} */
    const blocked = new Map();
    for (const r of receivers) {
      const [textures, fbo] = frame.target(width, height);
      owned.push(...textures, fbo);
      blocked.set(r, [textures[0], fbo]);
    }
    layers.forEach((inputs, k) => {
      if (!inputs.layer.material.casts_shadows) return;
      const [warp, warpFbo] = frame.target(samples, rays, 1, { roundTo: GRID_ROUND, cleared: false });
      owned.push(...warp, warpFbo);
      frame.draw('band_warp', warpFbo, rect, { ...uniforms, u_layer: k }, { u_heights: heights });
      const bands = scanRows(frame, ['band_first', 'band_step', 'band_join'], warp[0], samples,
        rays, rows, owned);
      frame.blendMax(() => {
        for (const [r, [, fbo]] of blocked) {
          const query = { ...uniforms, u_layer: k, u_receiver: r };
          // a receiver's blocked flags are read where it covers (0 elsewhere)
          frame.draw('band_query', fbo, layers[r].covered, query,
            { u_heights: heights, u_bands: bands });
        }
      });
    });
    frame.colorMask(visFbo, [row === 0, row === 1, row === 2, row === 3], () => {
      for (const [r, [texture]] of blocked) {
        const origin = [r * width, 0];
        frame.draw('band_merge', visFbo, [origin[0], origin[1], width, height],
          { u_origin: origin }, { u_blocked: texture });
      }
    });
  } finally {
    frame.release(...owned);
  }
}
