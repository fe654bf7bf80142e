// @ts-check
// One WebGL2 context for every viewer of a page, in the model-viewer manner: browsers keep
// only a handful of live contexts (Chromium 16), and programs compiled once serve all.
// Each viewer relights on the shared Frame (on an OffscreenCanvas where there is one), then
// the frame is handed to the viewer's own canvas as an ImageBitmap (its "bitmaprenderer"
// context: no copy through a 2D canvas, which cost 25 ms a frame at 1024² on SwiftShader);
// elsewhere it is drawn into a 2D canvas in the same task.
//
// A lost context is announced to every viewer, and when it is restored the Frame is made
// again and every viewer rebuilds its document on it and renders again.

import { Frame } from '../render/frame.js';
import { probe } from './probe.js';

/**
 * @typedef {{lost: () => void, restored: () => void}} Listener
 * @typedef {import('./probe.js').Capabilities} Capabilities
 */

/** @type {Promise<Object<string, import('../render/gl.js').ProgramSpec>> | null} */
let shadersPromise = null;

/**
 * The assembled webgl2 programs: window.MOCK3D_SHADERS (the offline HTML inlines them) or
 * GET /api/v1/shaders on the origin the document comes from (fetched once per page).
 * @param {string} base a URL of the API's origin
 */
export function shaderPrograms(base) {
  const inline = /** @type {any} */ (globalThis).MOCK3D_SHADERS;
  if (inline) return Promise.resolve(inline.programs || inline);
  if (!shadersPromise) {
    const url = new URL('/api/v1/shaders', base);
    shadersPromise = fetch(url).then(async (response) => {
      if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
      return (await response.json()).programs;
    });
    shadersPromise.catch(() => { shadersPromise = null; }); // a later viewer may retry
  }
  return shadersPromise;
}

export class SharedRenderer {
  /** @param {Object<string, import('../render/gl.js').ProgramSpec>} programs */
  constructor(programs) {
    this.programs = programs;
    /** @type {HTMLCanvasElement | OffscreenCanvas} */
    this.canvas = typeof OffscreenCanvas === 'undefined'
      ? document.createElement('canvas') : new OffscreenCanvas(1, 1);
    this.canvas.width = 1;
    this.canvas.height = 1;
    /** @type {Set<Listener>} */
    this.listeners = new Set();
    this.lost = false;
    this.canvas.addEventListener('webglcontextlost', (event) => {
      event.preventDefault(); // without this the browser never restores the context
      this.lost = true;
      this.listeners.forEach((listener) => listener.lost());
    });
    this.canvas.addEventListener('webglcontextrestored', () => {
      this._start();
      this.listeners.forEach((listener) => listener.restored());
    });
    this._start();
  }

  _start() {
    const gl = /** @type {WebGL2RenderingContext | null} */ (this.canvas.getContext('webgl2', {
      antialias: false, depth: false, stencil: false, alpha: true, premultipliedAlpha: true,
      preserveDrawingBuffer: false,
    }));
    if (!gl) throw Object.assign(new Error('WebGL2 is not available in this browser'), { unsupported: true });
    this.gl = gl;
    const forceHalf = Boolean(/** @type {any} */ (globalThis).MOCK3D_FORCE_HALF);
    /** @type {Capabilities} */
    this.caps = probe(gl, { forceHalf });
    this.frame = new Frame(gl, this.programs, { targetFormat: this.caps.targetFormat });
    this.lost = false;
  }

  /**
   * A fence after the work issued so far; the function it gives says whether the GPU is
   * done with it (never blocking: a page polls it in later animation frames).
   * @returns {() => boolean}
   */
  fence() {
    const gl = /** @type {WebGL2RenderingContext} */ (this.gl);
    const sync = gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0);
    gl.flush();
    return () => {
      if (!sync || gl.isContextLost()) return true;
      const done = gl.getSyncParameter(sync, gl.SYNC_STATUS) === gl.SIGNALED;
      if (done) gl.deleteSync(sync);
      return done;
    };
  }

  /** The lose/restore extension (tests force a loss with it). */
  loseContextExtension() {
    return /** @type {WebGL2RenderingContext} */ (this.gl).getExtension('WEBGL_lose_context');
  }

  /**
   * Put a frame of width × height on a viewer's canvas (`target`: its bitmaprenderer
   * context, or a 2D one where OffscreenCanvas is missing): a presented texture, copied to
   * the shared canvas first, or (null) what was drawn on the shared canvas already (a frame
   * drawn onto Frame.screen: Relighter.relightSteps `screen`).
   * @param {import('../render/frame.js').Texture | null} texture
   * @param {number} width @param {number} height
   * @param {ImageBitmapRenderingContext | CanvasRenderingContext2D} target
   */
  show(texture, width, height, target) {
    const canvas = this.canvas;
    const frame = /** @type {Frame} */ (this.frame);
    if (texture) frame.show(texture, width, height); // row 0 of the default framebuffer is the bottom
    if ('transferToImageBitmap' in canvas && 'transferFromImageBitmap' in target) {
      target.transferFromImageBitmap(canvas.transferToImageBitmap());
      return;
    }
    const flat = /** @type {CanvasRenderingContext2D} */ (target);
    flat.clearRect(0, 0, width, height);
    flat.drawImage(/** @type {HTMLCanvasElement} */ (canvas), 0, 0);
  }
}

/** @type {Promise<SharedRenderer> | null} */
let shared = null;

/**
 * The page's renderer, made on first use.
 * @param {string} base a URL of the API's origin (for the shaders)
 * @returns {Promise<SharedRenderer>}
 */
export function sharedRenderer(base) {
  if (!shared) {
    shared = shaderPrograms(base).then((programs) => new SharedRenderer(programs));
    shared.catch(() => { shared = null; });
  }
  return shared;
}
