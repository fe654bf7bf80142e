// @ts-check
// The GL device of the pipeline in WebGL2: programs, pooled render targets, draws, blending,
// uploads and reads (mirrors server/render/frame.py; record.js records the same calls).
// It knows nothing of documents: the passes draw through it and relight.js orchestrates.
//
// Pixels: texel row i holds scene row i in every texture and target (no upload flip,
// UNPACK_ALIGNMENT 1); only the `present` pass flips, and readPresented flips back, the one
// flip of this side (web/shaders/README.md).

import { compilePrograms, glError, setUniform, uniformLocation } from './gl.js';

export const POOL_BYTES = 1536 * 2 ** 20; // render targets kept for reuse (frame.py)
/**
 * The reduced levels' AO loop bounds, [directions, samples]: the ao_gradient*_dNsM variants
 * (ao.frag AO_DIRECTION_LOOP, AO_SAMPLE_LOOP; passes.js aoLoopsSuffix picks one; frame.py).
 * @type {[number, number][]}
 */
export const AO_LOOPS = [[4, 4], [8, 4], [8, 8]];

export const PROGRAMS = [
  'copy', 'accumulate', 'present', 'place', 'downsample', 'prepare', 'heights', 'visibility',
  'visibility_layers1', 'visibility_layers2', 'visibility_layers4', 'visibility_filtered',
  'visibility_filtered_layers1', 'visibility_filtered_layers2', 'visibility_filtered_layers4',
  'ao', 'paint',
  'compose', 'scan_warp', 'scan_step', 'scan_join', 'scan_blocks', 'scan_carry', 'scan_corners',
  'heights_lookup', 'heights_lookup_depth', 'band_warp', 'band_step', 'band_first', 'band_join',
  'band_query',
  'band_merge', 'upsample', 'compose_opaque', 'surface',
  'paint_one_light', 'paint_merged', 'paint_merged_one_light', 'paint_over', 'paint_over_merged',
  'paint_over_packed', 'paint_over_packed_plain', 'paint_over_packed_matte',
  'paint_over_packed_plain_matte', 'paint_over_merged_lights', 'paint_over_packed_lights',
  'paint_over_packed_plain_lights', 'paint_over_packed_matte_lights',
  'paint_over_packed_plain_matte_lights', 'paint_two_lights', 'paint_merged_two_lights',
  'paint_over_merged_two_lights', 'paint_over_packed_two_lights',
  'paint_over_packed_plain_two_lights', 'paint_over_packed_matte_two_lights',
  'paint_over_packed_plain_matte_two_lights', 'surface_packed', 'merge', 'ao_envelope',
  'ao_multiscale', 'premultiply', 'ceilings', 'ceilings_top', 'ao_filtered', 'ao_one', 'ao_two',
  'ao_filtered_one',
  'ao_filtered_two', 'ao_gradient', 'ao_gradient_one', 'ao_gradient_two',
  ...['', '_one', '_two'].flatMap((casters) => AO_LOOPS.map(
    ([directions, samples]) => `ao_gradient${casters}_d${directions}s${samples}`))
];

/**
 * @typedef {{kind: 'texture', id: number, size: [number, number], handle?: WebGLTexture}} Texture
 * @typedef {{kind: 'framebuffer', id: number, size: [number, number],
 *   colorAttachments: Texture[], handle?: WebGLFramebuffer,
 *   mask: [boolean, boolean, boolean, boolean]}} Framebuffer
 * @typedef {[number, number, number, number]} Rect
 * @typedef {[Texture[], Framebuffer]} Target
 * @typedef {{rows: number, cols: number, data: Float32Array}} Texels RGBA float32, row 0 first
 * @typedef {{roundTo?: number, linear?: boolean, cleared?: boolean}} TargetOptions
 */

/** `size` rounded up to a multiple of `step` (Frame.target's roundTo). */
export function roundedUp(/** @type {number} */ size, /** @type {number} */ step) {
  return Math.ceil(size / step) * step;
}

/**
 * The lib/mips.glsl layout of levels of [width, height]: the atlas size and each level's
 * corner (level 0 at the origin, the others stacked in a column to its right).
 * @param {[number, number][]} sizes
 * @returns {[[number, number], [number, number][]]}
 */
