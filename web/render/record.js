// @ts-check
// A frame that records its GL work as a plan instead of drawing (mirrors
// server/render/record.py's RecordingFrame, op for op and id for id), so that a test under
// Node can hold the JS orchestrator's passes against the Python one's: the same programs in
// the same order, the same targets, sampler bindings and uniforms.
// A frame reads nothing back before its end (record.py says why).

import { FrameBase, roundedUp } from './frame.js';

/**
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./frame.js').Texels} Texels
 * @typedef {import('./frame.js').Rect} Rect
 * @typedef {import('./registry.js').UniformTables} UniformTables
 * @typedef {{op: string, [key: string]: any}} Op
 */

const ALL = [true, true, true, true];

/** A uniform value as a plan carries it: numbers, booleans and nested arrays of them.
 *  @param {any} value @param {string} where @returns {any} */
function plain(value, where) {
  if (typeof value === 'boolean') return value;
  if (typeof value === 'number') {
    if (!Number.isFinite(value)) throw new Error(`${where}: ${value} is not finite`);
    return value;
  }
  if (Array.isArray(value) || ArrayBuffer.isView(value)) {
    return Array.from(/** @type {ArrayLike<any>} */ (value), (v) => plain(v, where));
  }
  throw new Error(`${where}: cannot record a value of type ${typeof value}`);
}

export class RecordingFrame extends FrameBase {
  /**
   * @param {{tables: UniformTables, maxTexture?: number}} options
   *   tables: programs.json's uniforms (registry.js)
   */
  constructor(options) {
    super();
    this.tables = options.tables;
    this.maxTexture = options.maxTexture ?? 8192;
    /** @type {{name: string, ops: Op[]}[]} */
    this.segments = [];
    /** @type {Map<number, Texels>} the data of each upload, by texture id */
    this.uploads = new Map();
    this._ids = 0;
    this._reads = 0;
    /** @type {Map<number, {parts: number[], outstanding: Set<number>}>} */
    this._leases = new Map();
    /** @type {Map<number, Texture | Framebuffer>} */
    this._handles = new Map();
  }

  /** Every op in order. */
  get ops() {
    return this.segments.flatMap((segment) => segment.ops);
  }

  /** Start a segment called `name`. @param {string} name */
  mark(name) {
    this.segments.push({ name, ops: [] });
  }

  /** @param {Op} op */
  _op(op) {
    if (!this.segments.length) this.mark('main');
    this.segments[this.segments.length - 1].ops.push(op);
  }

  /** @param {any} obj @param {string} kind */
  _id(obj, kind) {
    if (!obj || obj.kind !== kind) throw new Error(`expected a ${kind} of this recording`);
    if (obj.dead) throw new Error(`${kind} #${obj.id} is used after it was released`);
    return obj.id;
  }

  /** @param {number} width @param {number} height @param {number} [attachments]
   *  @param {import('./frame.js').TargetOptions} [options] @returns {import('./frame.js').Target} */
  target(width, height, attachments = 1, options = {}) {
    const { roundTo = 1, linear = false, cleared = true } = options;
    /** @type {[number, number]} */
    const size = [roundedUp(width, roundTo), roundedUp(height, roundTo)];
    const textures = Array.from({ length: attachments }, () => {
      this._ids += 1;
      return /** @type {Texture} */ ({ kind: 'texture', id: this._ids, size });
    });
    this._ids += 1;
    /** @type {Framebuffer} */
    const fbo = { kind: 'framebuffer', id: this._ids, size, colorAttachments: textures,
      mask: [true, true, true, true] };
    const parts = [fbo.id, ...textures.map((t) => t.id)];
    const lease = { parts, outstanding: new Set(parts) };
    for (const part of [...textures, fbo]) {
      this._leases.set(part.id, lease);
      this._handles.set(part.id, part);
    }
    /** @type {Op} */
    const op = { op: 'target', fbo: fbo.id, textures: textures.map((t) => t.id), size: [...size] };
    if (linear) op.linear = true;
    if (!cleared) op.cleared = false;
    if (roundTo > 1) op.grid = true;
    this._op(op);
    return [textures, fbo];
  }

