// @ts-check
// Quality knobs of a frame and choosing them from a frame-time budget (mirrors
// server/render/quality.py; its docstrings explain each knob).

/** ray samples per pixel, along and across, of the scans at full quality */
export const SCAN_OVERSAMPLE = 2.0;

/**
 * @typedef {{scale: number, oversample: number, ao_directions: number | null,
 *   ao_samples: number | null, ao: 'multiscale' | null, shadow_step: number | null,
 *   angular: number, edges: 'walk' | 'blend', extra_lights_scale: number | null,
 *   name: string}} Quality
 */

/**
 * A quality level (defaults: FULL's), validated as Quality.__post_init__ does.
 * @param {Partial<Quality>} fields
 * @returns {Readonly<Quality>}
 */
export function quality(fields = {}) {
  /** @type {Quality} */
  const level = {
    scale: 1.0, oversample: SCAN_OVERSAMPLE, ao_directions: null, ao_samples: null, ao: null,
    shadow_step: null, angular: 1.0, edges: 'walk', extra_lights_scale: null, name: 'full',
    ...fields,
  };
  if (!(level.scale > 0.0 && level.scale <= 1.0)) {
    throw new RangeError(`scale: expected a fraction in (0, 1], got ${level.scale}`);
  }
  if (!(level.oversample >= 0.5 && level.oversample <= 4.0)) {
    throw new RangeError(`oversample: expected 0.5 to 4 samples per pixel, got ${level.oversample}`);
  }
  if (!(level.angular >= 0.25 && level.angular <= 1.0)) {
    throw new RangeError(`angular: expected 0.25 to 1 rays per sample spacing, got ${level.angular}`);
  }
  const extra = level.extra_lights_scale;
  if (extra !== null && !(extra > 0.0 && extra <= level.scale)) {
    throw new RangeError(
      `extra_lights_scale: expected a fraction in (0, scale = ${level.scale}], got ${extra}`);
  }
  if (level.shadow_step !== null && !(level.shadow_step >= 0.05 && level.shadow_step <= 4.0)) {
    throw new RangeError(`shadow_step: expected 0.05 to 4 px, got ${level.shadow_step}`);
  }
  for (const key of /** @type {const} */ (['ao_directions', 'ao_samples'])) {
    const value = level[key];
    if (value !== null && value < 1) throw new RangeError(`${key}: expected at least 1, got ${value}`);
  }
  return Object.freeze(level);
}

/**
 * `document` with this level's AO and shadow-step settings (itself when they change nothing).
 * @param {Quality} level
 * @param {import('./scene/model.js').Document} document
 * @returns {import('./scene/model.js').Document}
 */
export function applyQuality(level, document) {
  const settings = document.render;
  /** @type {Object<string, any>} */
  const update = {};
  if (level.ao !== null && settings.ao === 'horizon') update.ao = level.ao;
  if (level.ao_directions !== null && level.ao_directions < settings.ao_directions) {
    update.ao_directions = level.ao_directions;
  }
  if (level.shadow_step !== null && level.shadow_step > settings.shadow_step_px) {
    update.shadow_step_px = level.shadow_step;
  }
  if (!Object.keys(update).length) return document;
  return { ...document, render: { ...settings, ...update } };
}

export const FULL = quality();
/** best first; choose() walks down this list */
export const LEVELS = Object.freeze([
  FULL,
  quality({ scale: 0.5, oversample: 1.0, ao_directions: 8, ao_samples: 8, edges: 'blend',
    name: 'half' }),
  quality({ scale: 0.25, oversample: 1.0, ao_directions: 8, ao_samples: 4, shadow_step: 1.0,
    angular: 0.5, edges: 'blend', extra_lights_scale: 0.125, name: 'quarter-horizon-ao' }),
  quality({ scale: 0.25, oversample: 1.0, ao_directions: 4, ao_samples: 4, shadow_step: 1.0,
    angular: 0.5, edges: 'blend', extra_lights_scale: 0.0625, name: 'quarter' }),
]);

/**
 * The level called `name` (one of LEVELS); a RangeError naming the known ones otherwise.
 * @param {string} name
 */
export function level(name) {
  const found = LEVELS.find((candidate) => candidate.name === name);
  if (!found) {
    throw new RangeError(`quality: unknown level ${JSON.stringify(name)}; known: ` +
      LEVELS.map((l) => l.name).join(', '));
  }
  return found;
}

/**
 * The best level whose predicted frame time costsInB[name] · baselineS fits budgetS; the
 * cheapest level when none fits. Levels without a cost are skipped.
 * @param {number} budgetS @param {number} baselineS @param {Object<string, number>} costsInB
 * @param {readonly Quality[]} [levels]
 */
export function choose(budgetS, baselineS, costsInB, levels = LEVELS) {
  if (!(budgetS > 0.0) || !(baselineS > 0.0)) {
    throw new RangeError(`budget_s, baseline_s: expected positive times, got ${budgetS}, ${baselineS}`);
  }
  const known = levels.filter((l) => l.name in costsInB);
  if (!known.length) throw new RangeError('costs_in_b: no cost for any level');
  for (const candidate of known) {
    if (costsInB[candidate.name] * baselineS <= budgetS) return candidate;
  }
  return known.reduce((best, l) => (costsInB[l.name] < costsInB[best.name] ? l : best));
}
