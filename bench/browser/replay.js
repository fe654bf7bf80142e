// @ts-check
// Replays a plan recorded by server/render/record.py under WebGL2 and times each segment.
//
// The plan holds the assembled `webgl2` programs, float32 RGBA uploads (files beside it) and,
// per segment, the ops that the Python GL path ran: targets, uploads, draws, clears,
// blending, colour masks, finishes, releases and reads (gl.js: context, programs, uniforms).
// Everything is fetched and compiled before the first segment; a segment's time runs from
// its first op to a 1-pixel readPixels after its last (readPixels must wait for the GPU's
// result; the page does not rely on what WebGL's finish() does in a browser).

import { compilePrograms, createContext, replayError, setUniform } from './gl.js';
import { pooledIndex } from '../../web/render/frame.js';

const FORMAT = 'mock3d-plan';
const VERSION = 1;
const ALL = [true, true, true, true];

/**
 * @typedef {{size: number[], origin: string}} TextureSpec
 * @typedef {import('./gl.js').ProgramSpec} ProgramSpec
 * @typedef {{op: string, [key: string]: any}} Op
 * @typedef {{name: string, ops: Op[]}} Segment
 * @typedef {{format: string, version: number, max_texture: number, pool_bytes: number,
 *   programs: Object<string, ProgramSpec>, textures: Object<string, TextureSpec>,
 *   segments: Segment[]}} Plan
 * @typedef {{key: string, size: number[], textures: WebGLTexture[], fbo: WebGLFramebuffer,
 *   bytes: number, mask: boolean[], grid: boolean, linear: boolean}} Target
 * @typedef {{target: Target, ids: number[], outstanding: Set<number>}} Lease
 */

/**
 * Fetch a plan and every upload file it names (same origin, relative to the plan).
 * @param {string} url
 * @returns {Promise<{plan: Plan, data: Map<string, Float32Array>}>}
 */
export async function fetchPlan(url) {
  const response = await fetch(url);
  if (!response.ok) throw replayError(`plan ${url}: HTTP ${response.status}`);
  /** @type {Plan} */
  const plan = await response.json();
  if (plan.format !== FORMAT || plan.version !== VERSION) {
    throw replayError(`plan ${url}: expected ${FORMAT} version ${VERSION}, got ` +
      `${plan.format} version ${plan.version}`);
  }
  const base = new URL(url, location.href);
  const names = new Set();
  for (const segment of plan.segments) {
    for (const op of segment.ops) if (op.op === 'upload') names.add(op.data);
  }
  const data = new Map();
  await Promise.all([...names].map(async (name) => {
    const file = await fetch(new URL(name, base));
    if (!file.ok) throw replayError(`upload ${name}: HTTP ${file.status}`);
    // raw little-endian float32; every platform a browser runs on is little-endian
    data.set(name, new Float32Array(await file.arrayBuffer()));
  }));
  return { plan, data };
}

/**
 * The replay state of one plan on one context: objects by plan id and the target pool.
 * @param {WebGL2RenderingContext} gl
 * @param {Plan} plan
 * @param {Map<string, Float32Array>} data
 * @param {number} maxTexture
 */
