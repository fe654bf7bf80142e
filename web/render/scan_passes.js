// @ts-check
// Heights on the GPU by scans along rays (web/shaders/scan_*.frag, heights_lookup.frag);
// mirrors server/render/scan_passes.py, whose header explains the method.

import { SCAN_OVERSAMPLE } from './quality.js';
import { parallelDirection } from './scene/lights.js';
import { layerCorners } from './scene/rayscan.js';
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
/** Bands of rays a ray grid's draws are cut into (lib/rows.glsl, registry.py ROW_BANDS). */
export const ROW_BANDS = 64;
/**
 * Samples a ray grid's draws take past the farthest point of the region a band of its rays
 * serves (scan_passes.py: ROW_END_MARGIN says why three).
 */
export const ROW_END_MARGIN = 3;
/** A band's rays are a multiple of this many (scan_passes.py: ROW_TILE says why). */
export const ROW_TILE = 64;
/**
 * The two-level scan's block, in samples (scan_passes.py: SCAN_BLOCK says how scanRows uses
 * it).
 */
export const SCAN_BLOCK = 16;

/**
 * @typedef {[number, number]} Point
 * @typedef {{u_grid: [number, number], u_band_rows: number, u_band_ends: number[]}} RowEnds
 *   lib/rows.glsl's uniforms
 */

/**
 * The part of the convex `polygon` where n · q >= c (Sutherland–Hodgman, one half-plane).
 * @param {Point[]} polygon @param {Point} n @param {number} c @returns {Point[]}
 */
function clip(polygon, n, c) {
  /** @type {Point[]} */
  const kept = [];
  polygon.forEach((p, i) => {
    const q = polygon[(i + 1) % polygon.length];
    const dp = n[0] * p[0] + n[1] * p[1] - c;
    const dq = n[0] * q[0] + n[1] * q[1] - c;
    if (dp >= 0.0) kept.push(p);
    if ((dp >= 0.0) !== (dq >= 0.0)) {
      const t = dp / (dp - dq);
      kept.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
    }
  });
  return kept;
}

/**
 * lib/rows.glsl's uniforms for a grid of `count` rays of `samples` samples `h` apart, where
 * `reach(first, last)` is how far past sample 0 (px) the region reaches that rays
 * first − 1 to last + 1 cross (null where they miss it).
 * @param {number} count @param {number} samples @param {number} h
 * @param {(first: number, last: number) => number | null} reach @returns {RowEnds}
 */
function rowEnds(count, samples, h, reach) {
  const rows = ROW_TILE * Math.max(1, Math.ceil(count / (ROW_BANDS * ROW_TILE)));
  const ends = [];
  for (let band = 0; band < ROW_BANDS; band += 1) {
    const first = band * rows;
    const far = first < count ? reach(first, Math.min(count, first + rows) - 1) : null;
    const drawn = far === null ? 0 : Math.ceil(far / h) + ROW_END_MARGIN;
    ends.push(Math.min(samples, Math.max(0, drawn)));
  }
  return { u_grid: [samples, count], u_band_rows: rows, u_band_ends: ends };
}

/**
 * lib/rows.glsl's uniforms for polar rays about `foot` serving the convex `polygon`
 * (scan_passes.py: polar_row_ends).
 * @param {Point[]} polygon @param {Point} foot @param {number} theta0 @param {number} dtheta
 * @param {number} s0 @param {number} h @param {number} count @param {number} samples
 * @returns {RowEnds}
 */
export function polarRowEnds(polygon, foot, theta0, dtheta, s0, h, count, samples) {
  const [fx, fy] = foot;
  return rowEnds(count, samples, h, (first, last) => {
    let part = polygon;
    if ((last - first + 2) * dtheta < Math.PI) { // a wider wedge is not the two half-planes
      const a = theta0 + (first - 1) * dtheta;
      const b = theta0 + (last + 1) * dtheta;
      const [ca, sa, cb, sb] = [Math.cos(a), Math.sin(a), Math.cos(b), Math.sin(b)];
      part = clip(part, [-sa, ca], -sa * fx + ca * fy); // left of direction a
      part = clip(part, [sb, -cb], sb * fx - cb * fy); // right of direction b
    }
    if (part.length === 0) return null;
    return Math.max(...part.map(([x, y]) => Math.sqrt((x - fx) * (x - fx) + (y - fy) * (y - fy)))) - s0;
  });
}

