// @ts-check
// One document on the page's shared renderer at one working size: a Relighter per quality
// level (made when first needed), frames drawn into a viewer's 2D canvas, the refinement of
// a resting light as slices, and the in-page calibration of what each level costs
// (calibrate.py calibrate, spread over idle animation frames).

import { median } from '../render/calibrate.js';
import { FULL, LEVELS, choose, level } from '../render/quality.js';
import { Relighter } from '../render/relight.js';
import { resized, scaleLights } from '../render/scene/resize.js';

/**
 * @typedef {import('../render/scene/model.js').Document} Document
 * @typedef {import('../render/scene/model.js').Light} Light
 * @typedef {import('../render/quality.js').Quality} Quality
 * @typedef {Map<string, import('../render/scene/png.js').Image>} Images
 * @typedef {{shadows: boolean, ao: boolean, specular: boolean, reflection: boolean,
 *   refraction: boolean}} Effects
 * @typedef {{level: string, ms: number, jsMs: number, showMs: number, rest?: number}} Drawn
 *   frame time, the relight's own time on the main thread (its waits for the GPU left out),
 *   and the copy into the viewer's canvas; `rest`: the frames at rest the image has taken in
 *   (converge(); 0 or missing: none)
 */

/** The frame budget while the light moves (s). */
export const BUDGET_S = 1 / 30;
const REALTIME = LEVELS.filter((l) => l !== FULL);

/**
 * The document with the effect toggles applied to its render settings.
 * @param {Document} document @param {Effects} effects @returns {Document}
 */
export function withEffects(document, effects) {
  const render = document.render;
  return {
    ...document,
    render: {
      ...render,
      shadows: render.shadows && effects.shadows,
      ao: effects.ao ? (render.ao === 'off' ? 'horizon' : render.ao) : 'off',
      specular: render.specular && effects.specular,
      reflection: render.reflection && effects.reflection,
      refraction: render.refraction && effects.refraction,
    },
  };
}

/** The effect toggles a document starts with. @param {Document} document @returns {Effects} */
export function effectsOf(document) {
  const r = document.render;
  return { shadows: r.shadows, ao: r.ao !== 'off', specular: r.specular,
    reflection: r.reflection, refraction: r.refraction };
}

export class Session {
  /**
   * @param {import('./renderer.js').SharedRenderer} renderer
   * @param {Document} document @param {Images} images
   * @param {[number, number]} size the working size (the canvas's pixels)
   * @param {Effects} effects
   */
  constructor(renderer, document, images, size, effects) {
    this.renderer = renderer;
    this.frame = /** @type {import('../render/frame.js').Frame} */ (renderer.frame);
    this.images = images;
    this.size = size;
    // the same scene at the working size, as render.png?width= scales it (scene/resize)
    const { document: scaled } = resized(withEffects(document, effects), images, null, size);
    this.document = scaled;
    this.k = size[0] / document.canvas.width;
    /** @type {Map<string, Relighter>} */
    this.relighters = new Map();
    /** @type {{baseline: number, costs: Object<string, number>} | null} */
    this.calibration = null;
  }

  /** The Relighter of a level (set up on first use). @param {string} name */
  relighter(name) {
    let made = this.relighters.get(name);
    if (!made) {
      made = new Relighter(this.frame, this.document, this.images, { quality: level(name) });
      this.relighters.set(name, made);
    }
    return made;
  }

  /** Lights of the document's canvas → the working canvas. @param {Light[]} lights */
  scaled(lights) {
    return scaleLights(lights, this.k);
  }

  /**
   * The real-time level for frames while the light moves: the best whose calibrated cost
   * fits the budget (quality.choose); the cheapest until calibrated.
   */
  movingLevel() {
    if (!this.calibration) return REALTIME[REALTIME.length - 1].name;
    const { baseline, costs } = this.calibration;
    return choose(BUDGET_S, baseline, costs, REALTIME).name;
  }

  /**
   * Draw one frame of `name` under `lights` into `target` at once: its passes issued with
   * no wait between them, the last one straight onto the shared canvas where it can be
   * (Relighter.relightSteps `screen`: no copy), and one wait for the GPU at the end.
   * @param {string} name @param {Light[]} lights
   * @param {ImageBitmapRenderingContext | CanvasRenderingContext2D} target
   * @returns {Drawn}
   */
  draw(name, lights, target) {
    const relighter = this.relighter(name);
    const [width, height] = this.size;
    const waited = this.frame.waitedMs;
    const start = performance.now();
    this._relight(relighter, lights, this.frame.screen(width, height));
    const relit = performance.now();
    this.renderer.show(relighter.onScreen ? null : relighter.presented(), width, height, target);
    const ms = performance.now() - start;
    return { level: name, ms, jsMs: relit - start - (this.frame.waitedMs - waited),
      showMs: performance.now() - relit };
  }