export function createReplayer(gl, plan, data, maxTexture) {
  const programs = compilePrograms(gl, plan.programs);
  gl.bindVertexArray(gl.createVertexArray()); // empty: fullscreen.vert uses gl_VertexID
  gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.pixelStorei(gl.PACK_ALIGNMENT, 1);
  /** @type {Map<number, {texture?: WebGLTexture, target: Target | null, lease?: Lease}>} */
  const objects = new Map();
  /** @type {Target[]} */
  const pool = []; // oldest handed back first
  let pooledBytes = 0;
  /** @type {Target | null} */
  let lastTarget = null;
  const pixel = new Float32Array(4);
  /** @type {Map<number, {width: number, height: number, pixels: Float32Array}>} */
  const reads = new Map();

  /** @param {number[]} size @param {string} what */
  function checkSize(size, what) {
    if (Math.max(size[0], size[1]) > maxTexture) {
      throw replayError(`${what} of ${size[0]}×${size[1]} exceeds this GPU's ` +
        `MAX_TEXTURE_SIZE ${maxTexture}`);
    }
  }

  /** @param {number} width @param {number} height @param {boolean} linear */
  function newTexture(width, height, linear = false) {
    const texture = /** @type {WebGLTexture} */ (gl.createTexture());
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32F, width, height);
    const filter = linear ? gl.LINEAR : gl.NEAREST;
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
    return texture;
  }

  /** Clear a target's attachments to 0: `size` of it from the origin, or all of it.
   *  @param {Target} target @param {number[] | null} [size] */
  function clearTarget(target, size = null) {
    gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
    gl.colorMask(true, true, true, true);
    if (size) {
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(0, 0, size[0], size[1]);
    }
    target.textures.forEach((_, i) => gl.clearBufferfv(gl.COLOR, i, [0, 0, 0, 0]));
    if (size) gl.disable(gl.SCISSOR_TEST);
  }

  /**
   * Frame._pooled: the free target a request takes, out of the pool (pooledIndex).
   * @param {string} key @param {number[]} size @param {number} attachments
   * @param {boolean} linear @param {boolean} grid @returns {Target | undefined}
   */
  function pooled(key, size, attachments, linear, grid) {
    const index = pooledIndex(pool, (free) => free.size, key, size, attachments, linear, grid);
    return index < 0 ? undefined : pool.splice(index, 1)[0];
  }

  /**
   * @param {number[]} size @param {number} attachments @param {boolean} linear
   * @param {boolean} cleared @param {boolean} grid @returns {Target}
   */
  function lend(size, attachments, linear, cleared, grid) {
    const key = `${size[0]}x${size[1]}x${attachments}${linear ? 'l' : ''}`;
    const free = pooled(key, size, attachments, linear, grid);
    if (free) {
      pooledBytes -= free.bytes;
      // a larger grid target: only the rectangle asked for is read, and cleared
      const whole = free.size[0] === size[0] && free.size[1] === size[1];
      if (cleared) clearTarget(free, whole ? null : size);
      return free;
    }
    checkSize(size, 'target');
    const textures = Array.from(
      { length: attachments }, () => newTexture(size[0], size[1], linear));
    const fbo = /** @type {WebGLFramebuffer} */ (gl.createFramebuffer());
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    const buffers = textures.map((texture, i) => {
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + i, gl.TEXTURE_2D, texture, 0);
      return gl.COLOR_ATTACHMENT0 + i;
    });
    gl.drawBuffers(buffers);
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    if (status !== gl.FRAMEBUFFER_COMPLETE) {
      throw replayError(`target ${key}: framebuffer incomplete (0x${status.toString(16)})`);
    }
    const made = { key, size, textures, fbo, bytes: 16 * size[0] * size[1] * attachments, mask: ALL,
      grid, linear };
    clearTarget(made);
    return made;
  }

  /**
   * Frame._keep: pool a returned target, dropping the oldest handed back past the budget.
   * @param {Target} target
   */
  function keep(target) {
    pool.push(target);
    pooledBytes += target.bytes;
    while (pooledBytes > plan.pool_bytes) {
      const dropped = /** @type {Target} */ (pool.shift());
      pooledBytes -= dropped.bytes;
      if (dropped === lastTarget) lastTarget = null;
      gl.deleteFramebuffer(dropped.fbo);
      dropped.textures.forEach((texture) => gl.deleteTexture(texture));
    }
  }

  /** @param {number} id @param {string} what */
  function entry(id, what) {
    const found = objects.get(id);
    if (!found) throw replayError(`${what}: object #${id} is not live (never made, or released)`);
    return found;
  }
  /** @param {number} id @param {string} what @returns {Target} */
  const targetOf = (id, what) => {
    const found = entry(id, what);
    if (found.texture || !found.target) throw replayError(`${what}: #${id} is not a framebuffer`);
    return found.target;
  };
  /** @param {number} id @param {string} what @returns {WebGLTexture} */
  const textureOf = (id, what) => {
    const found = entry(id, what);
    if (!found.texture) throw replayError(`${what}: #${id} is not a texture`);
    return found.texture;
  };

  /** Bind a target for drawing or clearing, with its colour mask. @param {Target} target */
  function bindTarget(target) {
    gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
    gl.colorMask(target.mask[0], target.mask[1], target.mask[2], target.mask[3]);
    lastTarget = target;
  }

  /**
   * The location of a uniform (null where the compiler dropped it), cached per program.
   * @param {any} program @param {string} name @returns {WebGLUniformLocation | null}
   */
  function location(program, name) {
    if (!program.locations.has(name)) {
      program.locations.set(name, gl.getUniformLocation(program.program, name));
    }
    return program.locations.get(name);
  }

  /** A 1-pixel read of the last target drawn: returns once the GPU has done the work. */
  function sync() {
    if (!lastTarget) return gl.finish();
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, lastTarget.fbo);
    gl.readBuffer(gl.COLOR_ATTACHMENT0);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.FLOAT, pixel);
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
  }

  /** @param {Op} op */
  function draw(op) {
    const program = programs.get(op.program);
    if (!program) {
      throw replayError(`draw: program '${op.program}' is not in the plan ` +
        `(plan programs: ${[...programs.keys()].join(', ') || 'none'})`, { program: op.program });
    }
    gl.useProgram(program.program);
    op.samplers.forEach((/** @type {[string, number]} */ [name, id], /** @type {number} */ unit) => {
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, textureOf(id, `draw ${op.program} ${name}`));
      const where = location(program, name);
      if (where) gl.uniform1i(where, unit);
    });
    for (const [name, value] of Object.entries(op.uniforms)) {
      const spec = program.uniforms[name];
      const where = location(program, name);
      if (!spec) throw replayError(`draw ${op.program}: uniform ${name} is not in the registry`);
      const active = program.sizes.get(name) || 1;
      if (where) setUniform(gl, where, spec, active, value, `draw ${op.program}: ${name}`);
    }
    bindTarget(targetOf(op.fbo, `draw ${op.program}`));
    gl.viewport(op.rect[0], op.rect[1], op.rect[2], op.rect[3]);
    gl.drawArrays(gl.TRIANGLES, 0, program.vertices);
  }

  /** @param {Op} op */
  function read(op) {
    const [width, height] = op.size;
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, targetOf(op.fbo, 'read').fbo);
    gl.readBuffer(gl.COLOR_ATTACHMENT0 + (op.attachment || 0));
    const pixels = new Float32Array(width * height * 4);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.FLOAT, pixels);
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
    if (op.keep) reads.set(op.read, { width, height, pixels });
  }

  /** @param {Op} op */
  function release(op) {
    for (const id of op.objects) {
      const found = objects.get(id);
      if (!found) continue; // handed back before: harmless, as in Frame.release
      if (found.lease) {
        const lease = found.lease;
        lease.outstanding.delete(id);
        if (!lease.outstanding.size) {
          lease.ids.forEach((part) => objects.delete(part));
          keep(lease.target);
        }
      } else {
        gl.deleteTexture(/** @type {WebGLTexture} */ (found.texture));
        objects.delete(id);
      }
    }
  }

  /** @param {Op} op @param {number[]} finishes @param {number} start */
  function apply(op, finishes, start) {
    switch (op.op) {
      case 'target': {
        const target = lend(op.size, op.textures.length, Boolean(op.linear), op.cleared !== false,
          Boolean(op.grid));
        const lease = { target, ids: [op.fbo, ...op.textures], outstanding: new Set() };
        lease.ids.forEach((id) => lease.outstanding.add(id));
        objects.set(op.fbo, { target, lease });
        op.textures.forEach((/** @type {number} */ id, /** @type {number} */ i) => {
          objects.set(id, { texture: target.textures[i], target, lease });
        });
        break;
      }
      case 'upload': {
        const [width, height] = op.size;
        const pixels = data.get(op.data);
        if (!pixels || pixels.length !== width * height * 4) {
          throw replayError(`upload ${op.data}: expected ${width}×${height} RGBA float32`);
        }
        checkSize(op.size, 'upload');
        const texture = newTexture(width, height);
        gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, width, height, gl.RGBA, gl.FLOAT, pixels);
        objects.set(op.texture, { texture, target: null });
        break;
      }
      case 'draw':
        draw(op);
        break;
      case 'clear': {
        const target = targetOf(op.fbo, 'clear');
        bindTarget(target);
        if (op.rect) {
          gl.enable(gl.SCISSOR_TEST);
          gl.scissor(op.rect[0], op.rect[1], op.rect[2], op.rect[3]);
        }
        target.textures.forEach((_, i) => gl.clearBufferfv(gl.COLOR, i, op.rgba));
        gl.disable(gl.SCISSOR_TEST);
        break;
      }
      case 'blend': // Frame.blend_max, Frame.blend_over, and back to no blending
        if (op.mode === 'max') {
          gl.enable(gl.BLEND);
          gl.blendEquation(gl.MAX);
        } else if (op.mode === 'over') {
          gl.enable(gl.BLEND);
          gl.blendEquation(gl.FUNC_ADD);
          gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
        } else if (op.mode === 'none') {
          gl.blendEquation(gl.FUNC_ADD);
          gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
          gl.disable(gl.BLEND);
        } else {
          throw replayError(`blend: unknown mode ${JSON.stringify(op.mode)}`);
        }
        break;
      case 'color_mask':
        targetOf(op.fbo, 'color_mask').mask = op.mask;
        break;
      case 'finish':
        sync();
        finishes.push(performance.now() - start);
        break;
      case 'release':
        release(op);
        break;
      case 'read':
        read(op);
        break;
      default:
        throw replayError(`unknown op ${JSON.stringify(op.op)}`);
    }
  }

  /**
   * Replay one segment; its time ends with a 1-pixel read that waits for the GPU.
   * @param {Segment} segment
   * @param {boolean} check getError after every op (slow: names the op that failed)
   */
  function run(segment, check) {
    /** @type {number[]} */
    const finishes = [];
    const start = performance.now();
    segment.ops.forEach((op, index) => {
      apply(op, finishes, start);
      const error = check ? gl.getError() : gl.NO_ERROR;
      if (error !== gl.NO_ERROR) {
        throw replayError(`segment '${segment.name}' op ${index} (${op.op}` +
          `${op.program ? ' ' + op.program : ''}): GL error 0x${error.toString(16)}`);
      }
    });
    sync();
    const ms = performance.now() - start;
    const error = gl.getError();
    if (gl.isContextLost()) throw replayError(`segment '${segment.name}': WebGL context lost`);
    if (error !== gl.NO_ERROR) {
      throw replayError(`segment '${segment.name}': GL error 0x${error.toString(16)} ` +
        '(replay with check=1 to name the op)');
    }
    return { name: segment.name, ms, finishes };
  }

  return { run, reads };
}