export function mipLayout(sizes) {
  const [width, height] = sizes[0];
  /** @type {[number, number][]} */
  const corners = [[0, 0]];
  let y = 0;
  for (const [, levelHeight] of sizes.slice(1)) {
    corners.push([width, y]);
    y += levelHeight;
  }
  const extra = sizes.length > 1 ? sizes[1][0] : 0;
  // halving rounds up, so the column can be taller than level 0 (5 → 3 + 2 + 1)
  return [[width + extra, Math.max(height, y)], corners];
}

/**
 * What frame.py's Frame does above the GL calls: mip atlases and the baseline pass B, in
 * terms of target/draw/release, so that a recording records them as the GL frame runs them.
 */
export class FrameBase {
  constructor() {
    /** @type {number} */
    this.maxTexture = 8192;
  }

  /* c8 ignore start: the device calls, given by Frame and RecordingFrame */
  /** @param {number} width @param {number} height @param {number} [attachments]
   *  @param {TargetOptions} [options] @returns {Target} */
  target(width, height, attachments = 1, options = {}) { throw glError('abstract'); }
  /** @param {...(Texture | Framebuffer)} objects */
  release(...objects) { throw glError('abstract'); }
  /** @param {string} name @param {Framebuffer} fbo @param {Rect} rect
   *  @param {Object<string, any>} uniforms @param {Object<string, Texture>} textures */
  draw(name, fbo, rect, uniforms, textures) { throw glError('abstract'); }
  /** @param {Texels} array @returns {Texture} */
  upload(array) { throw glError('abstract'); }
  finish() { throw glError('abstract'); }
  /* c8 ignore stop */

  /**
   * A mip atlas of `source` (lib/mips.glsl layout) and its level count (at most maxLevels);
   * its targets are not cleared (frame.py: mip_atlas).
   * @param {Texture} source @param {number | null} [maxLevels] @returns {[Texture, number]}
   */
  mipAtlas(source, maxLevels = null) {
    const levels = [source];
    const made = [];
    while (Math.max(...levels[levels.length - 1].size) > 1 &&
      (maxLevels === null || levels.length < maxLevels)) {
      const [w, h] = levels[levels.length - 1].size;
      const [textures, fbo] = this.target(Math.max(Math.floor((w + 1) / 2), 1),
        Math.max(Math.floor((h + 1) / 2), 1), 1, { cleared: false });
      this.draw('downsample', fbo, [0, 0, ...textures[0].size], {},
        { u_source: levels[levels.length - 1] });
      this.release(fbo);
      levels.push(textures[0]);
      made.push(textures[0]);
    }
    const [[atlasW, atlasH], corners] = mipLayout(levels.map((level) => level.size));
    const [textures, fbo] = this.target(atlasW, atlasH, 1, { cleared: false });
    corners.forEach(([x, y], i) => {
      this.draw('place', fbo, [x, y, ...levels[i].size], { u_offset: [x, y] },
        { u_source: levels[i] });
    });
    this.release(fbo, ...made);
    return [textures[0], levels.length];
  }

  /**
   * Pack a mip chain (RGB float64 levels, scene/compose.js environmentPyramid) into a mip atlas.
   * @param {{rows: number, cols: number, channels: number, data: Float64Array}[]} pyramid
   * @returns {[Texture, number]}
   */
  mipAtlasOf(pyramid) {
    const [[atlasW, atlasH], corners] = mipLayout(pyramid.map((lv) => [lv.cols, lv.rows]));
    const data = new Float32Array(atlasW * atlasH * 4);
    corners.forEach(([x, y], i) => {
      const level = pyramid[i];
      for (let r = 0; r < level.rows; r += 1) {
        for (let c = 0; c < level.cols; c += 1) {
          const at = ((y + r) * atlasW + x + c) * 4;
          const from = (r * level.cols + c) * level.channels;
          for (let k = 0; k < 3; k += 1) data[at + k] = level.data[from + k];
          data[at + 3] = 1.0;
        }
      }
    });
    return [this.upload({ rows: atlasH, cols: atlasW, data }), pyramid.length];
  }

