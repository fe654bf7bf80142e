// @ts-check
// <mock3d-viewer>: a mock-3D document that relights as the pointer moves, in the manner of
// model-viewer's element (attributes, camelCase properties, load/progress/error events, a
// poster until the first frame, lazy loading). Every viewer of a page draws on one shared
// WebGL2 context (renderer.js); session.js holds the document at the canvas's size.
//
// Frames: while the light moves, the real-time level that fits the frame budget (calibrated
// in the page); when it rests, refinement up to the full level, one slice per animation
// frame, dropped at the next move, then (once calibrated) the frames at rest that add AO
// directions and soft-shadow rays up to the dense image (Session.converge). Nothing is drawn
// when nothing changes.

import { encode } from 'fast-png';

import { checkDocument } from '../render/scene/model.js';
import { roundHalfEven } from '../render/scene/numeric.js';
import { checkedLight, followPointer, keyAction, raised, toCanvas } from './interaction.js';
import { decodedImages, loadSource } from './loader.js';
import { fittedWidth } from './probe.js';
import { sharedRenderer } from './renderer.js';
import { Session, effectsOf } from './session.js';

/**
 * @typedef {import('../render/scene/model.js').Document} Document
 * @typedef {import('../render/scene/model.js').Light} Light
 * @typedef {import('./session.js').Effects} Effects
 * @typedef {Map<string, import('../render/scene/png.js').Image>} Images
 */

const MAX_PIXEL_RATIO = 2;
const MAX_WORKING_PX = 2048; // the server's render limit (MOCK3D_MAX_RENDER_PX)
const REST_MS = 150;
const LEVEL_NAMES = ['full', 'half', 'quarter-horizon-ao', 'quarter'];

const STYLE = `
:host { display: block; position: relative; contain: content; }
:host([hidden]) { display: none; }
.stage { position: relative; width: 100%; }
canvas, img { display: block; width: 100%; height: auto; }
canvas.frame[data-waiting] { display: none; }
canvas.frame { touch-action: none; outline: none; }
canvas.frame:focus-visible { outline: 3px solid #1a73e8; outline-offset: 2px; }
canvas.inspect { position: absolute; inset: 0; pointer-events: none; }
[hidden] { display: none !important; }
.status { margin: 0.25rem 0 0; font: 13px/1.4 system-ui, sans-serif; color: #555; }
.status:empty { display: none; }
`;

export class Mock3dViewer extends HTMLElement {
  static get observedAttributes() {
    return ['src', 'poster', 'alt', 'loading', 'reveal', 'quality', 'interaction', 'inspect'];
  }

  constructor() {
    super();
    const root = this.attachShadow({ mode: 'open' });
    root.innerHTML = `<style>${STYLE}</style><div class="stage" part="stage">` +
      '<canvas class="frame" part="canvas" tabindex="0" role="img"></canvas>' +
      '<canvas class="inspect" part="inspect" hidden></canvas>' +
      '<img class="poster" part="poster" alt="" hidden></div>' +
      '<p class="status" part="status" role="status" aria-live="polite"></p>';
    this._canvas = /** @type {HTMLCanvasElement} */ (root.querySelector('canvas.frame'));
    this._overlay = /** @type {HTMLCanvasElement} */ (root.querySelector('canvas.inspect'));
    this._poster = /** @type {HTMLImageElement} */ (root.querySelector('img.poster'));
    this._status = /** @type {HTMLElement} */ (root.querySelector('.status'));
    // a frame arrives as an ImageBitmap (renderer.js); a 2D context where that is missing
    this._ctx = /** @type {ImageBitmapRenderingContext | CanvasRenderingContext2D} */ (
      typeof OffscreenCanvas === 'undefined'
        ? this._canvas.getContext('2d') : this._canvas.getContext('bitmaprenderer'));
    /** @type {Document | null} */ this._document = null;
    /** @type {Images | null} */ this._images = null;
    /** @type {Light[]} */ this._lights = [];
    /** @type {number[]} */ this._selected = [0];
    /** @type {Effects | null} */ this._effects = null;
    /** @type {Session | null} */ this._session = null;
    /** @type {import('./renderer.js').SharedRenderer | null} */ this._renderer = null;
    this._moved = false;
    this._lastMove = -Infinity;
    /** @type {Generator<any, void, void> | null} */ this._refining = null;
    /** @type {Generator<void, void, void> | null} */ this._calibrating = null;
    /** @type {Generator<any, void, void> | null} */ this._resting = null;
    this._rested = -1; // the version whose frames at rest are all shown
    this._shown = { level: '', version: -1 };
    this._version = 0;
    this._frameRequest = 0;
    /** @type {(() => void)[]} */ this._fullWaiters = [];
    /** @type {(() => void)[]} */ this._restWaiters = [];
    this._started = false;
    this._revealed = false;
    this._lost = false;
    /** @type {((value?: any) => void) | null} */ this._firstFrame = null;
    this._caption = '';
    this._loaded = false;
    this._listener = { lost: () => this._onLost(), restored: () => this._onRestored() };
    this._bindInteraction();
  }

