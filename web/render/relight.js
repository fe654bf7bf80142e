// @ts-check
// A document set up once on a frame and relit many times (mirrors server/render/relight.py,
// whose header explains what is done once and what every frame, and which modules hold the
// rest: resolution.js, reduced.js, results.js, calibrate.js).

import { Resolution } from './resolution.js';
import { Rest, Schedule } from './converge.js';
import { checkLimits } from './limits.js';
import { drained } from './passes.js';
import { FULL, applyQuality } from './quality.js';
import { merged, upsample } from './reduced.js';
import { Clock, readPasses } from './results.js';
import { backgroundPlane, environmentPyramid, unpremultiply } from './scene/compose.js';
import { OVERHEAD } from './scene/lights.js';
import { resized, scaleLights } from './scene/resize.js';
import {
  Painter, composePass, layerOrder, paintPass, surfacePass, transmits,
} from './shade_passes.js';

export const HEIGHTS_METHODS = ['walk', 'scan'];

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./frame.js').Target} Target
 * @typedef {import('./quality.js').Quality} Quality
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 * @typedef {import('./results.js').FramePasses} FramePasses
 * @typedef {import('./reduced.js').Reduced} Reduced
 * @typedef {Map<string, import('./scene/png.js').Image>} Images
 */

/**
 * `document` set up on `frame` for frames under changing lights.
 * heights: `walk` or `scan`; quality: the resolution of heights, shadows and AO.
 */
export class Relighter {
  /**
   * @param {Frame} frame @param {Document} document @param {Images} images
   * @param {{heights?: string, quality?: Quality}} [options]
   */
  constructor(frame, document, images, options = {}) {
    const { heights = 'scan', quality = FULL } = options;
    if (!HEIGHTS_METHODS.includes(heights)) {
      throw new RangeError(`heights: expected 'walk' or 'scan', got ${JSON.stringify(heights)}`);
    }
    checkLimits(document, document.lights, frame.maxTexture);
    this.frame = frame;
    this.document = document;
    this.method = heights;
    this.quality = quality;
    /** @type {(Texture | Framebuffer)[]} */
    this._setup = [];
    /** @type {(Texture | Framebuffer)[]} */
    this._last = [];
    /** @type {(Texture | Framebuffer)[]} the last shading's targets */
    this._shaded = [];
    /** @type {Rest | null} */
    this._rest = null;
    /** @type {Object<string, Target>} */
    this._atlases = {};
    /** @type {Light[]} */
    this._lights = [];
    this._fullPasses = true;
    /** whether the last frame went straight to the canvas (relightSteps `screen`) */
    this.onScreen = false;
    /** @type {Object<string, number>} the last frame's pass times (s) */
    this._laps = {};
    try {
      this._setUp(images);
    } catch (error) {
      this.close();
      throw error;
    }
  }

  /** @param {Images} images */
  _setUp(images) {
    const { frame, document } = this;
    const geometryDoc = applyQuality(this.quality, document); // paint keeps the document's own
    this.full = new Resolution(frame, geometryDoc, images, this._setup);
    this.uploads = this.full.layers.map((inputs) => Object.fromEntries(
      Object.entries(inputs.images).map(([kind, texels]) => [kind, frame.upload(texels)])));
    this._setup.push(...this.uploads.flatMap((u) => Object.values(u)));
    this.full.prepare(frame, this.uploads);
    const full = this.full;
    this.surface = this._surface(4, false);
    // nothing transmits and the order is the list's: each layer is painted straight onto the
    // composite with "over" blending (no paint atlas, no compositing steps)
    const listed = layerOrder(document, full.layers) === 'list';
    this.over = !transmits(full.layers) && listed;
    // at a reduced level, paint reads the merged small atlas wherever compositing needs no
    // canvas-size heights (list order): no upsample
    this.mergedPaint = listed;
    // the real-time paint's surface in one texel per pixel (surface_packed), for the layers
    // painted straight onto the composite (list order, letting nothing through)
    this.packed = this.mergedPaint && this.quality.scale < 1.0 ? this._surface(1, true) : null;
    this.small = this._scaled(geometryDoc, images, this.quality.scale);
    this.k = this.small.width / full.width;
    // the lights past the first on a smaller canvas, where paint reads the merged atlases
    const extra = this.quality.extra_lights_scale;
    /** @type {Resolution | null} */
    this.extra = null;
    if (this.small !== full && this.mergedPaint && extra !== null && extra < this.quality.scale) {
      this.extra = this._scaled(geometryDoc, images, extra);
    }
    this.kExtra = this.extra === null ? this.k : this.extra.width / full.width;
    const pyramid = environmentPyramid(document, images);
    const [env, levels] = frame.mipAtlasOf(pyramid);
    this._setup.push(env);
    /** @type {[Texture, number, [number, number]]} */
    this.env = [env, levels, [pyramid[0].cols, pyramid[0].rows]];
    const plane = backgroundPlane(document, images);
    const data = Float32Array.from(plane.data);
    this.background = frame.upload({ rows: plane.rows, cols: plane.cols, data });
    this._setup.push(this.background);
    this.plainBackground = document.background.image === null
      ? [plane.data[0], plane.data[1], plane.data[2], plane.data[3]] : null;
  }