/** @param {Float32Array} array */
function base64(array) {
  const bytes = new Uint8Array(array.buffer, array.byteOffset, array.byteLength);
  let text = '';
  for (let i = 0; i < bytes.length; i += 0x8000) {
    text += String.fromCharCode.apply(null, /** @type {any} */ (bytes.subarray(i, i + 0x8000)));
  }
  return btoa(text);
}

/**
 * Fetch, compile and replay the plan named by `?plan=URL` (`&check=1`: getError after each
 * op); publish `window.replayResult`, `window.replayRead(id)` (base64 float32 RGBA) and
 * `window.replayDone`.
 * @param {HTMLCanvasElement} canvas
 * @param {HTMLElement} status
 */
export async function runFromLocation(canvas, status) {
  const win = /** @type {any} */ (window);
  const params = new URLSearchParams(location.search);
  try {
    const url = params.get('plan');
    if (!url) throw replayError('no plan: open this page as index.html?plan=URL');
    const { plan, data } = await fetchPlan(url);
    const blends = plan.segments.some((s) => s.ops.some((op) => op.op === 'blend'));
    const filters = plan.segments.some((s) => s.ops.some((op) => op.op === 'target' && op.linear));
    const context = createContext(canvas, blends, filters);
    const replayer = createReplayer(context.gl, plan, data, context.maxTexture);
    const segments = [];
    for (const segment of plan.segments) {
      status.textContent = `replaying ${segment.name}`;
      segments.push(replayer.run(segment, params.get('check') === '1'));
      await new Promise((resolve) => setTimeout(resolve, 0)); // let the page breathe
    }
    const reads = Object.fromEntries([...replayer.reads].map(([id, r]) => [id,
      { width: r.width, height: r.height }]));
    win.replayRead = (/** @type {number} */ id) => {
      const found = replayer.reads.get(id);
      if (!found) throw replayError(`no read #${id}`);
      return base64(found.pixels);
    };
    const { renderer, unmaskedRenderer, maxTexture } = context;
    win.replayResult = { ok: true, renderer, unmaskedRenderer, maxTexture, segments, reads };
    status.textContent = segments.map((s) => `${s.name}: ${s.ms.toFixed(1)} ms`).join('\n');
  } catch (error) {
    const e = /** @type {any} */ (error);
    const fields = { program: e.program, stage: e.stage, log: e.log };
    win.replayResult = { ok: false, error: { message: String(e.message || e), ...fields } };
    status.textContent = `error: ${e.message || e}`;
  }
  win.replayDone = true;
}