  /**
   * The baseline's work: `chain` texel copies ping-ponging between the two targets of
   * `pair` (each copy reads what the one before wrote), then a finish.
   * @param {Target[]} pair @param {number} chain
   */
  copyChain(pair, chain) {
    const [width, height] = pair[0][1].size;
    for (let k = 0; k < chain; k += 1) {
      const source = pair[k % 2][0][0];
      const target = pair[1 - (k % 2)][1];
      this.draw('copy', target, [0, 0, width, height], {}, { u_source: source });
    }
    this.finish();
  }

  /**
   * The baseline pass B of DESIGN.md §9 at width × height: one full-canvas texel copy, timed
   * as a dependent chain of `chain` copies ending in a finish, best of `runs`, per copy (s).
   * @param {number} width @param {number} height @param {number} [chain] @param {number} [runs]
   */
  baselineS(width, height, chain = 16, runs = 3) {
    const pair = [this.target(width, height), this.target(width, height)];
    try {
      this.copyChain(pair, chain); // warm up
      const times = [];
      for (let run = 0; run < runs; run += 1) {
        const start = performance.now();
        this.copyChain(pair, chain);
        times.push(performance.now() - start);
      }
      return Math.min(...times) / 1000 / chain;
    } finally {
      this.release(...pair.flatMap(([textures, fbo]) => [...textures, fbo]));
    }
  }
}

/**
 * Which free target of `pool` (oldest handed back first) a request takes (frame.py:
 * Frame._pooled; bench/browser/replay.js pools the same way): the one of `key` handed back
 * last, or for a `grid` the smallest free grid target at least as wide and as high, with the
 * same attachments and filter. Its index, -1 for none.
 * @template {{key: string, textures: unknown[], bytes: number, grid: boolean, linear: boolean}} T
 * @param {T[]} pool @param {(free: T) => number[]} sizeOf @param {string} key
 * @param {number[]} size @param {number} attachments @param {boolean} linear
 * @param {boolean} grid @returns {number}
 */
export function pooledIndex(pool, sizeOf, key, size, attachments, linear, grid) {
  let index = -1;
  for (let i = pool.length - 1; i >= 0 && index < 0; i -= 1) {
    if (pool[i].key === key) index = i;
  }
  if (index < 0 && grid) {
    pool.forEach((free, i) => {
      const [w, h] = sizeOf(free);
      const fits = free.grid && free.linear === linear && free.textures.length === attachments
        && w >= size[0] && h >= size[1];
      if (fits && (index < 0 || free.bytes < pool[index].bytes)) index = i;
    });
  }
  return index;
}

/**
 * @typedef {{key: string, textures: Texture[], fbo: Framebuffer, parts: (Texture | Framebuffer)[],
 *   outstanding: Set<number>, bytes: number, grid: boolean, linear: boolean}} Lent a target of
 *   Frame.target and its lent parts; `grid`: made for a grid drawn into a rectangle of it
 *   (roundTo > 1)
 */

/**
 * Programs and an empty vertex array on one WebGL2 context, and its pooled render targets.
 *
 * `targetFormat` is `rgba32f` (EXT_color_buffer_float) or `rgba16f` (the fallback of devices
 * that cannot render into float32: EXT_color_buffer_half_float; probe.js decides).
 */
