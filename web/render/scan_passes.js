// @ts-check
// Heights on the GPU by scans along rays (web/shaders/scan_*.frag, heights_lookup.frag);
// mirrors server/render/scan_passes.py, whose header explains the method.

import { SCAN_OVERSAMPLE } from './quality.js';
import { parallelDirection } from './scene/lights.js';
import { DEPTH_SPREAD_PX, START_SPREAD_PX, parallelLayout, polarLayout } from './scene/scan.js';

/**
 * Ray grids change size as the light moves; their targets are rounded up to a multiple of
 * this, so that the frames of a moving light reuse pooled targets.
 */
export const GRID_ROUND = 128;
/**
 * A ray grid's texels per canvas pixel at most, on parallel lines and on polar rays (of a
 * canvas of at least GRID_FLOOR_PX; server/render/scan_passes.py says why): a layer
 * reaching far beyond the canvas takes the walk, so its targets grow with the canvas.
 */
export const MAX_PARALLEL_TEXELS_PER_PX = 10;
export const MAX_POLAR_TEXELS_PER_PX = 48;
export const GRID_FLOOR_PX = 64 * 64;
export const MAX_GRID_TARGET_BYTES = 2 ** 31 - 1;

/**
 * Whether the layout's ray grid is small enough to scan (scan_passes.py: grid_fits).
 * @param {Document} document @param {{count: number, samples: number}} lay
 * @param {boolean} polar
 */
export function gridFits(document, lay, polar) {
  const perPx = polar ? MAX_POLAR_TEXELS_PER_PX : MAX_PARALLEL_TEXELS_PER_PX;
  const canvas = Math.max(GRID_FLOOR_PX, document.canvas.width * document.canvas.height);
  const rounded = Math.ceil(lay.count / GRID_ROUND) * Math.ceil(lay.samples / GRID_ROUND) *
    GRID_ROUND * GRID_ROUND;
  return lay.count * lay.samples <= perPx * canvas && rounded * 16 <= MAX_GRID_TARGET_BYTES;
}

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./uniforms.js').LayerInputs} LayerInputs
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 */

/**
 * @param {Document} document @param {LayerInputs} inputs @param {Light} light
 * @param {number} oversample @param {number} angular
 * @returns {[{count: number, samples: number}, boolean, Object<string, any>]}
 */
function layout(document, inputs, light, oversample, angular) {
  const geometry = inputs.geometry;
  if (light.kind === 'directional') {
    const d = parallelDirection(light, document.default_ray_angle_deg);
    const lay = parallelLayout(geometry, d, oversample);
    return [lay, false, {
      u_parallel: 1,
      u_ray_dir: [d[0], d[1]],
      u_ray_normal: [...lay.normal],
      u_u0: lay.u0,
      u_v0: lay.v0,
      u_h: lay.h,
      u_full: 0,
    }];
  }
  /** @type {[number, number]} */
  const foot = [light.position[0], light.position[1]];
  const polar = polarLayout(geometry, foot, oversample, angular);
  return [polar, true, {
    u_parallel: 0,
    u_foot: foot,
    u_theta0: polar.theta0,
    u_dtheta: polar.dtheta,
    u_r0: polar.s0,
    u_h: polar.h,
    u_full: polar.full ? 1 : 0,
  }];
}

/**
 * Draw one layer's heights for one light into `rect` by scans; false (nothing drawn) where
 * the scan does not apply (quantised depth, rays beyond the texture size, or a grid too
 * large: gridFits).
 * @param {Frame} frame @param {Document} document @param {LayerInputs} inputs @param {Light} light
 * @param {Object<string, any>} uniforms @param {Object<string, Texture>} samplers
 * @param {Framebuffer} fbo @param {import('./frame.js').Rect} rect
 * @param {number} [oversample] @param {string} [edges] @param {number} [angular]
 */
export function scanHeightsInto(frame, document, inputs, light, uniforms, samplers, fbo, rect,
  oversample = SCAN_OVERSAMPLE, edges = 'walk', angular = 1.0) {
  if ('depth' in inputs.images && inputs.layer.material.n > 0) {
    // q_n makes K1 = G1 − Z vary along a segment; the GPU scan keeps no per-sample G1
    return false;
  }
  const [lay, polar, family] = layout(document, inputs, light, oversample, angular);
  if (Math.max(lay.count, lay.samples) > frame.maxTexture || !gridFits(document, lay, polar)) {
    return false;
  }
  /** @type {Object<string, any>} */
  const common = {
    ...uniforms,
    ...family,
    // the start spread limit (scan.py: scan_heights), wider with wider polar rays
    u_oversample: (oversample * START_SPREAD_PX) / (polar ? angular : 1.0),
    u_depth_spread: DEPTH_SPREAD_PX,
    u_blend_edges: edges === 'blend' ? 1 : 0,
    u_rays: lay.count,
    u_samples: lay.samples,
  };
  const shape = { u_shape: samplers.u_shape };
  /** @type {(Texture | Framebuffer)[]} */
  const owned = [];
  /** @type {import('./frame.js').Rect} */
  const grid = [0, 0, lay.samples, lay.count];
  const options = { roundTo: GRID_ROUND, cleared: false };
  try {
    const [warp, warpFbo] = frame.target(lay.samples, lay.count, 2, options);
    owned.push(...warp, warpFbo);
    frame.draw('scan_warp', warpFbo, grid, common, shape);
    const pair = [frame.target(lay.samples, lay.count, 1, options),
      frame.target(lay.samples, lay.count, 1, options)];
    owned.push(...pair.flatMap(([textures, f]) => [...textures, f]));
    let source = warp[0];
    let turn = 0;
    for (let offset = 1; offset < lay.samples; offset *= 4) {
      const [textures, target] = pair[turn];
      frame.draw('scan_step', target, grid, { u_offset: offset }, { u_source: source });
      source = textures[0];
      turn = 1 - turn;
    }
    const [carry, carryFbo] = frame.target(1, lay.count, 1, { roundTo: GRID_ROUND });
    owned.push(...carry, carryFbo);
    if (common.u_full) {
      frame.draw('scan_carry', carryFbo, [0, 0, 1, lay.count], common,
        { ...shape, u_scanned: source, u_field: warp[1] });
    }
    const [corners, cornersFbo] = frame.target(lay.samples, lay.count, 1, options);
    owned.push(...corners, cornersFbo);
    const tables = { u_scanned: source, u_warp: warp[0], u_field: warp[1], u_carry: carry[0] };
    frame.draw('scan_corners', cornersFbo, grid, common, tables);
    const lookup = { ...samplers, u_corners: corners[0] };
    const depth = 'depth' in inputs.images ? '_depth' : '';
    frame.draw(`heights_lookup${depth}`, fbo, rect, common, lookup);
    return true;
  } finally {
    frame.release(...owned);
  }
}