  /** The canvas of `geometryDoc` scaled by `scale`, prepared (the full one at 1).
   *  @param {Document} geometryDoc @param {Images} images @param {number} scale
   *  @returns {Resolution} */
  _scaled(geometryDoc, images, scale) {
    const full = /** @type {Resolution} */ (this.full);
    if (scale >= 1.0) return full;
    const size = /** @type {[number, number]} */ ([
      Math.max(1, Math.round(full.width * scale)),
      Math.max(1, Math.round(full.height * scale)),
    ]);
    const { document: scaledDoc } = resized(geometryDoc, images, null, size);
    const canvas = new Resolution(this.frame, scaledDoc, images, this._setup);
    canvas.prepare(this.frame, /** @type {Object<string, Texture>[]} */ (this.uploads));
    return canvas;
  }

  /** The set-up's surface atlas (surface.frag; packed: surface_packed).
   *  @param {number} attachments @param {boolean} packed @returns {Target} */
  _surface(attachments, packed) {
    const full = /** @type {Resolution} */ (this.full);
    const made = this.frame.target(full.columns * full.width, full.height, attachments);
    this._setup.push(...made[0], made[1]);
    surfacePass(this.frame, this.document, full.layers, /** @type {any} */ (this.uploads),
      full.prepared[0][0], made[1], full.width, full.height, packed);
    return made;
  }

  /** Release every GL object of the document (the relighter is unusable after). */
  close() {
    this._releaseFrame();
    this.frame.release(...this._setup);
    this._setup = [];
  }

  _releaseFrame() {
    if (this._rest !== null) {
      this._rest.release(this.frame);
      this._rest = null;
    }
    this.frame.release(...this._last, ...this._shaded);
    this._last = [];
    this._shaded = [];
  }

  /**
   * Draw one frame under `lights` (the document's by default) and keep it for read() (and,
   * with fullPasses, passes()); the passes' wall times (s). The options are relightSteps'.
   * @param {Light[] | null} [lights]
   * @param {{fullPasses?: boolean, timed?: boolean, screen?: Framebuffer | null}} [options]
   */
  relight(lights = null, options = {}) {
    const steps = this.relightSteps(lights, options);
    for (let step = steps.next(); !step.done; step = steps.next()) { /* all at once */ }
    return this._laps;
  }