export class Frame extends FrameBase {
  /**
   * @param {WebGL2RenderingContext} gl
   * @param {Object<string, import('./gl.js').ProgramSpec>} programs assembled webgl2 programs
   * @param {{targetFormat?: 'rgba32f' | 'rgba16f', names?: string[]}} [options]
   */
  constructor(gl, programs, options = {}) {
    super();
    this.gl = gl;
    this.targetFormat = options.targetFormat || 'rgba32f';
    // compiled when first drawn (or all now, with `names`): a page needs a few of them for
    // its first frame, and compiling all 35 costs a software rasteriser seconds
    this.specs = programs;
    this.programs = options.names ? compilePrograms(gl, programs, options.names) : new Map();
    this.maxTexture = Number(gl.getParameter(gl.MAX_TEXTURE_SIZE));
    this.vao = gl.createVertexArray(); // empty: fullscreen.vert uses gl_VertexID
    gl.bindVertexArray(this.vao);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.pixelStorei(gl.PACK_ALIGNMENT, 1);
    // oldest handed back first; a grid (roundTo > 1) may take a larger free grid target
    /** @type {Lent[]} */
    this._pool = [];
    /** @type {Map<number, Lent>} */
    this._owners = new Map();
    this._pooledBytes = 0;
    this._ids = 0;
    /** @type {Framebuffer | null} */
    this._last = null;
    this._pixel = new Float32Array(4);
    this._screenPixel = new Uint8Array(4);
    /** @type {(WebGLTexture | null)[]} the texture bound to each unit (draw() binds only changes) */
    this._bound = [];
    // GL state as last set here, so that a frame's few hundred calls hold no repeats (each
    // WebGL call costs microseconds of the page's main thread); only this Frame touches them
    this._unit = 0; // the active texture unit
    /** @type {WebGLProgram | null} */
    this._program = null;
    /** @type {WebGLFramebuffer | null | undefined} the draw framebuffer (undefined: unknown) */
    this._drawing = undefined;
    this._mask = 'rgba';
    this._viewport = '';
    this._scissor = false;
    /** milliseconds spent in finish() waiting for the GPU, summed */
    this.waitedMs = 0;
  }

  /** @param {[number, number]} size @param {string} what */
  _checkSize(size, what) {
    if (Math.max(size[0], size[1]) > this.maxTexture) {
      throw glError(`${what} of ${size[0]}×${size[1]} exceeds this GPU's MAX_TEXTURE_SIZE ` +
        `${this.maxTexture}`);
    }
  }

  /** @param {[number, number]} size @param {boolean} linear @param {number} format */
  _texture(size, linear, format) {
    const gl = this.gl;
    const handle = /** @type {WebGLTexture} */ (gl.createTexture());
    gl.bindTexture(gl.TEXTURE_2D, handle);
    this._bound = []; // the active unit now holds this texture: draw() binds afresh
    gl.texStorage2D(gl.TEXTURE_2D, 1, format, size[0], size[1]);
    const filter = linear ? gl.LINEAR : gl.NEAREST;
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    this._ids += 1;
    return /** @type {Texture} */ ({ kind: 'texture', id: this._ids, size, handle });
  }