  // ----- attributes and properties -----

  /** @param {string} name @param {string | null} old @param {string | null} value */
  attributeChangedCallback(name, old, value) {
    if (old === value) return;
    if (name === 'poster') this._poster.src = value || '';
    if (name === 'alt') this._canvas.setAttribute('aria-label', value || 'A relightable image');
    if (name === 'src' && this.isConnected && this._started) this._restart();
    if (name === 'quality' && this._session) this._invalidate();
    if (name === 'inspect') this._drawInspection();
  }

  get src() { return this.getAttribute('src') || ''; }
  set src(value) { this.setAttribute('src', value); }
  get poster() { return this.getAttribute('poster') || ''; }
  set poster(value) { this.setAttribute('poster', value); }
  get alt() { return this.getAttribute('alt') || ''; }
  set alt(value) { this.setAttribute('alt', value); }
  get loading() { return this.getAttribute('loading') === 'lazy' ? 'lazy' : 'eager'; }
  set loading(value) { this.setAttribute('loading', value); }
  get reveal() { return this.getAttribute('reveal') === 'interaction' ? 'interaction' : 'auto'; }
  set reveal(value) { this.setAttribute('reveal', value); }
  get quality() {
    const value = this.getAttribute('quality') || 'auto';
    return LEVEL_NAMES.includes(value) ? value : 'auto';
  }
  set quality(value) { this.setAttribute('quality', value); }
  get interaction() { return this.getAttribute('interaction') === 'none' ? 'none' : 'auto'; }
  set interaction(value) { this.setAttribute('interaction', value); }
  get inspect() { return this.getAttribute('inspect') || 'none'; }
  set inspect(value) { this.setAttribute('inspect', value); }

  /** Whether `load` has fired (the first frame is shown). */
  get loaded() { return this._loaded; }

  /** The loaded document (its own lights; `lights` has the current ones), null before load. */
  get document() { return this._document; }

  /** The lights in the document's JSON form (canvas pixels of the document). */
  get lights() { return this._lights.map((light) => ({ ...light })); }
  set lights(value) {
    if (!Array.isArray(value)) throw new TypeError('lights: expected an array of lights');
    this._setLights(value.map((light, i) => checkedLight(light, `lights[${i}]`)));
  }

  /** Indices of the lights that the pointer and keys move. */
  get selected() { return [...this._selected]; }
  set selected(value) {
    const valid = (Array.isArray(value) ? value : [value]).map(Number)
      .filter((i) => Number.isInteger(i) && i >= 0 && i < Math.max(this._lights.length, 1));
    this._selected = valid.length ? [...new Set(valid)].sort() : [0];
  }

  /** The effect toggles (shadows, ao, specular, reflection, refraction). */
  get effects() { return this._effects ? { ...this._effects } : null; }
  set effects(value) {
    if (!this._effects) return;
    const next = { ...this._effects };
    for (const key of /** @type {(keyof Effects)[]} */ (Object.keys(next))) {
      if (value && key in value) next[key] = Boolean(value[key]);
    }
    this._effects = next;
    this._rebuild();
  }

  /** The caption of the inspection view shown ('' without one). */
  get inspectCaption() { return this.inspect === 'none' ? '' : this._caption; }