  /**
   * relight() as slices (heights, visibility, AO, upsample, shading): each `next()` issues
   * one and waits for it (Clock.lap), so that a page can spread a frame over animation
   * frames and drop the rest when the light moves again. Not in relight.py: the server
   * draws each frame in one go.
   * `timed: false` leaves out the waits (a page then learns when a slice is done from a
   * fence instead of blocking on it). With `screen` (the canvas's framebuffer, of the
   * document's size), a frame whose last step is one draw (present, or the one layer of the
   * over path) draws it there instead of into a kept texture: a viewer then shows it with no
   * copy, and read() and presented() have nothing until a frame without `screen`.
   * @param {Light[] | null} [lights]
   * @param {{fullPasses?: boolean, timed?: boolean, screen?: Framebuffer | null}} [options]
   * @returns {Generator<string, void, void>} the name of each slice issued
   */
  * relightSteps(lights = null, options = {}) {
    const { fullPasses = false, timed = true, screen = null } = options;
    const lamps = [...(lights === null ? this.document.lights : lights)];
    checkLimits(this.document, lamps, this.frame.maxTexture);
    this._releaseFrame();
    this._atlases = {};
    this._lights = lamps;
    const clock = new Clock(this.frame, timed);
    const rayLights = lamps.length ? lamps : [OVERHEAD];
    const small = /** @type {Resolution} */ (this.small);
    // the lights past the first on the extra canvas (paint reads the merged atlases)
    const split = this.extra !== null && lamps.length > 1 && !fullPasses;
    const first = split ? lamps.slice(0, 1) : lamps;
    const scaled = scaleLights(first, /** @type {number} */ (this.k));
    /** @type {Object<string, Target>} */
    let geometry = {};
    yield* this._geometry(small, scaled, clock, geometry);
    /** @type {Object<string, Texture> | null} */
    let extraTextures = null;
    if (split) {
      /** @type {Object<string, Target>} */
      const more = {};
      const extraLights = scaleLights(lamps.slice(1), /** @type {number} */ (this.kExtra));
      yield* this._geometry(/** @type {Resolution} */ (this.extra), extraLights, clock, more, true);
      extraTextures = Object.fromEntries(
        Object.entries(more).map(([name, target]) => [name, target[0][0]]));
    }
    /** @type {Object<string, Texture> | null} */
    let smallTextures = null;
    if (this.small !== this.full) {
      if (fullPasses || !this.mergedPaint) {
        geometry = upsample(this.frame, /** @type {Resolution} */ (this.full), small,
          /** @type {number} */ (this.k), geometry, rayLights.length, this._last);
        clock.lap('upsample');
        yield 'upsample';
      } else {
        smallTextures = Object.fromEntries(
          Object.entries(geometry).map(([name, target]) => [name, target[0][0]]));
      }
    }
    this._fullPasses = smallTextures === null;
    this._atlases = { prepared: /** @type {Resolution} */ (this.full).prepared, ...geometry };
    // at a reduced level the full one replaces AO and shadows at rest: nothing to add
    const schedule = this.small === this.full ? Schedule.of(small.document, lamps)
      : new Schedule(1, 1);
    this._rest = new Rest(schedule, geometry.vis, geometry.ao);
    this.onScreen = this._shade(lamps, smallTextures, screen, extraTextures);
    clock.lap('shading+composite');
    this._laps = clock.laps;
    yield 'shading+composite';
  }

  /**
   * One more frame at rest under the last frame's lights (converge.js): AO and soft shadows
   * at their next phase, into their running means, and the frame shaded again with them
   * into a kept texture (presented()) where the frames so far make whole grids of phases
   * (restComplete); false, drawing nothing, once the image is the dense one, or at a reduced
   * level (the viewer shows the full one at rest). Not timed: the page learns when it is
   * done from a fence.
   * @returns {boolean}
   */
  converge() {
    return drained(this.convergeSteps());
  }

  /**
   * converge() a step a receiver's march or AO (passes.js *Steps), so that a page can wait
   * for the GPU between them (Session.converge); the generator's value is converge()'s.
   * @returns {Generator<string, boolean, void>}
   */
  * convergeSteps() {
    if (this._rest === null) {
      throw new Error('converge: no frame has been drawn yet (call relight first)');
    }
    if (!(yield* this._rest.advance(this.frame, (name, phase) => this._restSample(name, phase)))) {
      return false;
    }
    if (this._rest.complete) {
      Object.assign(this._atlases, this._rest.means);
      this.onScreen = this._shade(this._lights, null, null);
    }
    return true;
  }

  /** Whether the last converge() shaded a new image. */
  get restComplete() {
    return this._rest !== null && this._rest.complete;
  }

  /** Frames to the dense image at rest (1: the last frame is), see converge(). */
  get restFrames() {
    return this._rest === null ? 1 : this._rest.schedule.frames;
  }