  /** Draw (and clear) into `fbo` from now on, with its channel mask.
   *  @param {Framebuffer} fbo */
  _bind(fbo) {
    const gl = this.gl;
    const handle = fbo.handle || null;
    if (this._drawing !== handle) {
      gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, handle);
      this._drawing = handle;
    }
    const [r, g, b, a] = fbo.mask;
    const mask = `${r ? 'r' : ''}${g ? 'g' : ''}${b ? 'b' : ''}${a ? 'a' : ''}`;
    if (this._mask !== mask) {
      gl.colorMask(r, g, b, a);
      this._mask = mask;
    }
    this._last = fbo;
  }

  /** @param {boolean} on */
  _scissorTest(on) {
    if (this._scissor === on) return;
    if (on) this.gl.enable(this.gl.SCISSOR_TEST);
    else this.gl.disable(this.gl.SCISSOR_TEST);
    this._scissor = on;
  }

  /** Clear a lent target's attachments to 0: `rect` of it, or all of it.
   *  @param {Lent} lent @param {Rect | null} [rect] */
  _clearLent(lent, rect = null) {
    this._bind(lent.fbo);
    this._scissorTest(Boolean(rect));
    if (rect) this.gl.scissor(rect[0], rect[1], rect[2], rect[3]);
    lent.textures.forEach((_, i) => this.gl.clearBufferfv(this.gl.COLOR, i, [0, 0, 0, 0]));
  }

  /**
   * Float RGBA textures (nearest, or bilinear with `linear`) and a framebuffer drawing into
   * them, cleared to 0 unless `cleared` is false; hand both back with release() (pooled).
   * @param {number} width @param {number} height @param {number} [attachments]
   * @param {TargetOptions} [options] @returns {Target}
   */
  target(width, height, attachments = 1, options = {}) {
    const { roundTo = 1, linear = false, cleared = true } = options;
    const w = roundedUp(width, roundTo);
    const h = roundedUp(height, roundTo);
    const key = `${w}x${h}x${attachments}${linear ? 'l' : ''}`;
    let made = this._pooled(key, [w, h], attachments, linear, roundTo > 1);
    if (made) {
      this._pooledBytes -= made.bytes;
      // a larger grid target: only the rectangle asked for is read, and cleared
      const whole = made.fbo.size[0] === w && made.fbo.size[1] === h;
      if (cleared) this._clearLent(made, whole ? null : [0, 0, w, h]);
    } else {
      made = this._make(key, [w, h], attachments, linear, roundTo > 1);
    }
    made.outstanding = new Set(made.parts.map((part) => part.id));
    return [[...made.textures], made.fbo];
  }

  /** The free target a request takes, out of the pool (pooledIndex).
   * @param {string} key @param {[number, number]} size @param {number} attachments
   * @param {boolean} linear @param {boolean} grid @returns {Lent | undefined} */
  _pooled(key, size, attachments, linear, grid) {
    const index = pooledIndex(this._pool, (free) => free.fbo.size, key, size, attachments,
      linear, grid);
    return index < 0 ? undefined : this._pool.splice(index, 1)[0];
  }

  /** @param {string} key @param {[number, number]} size @param {number} attachments
   *  @param {boolean} linear @param {boolean} grid @returns {Lent} */
  _make(key, size, attachments, linear, grid) {
    const gl = this.gl;
    this._checkSize(size, 'target');
    const format = this.targetFormat === 'rgba16f' ? gl.RGBA16F : gl.RGBA32F;
    const textures = Array.from({ length: attachments }, () => this._texture(size, linear, format));
    const handle = /** @type {WebGLFramebuffer} */ (gl.createFramebuffer());
    gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, handle);
    this._drawing = handle;
    const buffers = textures.map((texture, i) => {
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + i, gl.TEXTURE_2D,
        /** @type {WebGLTexture} */ (texture.handle), 0);
      return gl.COLOR_ATTACHMENT0 + i;
    });
    gl.drawBuffers(buffers);
    const status = gl.checkFramebufferStatus(gl.DRAW_FRAMEBUFFER);
    if (status !== gl.FRAMEBUFFER_COMPLETE && !gl.isContextLost()) {
      throw glError(`target ${key} (${this.targetFormat}): framebuffer incomplete ` +
        `(0x${status.toString(16)})`);
    }
    this._ids += 1;
    /** @type {Framebuffer} */
    const fbo = { kind: 'framebuffer', id: this._ids, size, colorAttachments: textures, handle,
      mask: [true, true, true, true] };
    const parts = [...textures, fbo];
    /** @type {Lent} */
    const made = { key, textures, fbo, parts, outstanding: new Set(), grid, linear,
      bytes: (this.targetFormat === 'rgba16f' ? 8 : 16) * size[0] * size[1] * attachments };
    parts.forEach((part) => this._owners.set(part.id, made));
    this._clearLent(made);
    return made;
  }

  /**
   * Hand back targets made by target() (kept for reuse once every part is back; a part
   * handed back twice is harmless) and delete every other object (uploads).
   * @param {...(Texture | Framebuffer)} objects
   */
  release(...objects) {
    for (const obj of objects) {
      const owner = this._owners.get(obj.id);
      if (!owner) {
        if (obj.kind === 'texture' && obj.handle) this.gl.deleteTexture(obj.handle);
        obj.handle = undefined;
        continue;
      }
      if (owner.outstanding.size && owner.outstanding.delete(obj.id) && !owner.outstanding.size) {
        this._keep(owner);
      }
    }
  }

  /** @param {Lent} kept */
  _keep(kept) {
    this._pool.push(kept);
    this._pooledBytes += kept.bytes;
    while (this._pooledBytes > POOL_BYTES) {
      const dropped = /** @type {Lent} */ (this._pool.shift());
      this._pooledBytes -= dropped.bytes;
      this._destroy(dropped);
    }
  }

  /** @param {Lent} lent */
  _destroy(lent) {
    if (this._last === lent.fbo) this._last = null;
    if (this._drawing === lent.fbo.handle) this._drawing = undefined; // GL unbinds it
    for (const part of lent.parts) {
      this._owners.delete(part.id);
      if (part.kind === 'texture') this.gl.deleteTexture(/** @type {WebGLTexture} */ (part.handle));
      else this.gl.deleteFramebuffer(/** @type {WebGLFramebuffer} */ (part.handle));
    }
  }

  /** Delete every pooled target (the objects still lent stay). */
  drain() {
    this._pool.forEach((lent) => this._destroy(lent));
    this._pool = [];
    this._pooledBytes = 0;
  }

  /** @param {Framebuffer} fbo @param {[number, number, number, number]} [rgba]
   *  @param {Rect | null} [rect] */
  clear(fbo, rgba = [0, 0, 0, 0], rect = null) {
    const gl = this.gl;
    this._bind(fbo);
    this._scissorTest(Boolean(rect));
    if (rect) gl.scissor(rect[0], rect[1], rect[2], rect[3]);
    fbo.colorAttachments.forEach((_, i) => gl.clearBufferfv(gl.COLOR, i, rgba));
  }

  /** Draws inside `body` combine with what is there by MAX (per channel).
   *  @template T @param {() => T} body @returns {T} */
  blendMax(body) {
    const gl = this.gl;
    gl.enable(gl.BLEND);
    gl.blendEquation(gl.MAX);
    try {
      return body();
    } finally {
      gl.blendEquation(gl.FUNC_ADD);
      gl.disable(gl.BLEND);
    }
  }

  /** Draws inside go over what is there, premultiplied: dst = src + (1 − src.a)·dst.
   *  @template T @param {() => T} body @returns {T} */
  blendOver(body) {
    const gl = this.gl;
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    try {
      return body();
    } finally {
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      gl.disable(gl.BLEND);
    }
  }

  /** Draws into `fbo` inside write only the channels of `mask`.
   *  @template T @param {Framebuffer} fbo @param {[boolean, boolean, boolean, boolean]} mask
   *  @param {() => T} body @returns {T} */
  colorMask(fbo, mask, body) {
    fbo.mask = mask;
    try {
      return body();
    } finally {
      fbo.mask = [true, true, true, true];
    }
  }

  /** Wait for every queued draw: a 1-pixel read of the last target drawn (a browser's
   *  finish() need not wait). */
  finish() {
    const gl = this.gl;
    const start = performance.now();
    if (this._last && this._last.id === 0) { // the canvas
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, this._screenPixel);
    } else if (!this._last || !this._last.handle) {
      gl.finish();
    } else {
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, this._last.handle);
      gl.readBuffer(gl.COLOR_ATTACHMENT0);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.FLOAT, this._pixel);
      gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
    }
    // the time spent waiting for the GPU, so that a page can tell its own JS time apart
    this.waitedMs += performance.now() - start;
  }

  /** Start a segment called `name`: a no-op here (a recording starts a segment). */
  mark(/** @type {string} */ name) {}

  /** @param {WebGLFramebuffer | null} handle @param {number} attachment
   *  @param {[number, number]} size @returns {Texels} */
  _read(handle, attachment, size) {
    const gl = this.gl;
    const [cols, rows] = size;
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, handle);
    gl.readBuffer(gl.COLOR_ATTACHMENT0 + attachment);
    const data = new Float32Array(cols * rows * 4);
    gl.readPixels(0, 0, cols, rows, gl.RGBA, gl.FLOAT, data);
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
    return { rows, cols, data };
  }

  /** A framebuffer written by `present`, as an image (row 0 = top: the one flip back).
   *  @param {Framebuffer} fbo @returns {Texels} */
  readPresented(fbo) {
    const read = this._read(fbo.handle || null, 0, fbo.size);
    const { rows, cols, data } = read;
    const flipped = new Float32Array(data.length);
    const stride = cols * 4;
    for (let r = 0; r < rows; r += 1) {
      flipped.set(data.subarray((rows - 1 - r) * stride, (rows - r) * stride), r * stride);
    }
    return { rows, cols, data: flipped };
  }

  /** A render target as stored (texel row i = scene row i).
   *  @param {Framebuffer} fbo @param {number} [attachment] @returns {Texels} */
  readTarget(fbo, attachment = 0) {
    return this._read(fbo.handle || null, attachment, fbo.size);
  }

  /** A float32 RGBA texture of `array` (texel row i = array row i).
   *  @param {Texels} array @returns {Texture} */
  upload(array) {
    const gl = this.gl;
    const size = /** @type {[number, number]} */ ([array.cols, array.rows]);
    this._checkSize(size, 'upload');
    if (array.data.length !== array.rows * array.cols * 4) {
      throw glError(`upload: expected ${array.cols}×${array.rows} RGBA float32, got ` +
        `${array.data.length} values`);
    }
    const texture = this._texture(size, false, gl.RGBA32F);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, size[0], size[1], gl.RGBA, gl.FLOAT, array.data);
    return texture;
  }

  /**
   * Program `name` into `rect` of `fbo`: one full-screen triangle, or (rows.vert) the drawn
   * part of a ray grid, as `uniforms` say (lib/rows.glsl).
   * @param {string} name @param {Framebuffer} fbo @param {Rect} rect
   * @param {Object<string, any>} uniforms @param {Object<string, Texture>} textures
   */
  draw(name, fbo, rect, uniforms, textures) {
    const gl = this.gl;
    let compiled = this.programs.get(name);
    if (!compiled) {
      compiled = /** @type {import('./gl.js').Compiled} */ (
        compilePrograms(gl, this.specs, [name]).get(name));
      this.programs.set(name, compiled);
    }
    if (this._program !== compiled.program) {
      gl.useProgram(compiled.program);
      this._program = compiled.program;
    }
    let unit = -1;
    for (const sampler in textures) { // (a plain loop: draw() runs a few dozen times a frame)
      unit += 1;
      const texture = textures[sampler];
      if (!texture.handle) throw glError(`draw ${name}: ${sampler} was released`);
      if (this._bound[unit] !== texture.handle) {
        if (this._unit !== unit) {
          gl.activeTexture(gl.TEXTURE0 + unit);
          this._unit = unit;
        }
        gl.bindTexture(gl.TEXTURE_2D, texture.handle);
        this._bound[unit] = texture.handle;
      }
      if (compiled.units.get(sampler) !== unit) {
        const where = uniformLocation(gl, compiled, sampler);
        if (where) gl.uniform1i(where, unit);
        compiled.units.set(sampler, unit);
      }
    }
    for (const key in uniforms) {
      const value = uniforms[key];
      const spec = compiled.uniforms[key];
      if (!spec || spec.type === 'sampler2D') continue; // set_uniforms skips what was dropped
      const where = uniformLocation(gl, compiled, key);
      if (where) {
        setUniform(gl, where, spec, compiled.sizes.get(key) || 1, value, `draw ${name}: ${key}`,
          compiled.last, key);
      }
    }
    this._bind(fbo);
    this._scissorTest(false);
    const viewport = `${rect[0]} ${rect[1]} ${rect[2]} ${rect[3]}`;
    if (this._viewport !== viewport) {
      gl.viewport(rect[0], rect[1], rect[2], rect[3]);
      this._viewport = viewport;
    }
    gl.drawArrays(gl.TRIANGLES, 0, compiled.vertices);
  }

  /**
   * The canvas (the default framebuffer, whose row 0 is the bottom, as `present` lays a
   * frame out) as a Framebuffer of width × height; the canvas takes that size.
   * @param {number} width @param {number} height @returns {Framebuffer}
   */
  screen(width, height) {
    const canvas = this.gl.canvas;
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    return { kind: 'framebuffer', id: 0, size: [width, height], colorAttachments: [],
      mask: [true, true, true, true] };
  }

  /**
   * Show a presented texture on the canvas: one texel copy.
   * @param {Texture} texture @param {number} width @param {number} height
   */
  show(texture, width, height) {
    this.draw('copy', this.screen(width, height), [0, 0, width, height], {},
      { u_source: texture });
  }
}