/**
 * lib/rows.glsl's uniforms for parallel lines along `d` serving the convex `polygon`
 * (scan_passes.py: parallel_row_ends).
 * @param {Point[]} polygon @param {Point} normal @param {Point} d @param {number} u0
 * @param {number} v0 @param {number} h @param {number} count @param {number} samples
 * @returns {RowEnds}
 */
export function parallelRowEnds(polygon, normal, d, u0, v0, h, count, samples) {
  return rowEnds(count, samples, h, (first, last) => {
    let part = clip(polygon, normal, u0 + (first - 1) * h);
    part = clip(part, [-normal[0], -normal[1]], -(u0 + (last + 1) * h));
    if (part.length === 0) return null;
    return Math.max(...part.map(([x, y]) => x * d[0] + y * d[1])) - v0;
  });
}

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
 * The segmented scan along the rows of `source` (`count` rays of `samples` samples, drawn as
 * far along as `rows` says); the target holding it goes to `owned`, and the others it drew
 * into are handed back (scan_passes.py: scan_rows). `programs`: the first step, the others
 * and the join.
 * @param {Frame} frame @param {[string, string, string]} programs @param {Texture} source
 * @param {number} samples @param {number} count @param {RowEnds} rows
 * @param {(Texture | Framebuffer)[]} owned @returns {Texture}
 */
export function scanRows(frame, programs, source, samples, count, rows, owned) {
  const [first, step, join] = programs;
  /** @type {import('./frame.js').Rect} */
  const rect = [0, 0, samples, count];
  const options = { roundTo: GRID_ROUND, cleared: false };
  const pair = [frame.target(samples, count, 1, options), frame.target(samples, count, 1, options)];
  /** @type {(Texture | Framebuffer)[]} */
  const scratch = []; // the block totals and their scan
  /** @type {import('./frame.js').Target | null} */
  let held = null; // the one of the pair holding the scan, once done
  try {
    const twoLevel = samples > 4 * SCAN_BLOCK;
    const block = twoLevel ? SCAN_BLOCK : 0;
    const reach = twoLevel ? SCAN_BLOCK : samples;
    let turn = 0;
    let offset = 1;
    let name = first;
    while (offset < reach || name !== step) {
      const [textures, fbo] = pair[turn];
      frame.draw(name, fbo, rect, { u_offset: offset, u_block: block, ...rows },
        { u_source: source });
      source = textures[0];
      turn = 1 - turn;
      offset *= 4;
      name = step;
    }
    if (twoLevel) {
      const blocks = Math.ceil(samples / SCAN_BLOCK);
      const [totals, totalsFbo] = frame.target(blocks, count, 1, options);
      scratch.push(...totals, totalsFbo);
      frame.draw('scan_blocks', totalsFbo, [0, 0, blocks, count], { u_block: SCAN_BLOCK },
        { u_source: source });
      /** @type {RowEnds} */
      const small = { u_grid: [blocks, count], u_band_rows: rows.u_band_rows,
        u_band_ends: rows.u_band_ends.map((end) => Math.ceil(end / SCAN_BLOCK)) };
      const scanned = scanRows(frame, [step, step, join], totals[0], blocks, count, small,
        scratch);
      frame.draw(join, pair[turn][1], rect, { u_block: SCAN_BLOCK, ...rows },
        { u_source: source, u_blocks: scanned });
      turn = 1 - turn;
    }
    held = pair[1 - turn];
    owned.push(...held[0], held[1]);
    return held[0][0];
  } finally {
    const spare = pair.filter((target) => target !== held)
      .flatMap(([textures, fbo]) => [...textures, fbo]);
    frame.release(...scratch, ...spare);
  }
}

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
  const corners = layerCorners(inputs.geometry);
  const region = [corners[0], corners[1], corners[3], corners[2]];
  const rows = polar
    ? polarRowEnds(region, family.u_foot, family.u_theta0, family.u_dtheta, family.u_r0,
      family.u_h, lay.count, lay.samples)
    : parallelRowEnds(region, family.u_ray_normal, family.u_ray_dir, family.u_u0, family.u_v0,
      family.u_h, lay.count, lay.samples);
  /** @type {Object<string, any>} */
  const common = {
    ...uniforms,
    ...family,
    ...rows,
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
    const source = scanRows(frame, ['scan_step', 'scan_step', 'scan_join'], warp[0], lay.samples,
      lay.count, rows, owned);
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