  /** The visibility or AO of the last frame's lights at `phase` (converge.js), a step a
   *  receiver. @param {string} name @param {number} phase
   *  @returns {Generator<string, Target, void>} */
  _restSample(name, phase) {
    const heights = this._atlases.heights[0][0];
    return /** @type {Resolution} */ (this.full).restSampleSteps(this.frame, name, phase,
      this._lights, heights, { method: this.method, quality: this.quality });
  }

  /** Resolution.geometryPasses of `canvas` under `lamps`, into `out` (`extra`: the canvas of the
   *  lights past the first), its targets kept for the frame.
   *  @param {Resolution} canvas @param {Light[]} lamps @param {Clock} clock
   *  @param {Object<string, Target>} out @param {boolean} [extra]
   *  @returns {Generator<string, void, void>} */
  * _geometry(canvas, lamps, clock, out, extra = false) {
    const uploads = /** @type {Object<string, Texture>[]} */ (this.uploads);
    yield* canvas.geometryPasses(this.frame, uploads, lamps, (name) => clock.lap(name), this._last,
      out, { method: this.method, quality: this.quality, reduced: canvas !== this.full, extra });
  }

  /** The merged atlases of a frame whose paint reads them, and their uniforms (reduced.js:
   *  `extra`, the extra lights' passes where they are apart).
   *  @param {Light[]} lamps @param {Object<string, Texture>} small
   *  @param {Object<string, Texture> | null} extra
   *  @returns {[Object<string, Texture>, Object<string, any>]} */
  _merged(lamps, small, extra) {
    /** @type {Reduced} */
    const first = [/** @type {Resolution} */ (this.small), /** @type {number} */ (this.k), small];
    /** @type {Reduced | null} */
    const apart = extra === null ? null
      : [/** @type {Resolution} */ (this.extra), /** @type {number} */ (this.kExtra), extra];
    return merged(this.frame, Math.max(1, lamps.length), first, apart, this._last);
  }

  /**
   * Paint's samplers (the frame's atlases, the surface, and where paint reads the reduced
   * passes itself, the merged atlases and the packed surface) and the reduced levels'
   * uniforms (relight.py _shading_inputs).
   * @param {Light[]} lamps @param {Object<string, Texture>} atlases
   * @param {Object<string, Texture> | null} small @param {Object<string, Texture> | null} extra
   * @returns {[Object<string, Texture>, Object<string, any>]}
   */
  _shadingInputs(lamps, atlases, small, extra) {
    const low = /** @type {Resolution} */ (this.small);
    const [dark, light, normal, specular] = /** @type {Target} */ (this.surface)[0];
    /** @type {Object<string, any>} */
    const reduced = { u_small_size: [low.width, low.height], u_k: this.k };
    /** @type {Object<string, Texture>} */
    let samplers = {};
    if (small !== null) {
      const [mergedAtlases, uniforms] = this._merged(lamps, small, extra);
      samplers = { ...mergedAtlases };
      Object.assign(reduced, uniforms);
      if (this.packed) samplers.u_surface_packed = this.packed[0][0];
    }
    Object.assign(samplers, {
      u_prepared: atlases.prepared,
      u_heights: atlases.heights,
      u_vis: atlases.vis,
      u_ao: atlases.ao,
      u_surface_dark: dark,
      u_surface_light: light,
      u_surface_normal: normal,
      u_surface_specular: specular,
    });
    return [samplers, reduced];
  }