  /**
   * One frame of `relighter` as draw() issues it, waited for (the time a moving light's
   * frame costs: what calibrate() measures).
   * @param {Relighter} relighter @param {Light[]} lights
   * @param {import('../render/frame.js').Framebuffer | null} screen
   */
  _relight(relighter, lights, screen) {
    relighter.relight(this.scaled(lights), { timed: false, screen });
    this.frame.finish();
  }

  /**
   * A kept frame of level `name` under `lights` (read() and presented() have it): drawn
   * again when the last one went straight to the canvas.
   * @param {string} name @param {Light[]} lights @returns {Relighter}
   */
  kept(name, lights) {
    const relighter = this.relighter(name);
    if (relighter.onScreen) this._relight(relighter, lights, null);
    return relighter;
  }

  /**
   * A frame of each level better than `from`, up to full, as slices; each level is shown as
   * it completes (its Drawn is the generator's value at that step). A slice's passes are
   * issued without waiting, and the generator yields until a fence says the GPU is done with
   * them: the page stays responsive while a software rasteriser works for seconds.
   * @param {string} from @param {Light[]} lights
   * @param {ImageBitmapRenderingContext | CanvasRenderingContext2D} target
   * @param {boolean} fixed only `from` itself (a fixed quality)
   * @returns {Generator<Drawn | null, void, void>}
   */
  * refine(from, lights, target, fixed = false) {
    const order = [...LEVELS].reverse().map((l) => l.name);
    const names = fixed ? [from] : order.slice(order.indexOf(from) + 1);
    for (const name of names) {
      const relighter = this.relighter(name);
      let js = 0; // issuing the passes (nothing in them waits for the GPU: timed is off)
      const steps = relighter.relightSteps(this.scaled(lights), { timed: false });
      const begun = performance.now();
      try {
        for (;;) {
          const start = performance.now();
          const step = steps.next();
          js += performance.now() - start;
          if (step.done) break;
          const done = this.renderer.fence();
          while (!done()) yield null;
        }
      } finally {
        steps.return(); // given up (a moved light): its passes hand back what they hold
      }
      const ms = performance.now() - begun; // issue to done, across animation frames
      const shown = performance.now();
      this.renderer.show(relighter.presented(), this.size[0], this.size[1], target);
      const showMs = performance.now() - shown;
      yield { level: name, ms: ms + showMs, jsMs: js, showMs };
    }
  }

  /**
   * The full level's frames at rest (Relighter.converge: more AO directions and soft-shadow
   * rays) as slices, a receiver's march or AO each (Relighter.convergeSteps): issued without
   * waiting, then yields until a fence says the GPU is done; each image a whole grid of
   * phases completes is shown (its Drawn, with `rest`, is the generator's value). The full
   * level's last frame must be of the lights shown (refine() drew it).
   * @param {ImageBitmapRenderingContext | CanvasRenderingContext2D} target
   * @returns {Generator<Drawn | null, void, void>}
   */
  * converge(target) {
    const relighter = this.relighter('full');
    let begun = performance.now();
    for (let rest = 1; ; rest += 1) {
      const steps = relighter.convergeSteps();
      let js = 0;
      let more = false;
      try {
        for (;;) {
          const start = performance.now();
          const step = steps.next();
          js += performance.now() - start;
          const done = this.renderer.fence();
          while (!done()) yield null;
          if (step.done) {
            more = step.value;
            break;
          }
        }
      } finally {
        steps.return(false); // given up (a moved light): its passes hand back what they hold
      }
      if (!more) return;
      if (!relighter.restComplete) continue;
      const shown = performance.now();
      this.renderer.show(relighter.presented(), this.size[0], this.size[1], target);
      const showMs = performance.now() - shown;
      yield { level: 'full', ms: performance.now() - begun, jsMs: js, showMs, rest };
      begun = performance.now();
    }
  }

  /**
   * calibrate.py calibrate in slices: the baseline pass B, then per real-time level one
   * warm-up frame and three timed frames (one per slice); the result is kept.
   * @param {Light[]} lights @returns {Generator<void, void, void>}
   */
  * calibrate(lights) {
    const baseline = this.frame.baselineS(this.size[0], this.size[1]);
    yield;
    /** @type {Object<string, number>} */
    const costs = {};
    for (const candidate of REALTIME) {
      const relighter = this.relighter(candidate.name);
      this._relight(relighter, lights, null);
      yield;
      const times = [];
      for (let k = 0; k < 3; k += 1) {
        const start = performance.now();
        this._relight(relighter, lights, null);
        times.push((performance.now() - start) / 1000);
        yield;
      }
      costs[candidate.name] = median(times) / baseline;
    }
    this.calibration = { baseline, costs };
  }

  /** Release every relighter's GL objects (not after a context loss: they are gone). */
  close() {
    if (!this.renderer.lost) this.relighters.forEach((relighter) => relighter.close());
    this.relighters.clear();
  }
}