  /** @param {Texels} array */
  upload(array) {
    this._ids += 1;
    /** @type {Texture} */
    const texture = { kind: 'texture', id: this._ids, size: [array.cols, array.rows] };
    this._handles.set(texture.id, texture);
    this.uploads.set(texture.id, { rows: array.rows, cols: array.cols,
      data: Float32Array.from(array.data) });
    this._op({ op: 'upload', texture: texture.id, size: [array.cols, array.rows] });
    return texture;
  }

  /** @param {string} name @param {Framebuffer} fbo @param {Rect} rect
   *  @param {Object<string, any>} uniforms @param {Object<string, Texture>} textures */
  draw(name, fbo, rect, uniforms, textures) {
    const table = this.tables.get(name);
    if (!table) throw new Error(`unknown program '${name}'`);
    /** @type {Object<string, any>} */
    const values = {};
    for (const [key, value] of Object.entries(uniforms)) {
      if (key in table && table[key].type !== 'sampler2D') {
        values[key] = plain(value, `program '${name}' uniform ${key}`);
      }
    }
    const samplers = Object.entries(textures).map(([key, t]) => [key, this._id(t, 'texture')]);
    this._op({ op: 'draw', program: name, fbo: this._id(fbo, 'framebuffer'),
      rect: rect.map(Math.trunc), uniforms: values, samplers });
  }

  /** @param {Framebuffer} fbo @param {[number, number, number, number]} [rgba]
   *  @param {Rect | null} [rect] */
  clear(fbo, rgba = [0, 0, 0, 0], rect = null) {
    const ident = this._id(fbo, 'framebuffer');
    this._op({ op: 'clear', fbo: ident, rgba: plain(rgba, 'clear'), rect: rect ? [...rect] : null });
  }

  /** @template T @param {() => T} body @returns {T} */
  blendMax(body) {
    return this._blend('max', body);
  }

  /** @template T @param {() => T} body @returns {T} */
  blendOver(body) {
    return this._blend('over', body);
  }

  /** Blending `mode` for the draws inside, then none again.
   *  @template T @param {string} mode @param {() => T} body @returns {T} */
  _blend(mode, body) {
    this._op({ op: 'blend', mode });
    try {
      return body();
    } finally {
      this._op({ op: 'blend', mode: 'none' });
    }
  }

  /** @template T @param {Framebuffer} fbo @param {[boolean, boolean, boolean, boolean]} mask
   *  @param {() => T} body @returns {T} */
  colorMask(fbo, mask, body) {
    const ident = this._id(fbo, 'framebuffer');
    this._op({ op: 'color_mask', fbo: ident, mask: [...mask] });
    try {
      return body();
    } finally {
      this._op({ op: 'color_mask', fbo: ident, mask: [...ALL] });
    }
  }

  finish() {
    this._op({ op: 'finish' });
  }

  /** @param {...(Texture | Framebuffer)} objects */
  release(...objects) {
    const ids = [];
    for (const obj of objects) {
      ids.push(obj.id);
      const lease = this._leases.get(obj.id);
      if (!lease) {
        /** @type {any} */ (obj).dead = true;
      } else if (lease.outstanding.delete(obj.id) && !lease.outstanding.size) {
        lease.parts.forEach((part) => {
          /** @type {any} */ (this._handles.get(part)).dead = true;
        });
      }
    }
    this._op({ op: 'release', objects: ids });
  }

  /** @param {string} kind @param {[number, number]} size @param {boolean} keep
   *  @param {Object<string, number>} where @returns {Texels} */
  _read(kind, size, keep, where) {
    this._op({ op: 'read', read: this._reads, kind, ...where, size: [...size], keep });
    this._reads += 1;
    return { rows: size[1], cols: size[0], data: new Float32Array(size[0] * size[1] * 4) };
  }

  /** @param {Framebuffer} fbo */
  readPresented(fbo) {
    return this._read('presented', fbo.size, true, { fbo: this._id(fbo, 'framebuffer') });
  }

  /** @param {Framebuffer} fbo @param {number} [attachment] */
  readTarget(fbo, attachment = 0) {
    return this._read('target', fbo.size, true, { fbo: this._id(fbo, 'framebuffer'), attachment });
  }
}