  /** A short line on how this device renders (half floats, a lowered size, …). */
  get statusText() { return this._status.textContent || ''; }

  // ----- life cycle -----

  connectedCallback() {
    this._resizeObserver = new ResizeObserver(() => this._resized());
    this._resizeObserver.observe(this);
    if (this.loading === 'lazy' && 'IntersectionObserver' in window) {
      this._intersection = new IntersectionObserver((entries) => {
        if (entries.some((entry) => entry.isIntersecting)) {
          this._intersection?.disconnect();
          this._begin();
        }
      });
      this._intersection.observe(this);
    } else {
      queueMicrotask(() => this._begin());
    }
    this._showPoster(true);
  }

  disconnectedCallback() {
    this._resizeObserver?.disconnect();
    this._intersection?.disconnect();
    cancelAnimationFrame(this._frameRequest);
    this._frameRequest = 0;
    this._session?.close();
    this._session = null;
    this._renderer?.listeners.delete(this._listener);
  }

  _begin() {
    if (this._started) return;
    if (this.reveal === 'interaction' && !this._revealed) return; // waits for a first touch
    this._started = true;
    if (this.src) this._restart();
  }

  async _restart() {
    const src = this.src;
    try {
      this._progress(0);
      const { document, images } = await loadSource(src, location.href,
        (fraction) => this._progress(0.6 * fraction));
      if (src !== this.src) return; // replaced while loading
      await this._open(document, images);
    } catch (error) {
      this._fail(error);
    }
  }

  /**
   * Load a document handed over inline (the offline HTML, private share pages).
   * @param {{document: Document, images: Map<string, Uint8Array | import('../render/scene/png.js').Image> | Object<string, Uint8Array>}} data
   */
  async load(data) {
    this._started = true;
    try {
      this._progress(0.3);
      await this._open(data.document, decodedImages(data.images));
    } catch (error) {
      this._fail(error);
    }
  }

  /**
   * Show a changed document at once (an editor's): its images are the ones shown unless
   * `images` are given (keys missing there are taken from the shown ones); its lights
   * replace the shown lights. Quicker than load(): the renderer, the size and the
   * calibration are kept, and the next frame is a real-time one (refined at rest).
   * @param {Document} document
   * @param {Map<string, Uint8Array | import('../render/scene/png.js').Image>} [images]
   */
  update(document, images) {
    if (!this._images || !this._renderer) throw new Error('update: no document is shown yet (load one first)');
    /** @type {Images} */
    const merged = new Map(this._images);
    if (images) decodedImages(images).forEach((image, key) => merged.set(key, image));
    checkDocument(document);
    this._document = document;
    this._images = merged;
    this._lights = document.lights.map((light) => ({ ...light }));
    this._selected = this._selected.filter((i) => i < this._lights.length);
    if (!this._selected.length && this._lights.length) this._selected = [0];
    this._effects = effectsOf(document);
    this._version += 1;
    const calibration = this._session?.calibration ?? null;
    const size = this._session?.size;
    this._rebuild();
    const session = this._session;
    if (session && calibration && size && size[0] === session.size[0]) session.calibration = calibration;
    this._moved = true;
  }

  /** The images the viewer shows (decoded), by key. */
  get images() { return this._images ? new Map(this._images) : null; }

  /** @param {Document} document @param {Images} images */
  async _open(document, images) {
    checkDocument(document);
    this._document = document;
    this._images = images;
    this._lights = document.lights.map((light) => ({ ...light }));
    this._selected = [0];
    this._effects = effectsOf(document);
    this._progress(0.7);
    const renderer = await sharedRenderer(this.src ? new URL(this.src, location.href).href : location.href);
    this._renderer = renderer;
    renderer.listeners.add(this._listener);
    const first = new Promise((resolve) => { this._firstFrame = resolve; });
    this._rebuild();
    this._moved = true; // a real-time frame first, then refinement up to the full level
    this._progress(0.9);
    await first;
    this._progress(1);
    this._loaded = true;
    this.dispatchEvent(new CustomEvent('load', { detail: { document } }));
  }

