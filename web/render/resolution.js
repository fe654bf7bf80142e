// @ts-check
// One resolution of a document set up on a frame, and the light-dependent geometry passes
// drawn there (mirrors server/render/resolution.py, whose header says which resolutions).

import { aoSteps, heightsSteps, preparePass, visibilitySteps } from './passes.js';
import { OVERHEAD } from './scene/lights.js';
import { layerInputs } from './uniforms.js';

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./frame.js').Target} Target
 * @typedef {import('./uniforms.js').LayerInputs} LayerInputs
 * @typedef {import('./quality.js').Quality} Quality
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 * @typedef {Map<string, import('./scene/png.js').Image>} Images
 * @typedef {{method: string, quality: Quality, reduced: boolean, extra?: boolean}} GeometryOptions
 */

/**
 * One resolution of a set-up document: its layers and prepared atlas, and the document (with
 * the quality level's AO settings) its heights, shadows and AO are computed for. Each GL
 * object made for it is added to the `owned` list given.
 */
export class Resolution {
  /** @param {Frame} frame @param {Document} document @param {Images} images
   *  @param {(Texture | Framebuffer)[]} owned */
  constructor(frame, document, images, owned) {
    this.document = document;
    this.width = document.canvas.width;
    this.height = document.canvas.height;
    /** @type {LayerInputs[]} */
    this.layers = document.layers.filter((layer) => layer.visible)
      .map((layer) => layerInputs(layer, images, this.width, this.height));
    this.prepared = frame.target(this.columns * this.width, this.height);
    owned.push(...this.prepared[0], this.prepared[1]);
  }

  /** @param {Frame} frame @param {Object<string, Texture>[]} uploads */
  prepare(frame, uploads) {
    preparePass(frame, this.layers, uploads, this.prepared[1], this.width, this.height);
  }

  get columns() {
    return Math.max(1, this.layers.length);
  }

  /** A target of this canvas's atlas size, `rows` high, its GL objects added to `owned`.
   *  @param {Frame} frame @param {(Texture | Framebuffer)[]} owned @param {number} [rows]
   *  @param {number} [attachments] @param {import('./frame.js').TargetOptions} [options]
   *  @returns {Target} */
  target(frame, owned, rows = 1, attachments = 1, options = {}) {
    const made = frame.target(this.columns * this.width, rows * this.height, attachments,
      options);
    owned.push(...made[0], made[1]);
    return made;
  }

  /** Heights, visibility and AO of this canvas under `lamps`, into `out` (targets added to
   *  `owned`), a slice each, each timed by `lap` (its name). `method`: walk or scan;
   *  the march and the AO read the heights filtered; `reduced`: a reduced canvas's (the AO
   *  takes each receiver's slopes from its gradient). `extra`: the
   *  canvas of the lights past the first: no AO (the first light's serves), and slices named
   *  "extra heights" and "extra visibility".
   *  @param {Frame} frame @param {Object<string, Texture>[]} uploads @param {Light[]} lamps
   *  @param {(name: string) => void} lap @param {(Texture | Framebuffer)[]} owned
   *  @param {Object<string, Target>} out @param {GeometryOptions} options
   *  @returns {Generator<string, void, void>} */
  * geometryPasses(frame, uploads, lamps, lap, owned, out, options) {
    const { method, quality, reduced, extra = false } = options;
    const document = this.document;
    const rayLights = lamps.length ? lamps : [OVERHEAD];
    const { width, height } = this;
    const prefix = extra ? 'extra ' : '';
    out.heights = this.target(frame, owned, rayLights.length);
    out.vis = this.target(frame, owned);
    if (!extra) out.ao = this.target(frame, owned);
    // a step a layer's scan, receiver's march and receiver's AO (passes.js *Steps): a page
    // that waits for the GPU between steps then waits for one draw's worth at a time
    yield* heightsSteps(frame, document, this.layers, uploads, rayLights, out.heights[1], width,
      height, { method, oversample: quality.oversample, edges: quality.edges,
        angular: quality.angular });
    lap(`${prefix}heights`);
    yield `${prefix}heights`;
    const heights = out.heights[0][0];
    yield* visibilitySteps(frame, document, this.layers, lamps, heights, out.vis[1], width,
      height, { method, oversample: quality.oversample, angular: quality.angular,
        filtered: true });
    lap(`${prefix}visibility`);
    yield `${prefix}visibility`;
    if (extra) return;
    yield* aoSteps(frame, document, this.layers, heights, this.prepared[0][0], out.ao[1], width,
      height, quality.ao_samples, 0.5, true, reduced);
    lap('ao');
    yield 'ao';
  }

  /** The visibility (`name` vis) or AO of this canvas under `lamps` at `phase` (converge.js),
   *  from its `heights`, in a new target the caller owns (the generator's value), a step a
   *  receiver (passes.js *Steps; given up, the target is handed back).
   *  @param {Frame} frame @param {string} name @param {number} phase @param {Light[]} lamps
   *  @param {Texture} heights @param {{method: string, quality: Quality}} options
   *  @returns {Generator<string, Target, void>} */
  * restSampleSteps(frame, name, phase, lamps, heights, options) {
    const { method, quality } = options;
    const made = frame.target(this.columns * this.width, this.height);
    let drawn = false;
    try {
      if (name === 'vis') {
        yield* visibilitySteps(frame, this.document, this.layers, lamps, heights, made[1],
          this.width, this.height, { method, oversample: quality.oversample,
            angular: quality.angular, rayPhase: phase, filtered: true });
      } else {
        yield* aoSteps(frame, this.document, this.layers, heights, this.prepared[0][0], made[1],
          this.width, this.height, quality.ao_samples, phase, true);
      }
      drawn = true;
      return made;
    } finally {
      if (!drawn) frame.release(...made[0], made[1]);
    }
  }
}
