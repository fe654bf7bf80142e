// @ts-check
// The image at rest, past one frame's sampling (mirrors server/render/converge.py, whose
// header explains the phases, their order and when the means are shaded).

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Target} Target
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 */

/** what the mean at rest reaches at least: the dense reference of issue 15 */
export const DENSE_AO_DIRECTIONS = 64;
export const DENSE_SOFT_RAYS = 256;

/** Frames of `perFrame` samples that make at least `dense`: a power of three.
 *  @param {number} perFrame @param {number} dense @returns {number} */
export function framesNeeded(perFrame, dense) {
  let n = 1;
  while (n * perFrame < dense) n *= 3;
  return n;
}

/** The slots (j + ½) / n of one step (n a power of three) grid by grid: the middle, then
 *  what the grid of 3 adds, then that of 9, …
 *  @param {number} n @returns {number[]} */
export function phaseOrder(n) {
  const order = [(n - 1) / 2];
  for (let size = 3; size <= n; size *= 3) {
    const stride = n / size;
    for (let i = 0; i < size; i += 1) {
      const j = ((2 * i + 1) * stride - 1) / 2;
      if (!order.includes(j)) order.push(j);
    }
  }
  return order;
}

/** Whether the mean of the first `frames` phases is that of a whole grid.
 *  @param {number} frames @returns {boolean} */
export function complete(frames) {
  let n = frames;
  while (n % 3 === 0) n /= 3;
  return n === 1;
}

/** @param {Light} light */
function soft(light) {
  return light.kind === 'point' ? light.radius_px > 0 : light.angular_radius_deg > 0;
}

/** How many frames at rest each of AO and soft shadows takes (1: nothing to add). */
export class Schedule {
  /** @param {number} aoFrames @param {number} rayFrames */
  constructor(aoFrames, rayFrames) {
    this.aoFrames = aoFrames;
    this.rayFrames = rayFrames;
  }

  /** @param {Document} document @param {Light[]} lights @returns {Schedule} */
  static of(document, lights) {
    const settings = document.render;
    const ao = settings.ao === 'horizon'
      ? framesNeeded(settings.ao_directions, DENSE_AO_DIRECTIONS) : 1;
    const rays = settings.shadows && settings.soft_shadows && lights.some(soft)
      ? framesNeeded(settings.soft_shadow_rays, DENSE_SOFT_RAYS) : 1;
    return new Schedule(ao, rays);
  }

  /** Frames at rest to the dense image, the ordinary frame (frame 0) included. */
  get frames() {
    return Math.max(this.aoFrames, this.rayFrames);
  }

  /** Frame `step`'s phase of a pass converging over `passFrames` frames (null once done).
   *  @param {number} passFrames @param {number} step @returns {number | null} */
  phase(passFrames, step) {
    if (step >= passFrames) return null;
    return (phaseOrder(passFrames)[step] + 0.5) / passFrames;
  }
}

/** A new target holding `mean` (of `samples` frames) moved to take `sample` in.
 *  @param {Frame} frame @param {Target} mean @param {Target} sample @param {number} samples
 *  @returns {Target} */
export function accumulate(frame, mean, sample, samples) {
  const [width, height] = mean[0][0].size;
  const made = frame.target(width, height);
  frame.draw('accumulate', made[1], [0, 0, width, height], { u_weight: 1 / (samples + 1) },
    { u_mean: mean[0][0], u_sample: sample[0][0] });
  return made;
}

/** The running means of visibility and AO while the light rests: frame 0 is the ordinary
 *  frame's (`vis`, `ao`, not owned here), each advance() adds one. */
export class Rest {
  /** @param {Schedule} schedule @param {Target} vis @param {Target} ao */
  constructor(schedule, vis, ao) {
    this.schedule = schedule;
    this.step = 0;
    /** @type {Object<string, Target>} */
    this.means = { vis, ao };
    /** @type {Set<string>} */
    this._owned = new Set();
  }

  /** Frame step + 1: each pass not yet converged drawn at its next phase by the steps of
   *  `sample(name, phase)` (their value: the target drawn) and taken into its mean; the
   *  generator's value is false once every pass has.
   *  @param {Frame} frame
   *  @param {(name: string, phase: number) => Generator<string, Target, void>} sample
   *  @returns {Generator<string, boolean, void>} */
  * advance(frame, sample) {
    const step = this.step + 1;
    if (step >= this.schedule.frames) return false;
    for (const [name, frames] of /** @type {[string, number][]} */ ([
      ['vis', this.schedule.rayFrames], ['ao', this.schedule.aoFrames]])) {
      const phase = this.schedule.phase(frames, step);
      if (phase === null) continue;
      const drawn = yield* sample(name, phase);
      const mean = accumulate(frame, this.means[name], drawn, step);
      frame.release(...drawn[0], drawn[1]);
      this._drop(frame, name);
      this.means[name] = mean;
      this._owned.add(name);
    }
    this.step = step;
    return true;
  }

  /** Whether the frames so far make whole grids of phases: the means are worth shading. */
  get complete() {
    return complete(this.step + 1);
  }

  /** @param {Frame} frame @param {string} name */
  _drop(frame, name) {
    if (this._owned.has(name)) {
      const [textures, fbo] = this.means[name];
      frame.release(...textures, fbo);
      this._owned.delete(name);
    }
  }

  /** @param {Frame} frame */
  release(frame) {
    for (const name of [...this._owned]) this._drop(frame, name);
  }
}