  /** @param {unknown} error */
  _fail(error) {
    const e = /** @type {any} */ (error);
    const unsupported = Boolean(e && (e.unsupported || e.name === 'UnsupportedError'));
    const message = String((e && e.message) || e);
    this._status.textContent = unsupported
      ? `This browser cannot relight this image (${message}); showing the server's render.`
      : `Could not show this document: ${message}`;
    this._showPoster(true);
    this.dispatchEvent(new CustomEvent('error', {
      detail: { type: unsupported ? 'unsupported' : 'loadfailure', message } }));
    this._fullWaiters.splice(0).forEach((resolve) => resolve());
    this._restWaiters.splice(0).forEach((resolve) => resolve());
    this._firstFrame?.();
    this._firstFrame = null;
  }

  /** @param {number} fraction */
  _progress(fraction) {
    this.dispatchEvent(new CustomEvent('progress', { detail: { totalProgress: fraction } }));
  }

  /** The working size: displayed size × devicePixelRatio (capped), atlases within the GPU. */
  _workingSize() {
    const document = /** @type {Document} */ (this._document);
    const { width, height } = document.canvas;
    const shown = this.getBoundingClientRect().width || width;
    const ratio = Math.min(window.devicePixelRatio || 1, MAX_PIXEL_RATIO);
    // no more pixels than the document has (× the pixel ratio): its images hold no more
    let w = Math.max(1, Math.min(Math.round(shown * ratio), Math.round(width * ratio),
      MAX_WORKING_PX));
    const aspect = height / width;
    const caps = /** @type {import('./renderer.js').SharedRenderer} */ (this._renderer).caps;
    const layers = document.layers.filter((layer) => layer.visible).length;
    const fitted = fittedWidth(w, aspect, layers, Math.max(this._lights.length, 1),
      /** @type {any} */ (caps).maxTexture);
    /** @type {string[]} */
    const notes = [...(caps ? caps.notes : [])];
    if (fitted < w) {
      notes.push(`rendered at ${fitted} px wide: ${layers} layers × ${this._lights.length} ` +
        `lights need atlases past this GPU's ${/** @type {any} */ (caps).maxTexture} px`);
      w = fitted;
    }
    this._status.textContent = notes.join(' ');
    return /** @type {[number, number]} */ ([w, Math.max(1, Math.round(height * w / width))]);
  }

  _rebuild() {
    if (!this._document || !this._renderer || this._renderer.lost || !this._effects) return;
    this._dropSlices();
    this._session?.close();
    this._calibrating = null;
    this._rested = -1; // a new session has shown nothing at rest
    const size = this._workingSize();
    this._canvas.width = size[0];
    this._canvas.height = size[1];
    this._overlay.width = size[0];
    this._overlay.height = size[1];
    try {
      this._session = new Session(this._renderer, this._document,
        /** @type {Images} */ (this._images), size, this._effects);
    } catch (error) {
      this._session = null;
      this._fail(error);
      return;
    }
    this._shown = { level: '', version: -1 };
    this._lastMove = -Infinity; // straight to the full level
    this._schedule();
  }

  _resized() {
    if (!this._session || !this._document) return;
    const [w] = this._workingSize();
    if (w !== this._session.size[0]) this._rebuild();
  }

  _onLost() {
    this._lost = true;
    cancelAnimationFrame(this._frameRequest);
    this._frameRequest = 0;
    this._session = null; // its GL objects died with the context
    this.dispatchEvent(new CustomEvent('error', {
      detail: { type: 'webglcontextlost', message: 'the WebGL context was lost; waiting for it' } }));
  }

  _onRestored() {
    this._lost = false;
    this._rebuild();
  }

  // ----- frames -----

  /** @param {Light[]} lights */
  _setLights(lights) {
    const changedCount = lights.length !== this._lights.length;
    this._lights = lights;
    this._version += 1;
    this.dispatchEvent(new CustomEvent('lightchange', { detail: { lights: this.lights } }));
    if (changedCount) this._rebuild(); // the atlases' light rows change
    else this._invalidate();
  }

  _invalidate() {
    this._moved = true;
    this._dropSlices();
    this._schedule();
  }

