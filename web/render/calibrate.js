// @ts-check
// What each quality level costs on a device, measured on a Relighter in units of the baseline
// pass B, for quality.js choose() (mirrors server/render/calibrate.py; the viewer's page
// takes the same measurements in slices, web/viewer/session.js).

import { Relighter } from './relight.js';

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./quality.js').Quality} Quality
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 * @typedef {Map<string, import('./scene/png.js').Image>} Images
 */

/**
 * Measure on `frame`'s device what each quality level costs for `document`: the baseline
 * pass B (s) and each level's relight frame time in units of B (the median of `frames`
 * frames after one warm-up), for quality.js choose().
 * @param {Frame} frame @param {Document} document @param {Images} images
 * @param {readonly Quality[]} levels @param {Light[] | null} [lights] @param {number} [frames]
 * @returns {[number, Object<string, number>]}
 */
export function calibrate(frame, document, images, levels, lights = null, frames = 3) {
  if (frames < 1) throw new RangeError(`frames: expected at least 1, got ${frames}`);
  const baseline = frame.baselineS(document.canvas.width, document.canvas.height);
  /** @type {Object<string, number>} */
  const costs = {};
  for (const level of levels) {
    const relighter = new Relighter(frame, document, images, { heights: 'scan', quality: level });
    try {
      relighter.relight(lights);
      const times = [];
      for (let k = 0; k < frames; k += 1) {
        const start = performance.now();
        relighter.relight(lights); // ends with a finish (Clock.lap)
        times.push((performance.now() - start) / 1000);
      }
      costs[level.name] = median(times) / baseline;
    } finally {
      relighter.close();
    }
  }
  return [baseline, costs];
}

/** @param {number[]} values */
export function median(values) {
  const sorted = [...values].sort((a, b) => a - b);
  const mid = Math.floor(sorted.length / 2);
  return sorted.length % 2 ? sorted[mid] : (sorted[mid - 1] + sorted[mid]) / 2;
}