  /** Shade and composite; whether the frame went to `screen` (relightSteps).
   * @param {Light[]} lamps @param {Object<string, Texture> | null} small
   * @param {Framebuffer | null} screen
   * @param {Object<string, Texture> | null} [extra] the extra lights' passes (relightSteps)
   * @returns {boolean} */
  _shade(lamps, small, screen, extra = null) {
    const frame = this.frame;
    const full = /** @type {Resolution} */ (this.full);
    const { width, height } = full;
    /** @type {Object<string, Texture>} */
    const atlases = Object.fromEntries(
      Object.entries(this._atlases).map(([name, target]) => [name, target[0][0]]));
    const merged = small !== null;
    const [shading, reduced] = this._shadingInputs(lamps, atlases, small, extra);
    // the over path's bottom layer, and present, write every pixel; blending more layers
    // stays on a float target (the canvas's 8 bits would round each one)
    const direct = screen !== null && !(this.over && full.layers.length > 1);
    frame.release(...this._shaded);
    this._shaded = [];
    /** @type {Framebuffer} */
    let last;
    if (direct) {
      last = /** @type {Framebuffer} */ (screen);
    } else {
      const out = frame.target(width, height, 1, { cleared: false });
      this._shaded.push(...out[0], out[1]);
      this._atlases.presented = out;
      last = out[1];
    }
    /** @type {import('./frame.js').Rect} */
    const rect = [0, 0, width, height];
    const background = /** @type {Texture} */ (this.background);
    const env = /** @type {[Texture, number, [number, number]]} */ (this.env);
    if (this.over && !full.layers.length) {
      frame.draw('present', last, rect, {}, { u_source: background });
      return direct;
    }
    const painter = new Painter(frame, this.document, full.layers, lamps, shading, env, width,
      height, { background, extra: reduced, merged, plainBackground: this.plainBackground });
    if (this.over) {
      // each layer painted over the background in the rows the present pass would give
      paintPass(painter, last, true);
      return direct;
    }
    // in list order the layers that let nothing through are painted onto the compositing
    // buffer by composePass, not here. Compositing reads a layer's paint only where the layer
    // covers, which its paint writes whole, so the atlas is cleared (about a baseline pass a
    // column and output) only in frames whose passes may be read back
    const paint = frame.target(full.columns * width, height, 3, { cleared: this._fullPasses });
    this._shaded.push(...paint[0], paint[1]);
    this._atlases.paint = paint;
    paintPass(painter, paint[1]);
    const composed = {
      u_prepared: atlases.prepared,
      u_heights: atlases.heights,
      u_paint_color: paint[0][0],
      u_paint_reflect: paint[0][1],
      u_paint_refract: paint[0][2],
    };
    const [final, made] = composePass(frame, this.document, full.layers, background, composed,
      width, height, painter);
    this._shaded.push(...made);
    frame.draw('present', last, rect, {}, { u_source: final });
    return direct;
  }

  /** The kept target of the last frame (`what` names the caller in the error).
   *  @param {string} what @returns {Target} */
  _kept(what) {
    const target = this._atlases.presented;
    if (target) return target;
    if (this.onScreen) {
      throw new Error(`${what}: the last frame went straight to the canvas ` +
        '(relight without `screen` to keep one)');
    }
    throw new Error(`${what}: no frame has been drawn yet (call relight first)`);
  }

  /** The texture of the last frame as `present` laid it out (for Frame.show). */
  presented() {
    return this._kept('presented')[0][0];
  }

  /** The last frame: straight RGBA floats (float64, as relight.py's read), row 0 = top. */
  read() {
    return unpremultiply(this.frame.readPresented(this._kept('read')[1]));
  }

  /** The last frame's intermediate passes, read back. @returns {FramePasses} */
  passes() {
    if (!this._atlases.heights) {
      throw new Error('passes: no frame has been drawn yet (call relight first)');
    }
    if (!this._fullPasses) {
      throw new Error("passes: this frame's heights, visibility and AO are at the reduced size " +
        '(call relight with fullPasses)');
    }
    const rows = (this._lights.length ? this._lights : [OVERHEAD]).length;
    return readPasses(this.frame, this._atlases, /** @type {Resolution} */ (this.full), rows);
  }
}

/**
 * Render `document` on `frame`: one set-up and one frame of a Relighter (relight.py render),
 * and `rest` frames at rest after it (converge()).
 * @param {Frame} frame @param {Document} document @param {Images} images
 * @param {Light[] | null} [lights]
 * @param {{heights?: string, quality?: Quality, rest?: number}} [options]
 */
export function render(frame, document, images, lights = null, options = {}) {
  const relighter = new Relighter(frame, document, images, options);
  try {
    relighter.relight(lights);
    for (let i = 0; i < (options.rest ?? 0); i += 1) {
      if (!relighter.converge()) break;
    }
    return relighter.read();
  } finally {
    relighter.close();
  }
}
