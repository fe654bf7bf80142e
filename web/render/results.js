// @ts-check
// What a frame of a Relighter gives back besides its image: the wall times of its passes
// (Clock) and its intermediate passes read back from their atlases (mirrors
// server/render/results.py; the image itself is Relighter.read's).

import { atlasBlock } from './passes.js';

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Target} Target
 * @typedef {import('./frame.js').Texels} Texels
 * @typedef {import('./resolution.js').Resolution} Resolution
 * @typedef {{prepared: Texels[], heights: Texels[][], visibility: Texels[], ao: Texels[],
 *   paint: Texels[][] | null}} FramePasses per layer (heights: per light, then layer)
 */

/** Wall time of each pass (the queue is drained first, so a lap is the pass's; with
 *  `timed` false nothing waits, and a lap is only the time to issue the pass). */
export class Clock {
  /** @param {Frame} frame @param {boolean} [timed] */
  constructor(frame, timed = true) {
    this.frame = frame;
    this.timed = timed;
    /** @type {Object<string, number>} seconds */
    this.laps = {};
    this.last = performance.now();
  }

  /** @param {string} name */
  lap(name) {
    if (this.timed) this.frame.finish();
    const now = performance.now();
    this.laps[name] = (now - this.last) / 1000;
    this.last = now;
  }
}

/** The passes of a frame drawn at `canvas`'s size, read back from its `atlases` (prepared,
 *  heights with `lightRows` rows, vis, ao and, where the frame has one, paint).
 *  @param {Frame} frame @param {Object<string, Target>} atlases @param {Resolution} canvas
 *  @param {number} lightRows @returns {FramePasses} */
export function readPasses(frame, atlases, canvas, lightRows) {
  const { columns, width, height } = canvas;
  /** @param {string} name @param {number} [rows] @param {number} [attachment] */
  const split = (name, rows = 1, attachment = 0) => {
    const [textures, fbo] = atlases[name];
    // vis and AO may share a framebuffer with the heights (the upsample's outputs)
    const which = attachment === 0 && fbo.colorAttachments.length > 1
      ? fbo.colorAttachments.indexOf(textures[0]) : attachment;
    const data = frame.readTarget(fbo, which);
    return Array.from({ length: rows }, (_, row) => Array.from({ length: columns },
      (__, column) => atlasBlock(data, column, row, width, height)));
  };
  return {
    prepared: split('prepared')[0],
    heights: split('heights', lightRows),
    visibility: split('vis')[0],
    ao: split('ao')[0],
    paint: 'paint' in atlases ? [0, 1, 2].map((k) => split('paint', 1, k)[0]) : null,
  };
}