  /** Give up the refinement and the frames at rest under way: return() lets their passes
   *  hand back the targets they hold between slices (passes.js *Steps). */
  _dropSlices() {
    this._refining?.return();
    this._resting?.return();
    this._refining = null;
    this._resting = null;
  }

  _schedule() {
    if (!this._frameRequest) {
      this._frameRequest = requestAnimationFrame((now) => {
        this._frameRequest = 0;
        this._tick(now);
      });
    }
  }

  /** One animation frame's work: a moved light's frame, or a slice of refinement or
   *  calibration; nothing (and no next frame) when all is shown. @param {number} now */
  _tick(now) {
    const session = this._session;
    if (!session || this._lost) return;
    try {
      const fixed = this.quality !== 'auto';
      if (this._moved) {
        this._moved = false;
        this._lastMove = performance.now();
        const name = fixed ? this.quality : session.movingLevel();
        this._drawn(session.draw(name, this._lights, this._ctx));
        this._schedule();
        return;
      }
      const target = fixed ? this.quality : 'full';
      const current = this._shown.version === this._version && this._shown.level === target;
      if (!current) {
        if (performance.now() - this._lastMove < REST_MS) {
          this._schedule();
          return;
        }
        if (!this._refining) {
          // from a frame of these lights at a lower level up to the target; with nothing of
          // them shown (a new size, the first frame), the target level at once
          const shown = this._shown.version === this._version ? this._shown.level : '';
          this._refining = shown && !fixed
            ? session.refine(shown, this._lights, this._ctx)
            : session.refine(target, this._lights, this._ctx, true);
        }
        const step = this._refining.next();
        if (step.done) this._refining = null;
        else if (step.value) this._drawn(step.value);
        this._schedule();
        return;
      }
      this._fullWaiters.splice(0).forEach((resolve) => resolve());
      if (!fixed && !session.calibration) {
        if (!this._calibrating) this._calibrating = session.calibrate(this._lights);
        if (this._calibrating.next().done) this._calibrating = null;
        this._schedule();
        return;
      }
      if (target === 'full' && this._rested !== this._version) {
        if (!this._resting) this._resting = session.converge(this._ctx);
        const step = this._resting.next();
        if (step.done) {
          this._resting = null;
          this._rested = this._version;
          this._restWaiters.splice(0).forEach((resolve) => resolve());
        } else if (step.value) {
          this._drawn(step.value);
        }
        this._schedule();
      }
    } catch (error) {
      this._fail(error);
    }
  }

  /** @param {import('./session.js').Drawn} drawn */
  _drawn(drawn) {
    this._shown = { level: drawn.level, version: this._version };
    this._showPoster(false);
    this._firstFrame?.();
    this._firstFrame = null;
    this.dispatchEvent(new CustomEvent('render', { detail: drawn }));
    if (drawn.level === 'full') this._drawInspection();
  }

  /** The poster instead of the canvas (until the first frame, and where nothing relights).
   *  @param {boolean} visible */
  _showPoster(visible) {
    const poster = visible && Boolean(this.poster);
    this._poster.hidden = !poster;
    this._canvas.toggleAttribute('data-waiting', poster);
  }

  /** Resolves once the canvas holds the full-quality frame of the current lights. */
  renderFull() {
    const session = this._session;
    const target = this.quality === 'auto' ? 'full' : this.quality;
    if (session && this._shown.version === this._version && this._shown.level === target &&
      !this._moved) {
      return Promise.resolve();
    }
    this._lastMove = -Infinity;
    this._schedule();
    return new Promise((resolve) => this._fullWaiters.push(() => resolve(undefined)));
  }

  /** Resolves once the canvas holds the image at rest of the current lights: the full frame
   *  and every frame at rest after it (Session.converge; at a fixed reduced quality, that
   *  level's frame: nothing is added at rest). */
  async renderConverged() {
    await this.renderFull();
    const full = this.quality === 'auto' || this.quality === 'full';
    if (full && this._session && this._rested !== this._version) {
      await new Promise((resolve) => this._restWaiters.push(() => resolve(undefined)));
    }
  }

  /**
   * The image at rest of the current lights (renderConverged(); the server's
   * render.png?converged=true) as an image (PNG: straight RGBA, 8 bits, rounded as the
   * server's render.png is).
   * @param {{type?: string}} [options] @returns {Promise<Blob>}
   */
  async toBlob(options = {}) {
    await this.renderConverged();
    const session = this._session;
    if (!session) throw new Error('toBlob: no document is shown');
    const { rows, cols, data } = session
      .kept(this.quality === 'auto' ? 'full' : this.quality, this._lights).read();
    // rint(255·v), half to even, as the server writes render.png
    const bytes = Uint8Array.from(data, (v) => roundHalfEven(v * 255));
    const type = options.type || 'image/png';
    if (type === 'image/png') {
      const png = encode({ width: cols, height: rows, data: bytes, channels: 4, depth: 8 });
      return new Blob([/** @type {Uint8Array<ArrayBuffer>} */ (png)], { type });
    }
    const canvas = document.createElement('canvas');
    canvas.width = cols;
    canvas.height = rows;
    const ctx = /** @type {CanvasRenderingContext2D} */ (canvas.getContext('2d'));
    ctx.putImageData(new ImageData(new Uint8ClampedArray(bytes.buffer), cols, rows), 0, 0);
    return new Promise((resolve, reject) => canvas.toBlob(
      (blob) => (blob ? resolve(blob) : reject(new Error(`toBlob: cannot encode ${type}`))), type));
  }

  /** The full frame's passes read back (heights per light and layer, visibility, AO). */
  passes() {
    const session = this._session;
    if (!session) throw new Error('passes: no document is shown');
    return session.relighter('full').passes();
  }

  _drawInspection() {
    const mode = this.inspect;
    this._overlay.hidden = mode === 'none' || !this._session;
    if (mode === 'none' || !this._session || this._shown.level !== 'full') return;
    import('./inspect.js').then(({ drawInspection }) => {
      const session = this._session;
      if (!session || this.inspect !== mode) return;
      const ctx = /** @type {CanvasRenderingContext2D} */ (this._overlay.getContext('2d'));
      this._caption = drawInspection(ctx, mode, {
        passes: session.relighter('full').passes(),
        layers: session.relighter('full').full?.layers ?? [],
        canvas: { width: session.size[0], height: session.size[1] },
        selected: this._selected[0] ?? 0,
      });
      this.dispatchEvent(new CustomEvent('inspect', { detail: { mode, caption: this._caption } }));
    }).catch((error) => this._fail(error));
  }

  // ----- interaction -----

  _bindInteraction() {
    const canvas = this._canvas;
    const reveal = () => {
      if (!this._revealed) {
        this._revealed = true;
        this._begin();
      }
    };
    /** @param {PointerEvent} event */
    const follow = (event) => {
      if (this.interaction === 'none' || !this._document) return;
      if (event.pointerType !== 'mouse' && !(event.buttons & 1)) return; // touch: drag
      const box = canvas.getBoundingClientRect();
      const point = toCanvas(event.clientX, event.clientY, box, this._document.canvas);
      this._setLights(followPointer(this._lights, this._selected, point.x, point.y,
        this._document.canvas));
    };
    canvas.addEventListener('pointermove', follow);
    this.addEventListener('pointerdown', reveal);
    canvas.addEventListener('pointerdown', (event) => {
      if (this.interaction === 'none') return;
      canvas.setPointerCapture(event.pointerId);
      follow(event);
    });
    canvas.addEventListener('wheel', (event) => {
      if (this.interaction === 'none' || !this._document) return;
      event.preventDefault();
      this._setLights(raised(this._lights, this._selected, event.deltaY < 0 ? 1 : -1));
    }, { passive: false });
    canvas.addEventListener('keydown', (event) => {
      reveal();
      if (this.interaction === 'none' || !this._document) return;
      const action = keyAction(event.key, this._lights, this._selected, this._document.canvas);
      if (!action) return;
      event.preventDefault();
      if (action.selected) this._selected = action.selected;
      if (action.lights) this._setLights(action.lights);
    });
    this.addEventListener('focusin', reveal);
  }
}

if (!customElements.get('mock3d-viewer')) customElements.define('mock3d-viewer', Mock3dViewer);
