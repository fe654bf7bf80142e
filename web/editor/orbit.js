// @ts-check
// A light-orbit video: a point light goes once around the canvas centre while a
// MediaRecorder records what <mock3d-viewer> draws (WebM), the "lit preview GIF" that 2D
// lighting tools are asked for.
//
// The viewer draws into the <canvas class="frame"> of its shadow root (web/viewer/element.js,
// a 'bitmaprenderer' canvas); that canvas's captureStream() is recorded, or, where it has
// none or refuses, a 2D canvas into which each rendered frame is copied; either way the stream
// takes a frame when one is drawn (requestFrame), not by rate. The light moves by
// setting `viewer.lights` and waiting for the viewer's next `render` event (the real-time
// level while it moves). The orbit is paced by the clock: frame slot k belongs at k / fps
// seconds, and where the renderer is slower than that the slots it missed are skipped, so
// the video always lasts `seconds` and completes the orbit. The lights are put back at the
// end, on error and on abort.

/**
 * @typedef {import('../render/scene/model.js').Light} Light
 * @typedef {[number, number, number]} Vec3
 * @typedef {{width: number, height: number}} Size
 * @typedef {HTMLElement & {lights: Light[], document: {canvas: Size, lights: Light[]} | null}} OrbitViewer
 * @typedef {{seconds?: number, fps?: number, radius?: number, height?: number,
 *   signal?: AbortSignal, onProgress?: (fraction: number) => void, copy?: boolean,
 *   bitsPerSecond?: number}} OrbitOptions
 */

/** WebM types in order of preference. */
export const WEBM_TYPES = ['video/webm;codecs=vp9', 'video/webm;codecs=vp8', 'video/webm'];
const RENDER_TIMEOUT_MS = 15_000;

/**
 * The first WebM type the recorder takes, or null.
 * @param {(type: string) => boolean} isSupported MediaRecorder.isTypeSupported
 * @returns {string | null}
 */
export function webmType(isSupported) {
  return WEBM_TYPES.find((type) => isSupported(type)) ?? null;
}

/**
 * Where a point light is in each frame of one orbit around the canvas centre: it starts
 * on the left and goes over the top to the right (clockwise as the picture is seen; the
 * scene's y points down), at a constant height above the canvas. Frame k is at angle
 * 2πk/frames from the start, so the last frame comes just before the first again and the
 * video loops without a repeated frame.
 * @param {Size} canvas
 * @param {{frames: number, radius?: number, height?: number}} options radius and height in
 *   canvas pixels (defaults: 0.45 × the shorter side, half the longer side)
 * @returns {Vec3[]}
 */
export function orbitPositions(canvas, { frames, radius, height }) {
  if (!Number.isInteger(frames) || frames < 1) throw new RangeError(`frames: expected a whole number ≥ 1, got ${frames}`);
  const r = radius ?? 0.45 * Math.min(canvas.width, canvas.height);
  const z = height ?? 0.5 * Math.max(canvas.width, canvas.height);
  if (!(r >= 0) || !Number.isFinite(r)) throw new RangeError(`radius: expected a distance ≥ 0, got ${r}`);
  if (!Number.isFinite(z)) throw new RangeError(`height: expected a number, got ${z}`);
  const cx = canvas.width / 2;
  const cy = canvas.height / 2;
  return Array.from({ length: frames }, (_, k) => {
    const angle = Math.PI + (2 * Math.PI * k) / frames;
    return /** @type {Vec3} */ ([cx + r * Math.cos(angle), cy + r * Math.sin(angle), z]);
  });
}

/**
 * The lights of one frame: the first light becomes a point light at `position` (keeping its
 * colour and intensity, and a point light's radius and decay); the others stay as they are.
 * Without lights, one white point light.
 * @param {Light[]} lights @param {Vec3} position @returns {Light[]}
 */
export function orbitLights(lights, position) {
  const [first, ...rest] = lights;
  if (!first) return [/** @type {Light} */ ({ kind: 'point', position: [...position] })];
  const { color, intensity } = /** @type {any} */ (first);
  /** @type {any} */
  const moved = { kind: 'point', position: [...position] };
  if (color !== undefined) moved.color = color;
  if (intensity !== undefined) moved.intensity = intensity;
  if (first.kind === 'point') {
    const { radius_px: radius, decay } = /** @type {any} */ (first);
    if (radius !== undefined) moved.radius_px = radius;
    if (decay !== undefined) moved.decay = decay;
  }
  return [moved, ...rest.map((light) => ({ ...light }))];
}

/** The default height of the orbit: the first point light's, else half the longer side.
 *  @param {Light[]} lights @param {Size} canvas */
function defaultHeight(lights, canvas) {
  const first = lights[0];
  return first && first.kind === 'point' && first.position[2] > 0
    ? first.position[2] : 0.5 * Math.max(canvas.width, canvas.height);
}

function aborted() {
  return new DOMException('the recording was cancelled', 'AbortError');
}

/** @param {number} ms @param {AbortSignal | undefined} signal @returns {Promise<void>} */
function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    if (signal?.aborted) {
      reject(aborted());
      return;
    }
    const stop = () => {
      clearTimeout(timer);
      reject(aborted());
    };
    const timer = setTimeout(() => {
      signal?.removeEventListener('abort', stop);
      resolve();
    }, Math.max(0, ms));
    signal?.addEventListener('abort', stop, { once: true });
  });
}

/** The viewer's next `render` event (rejects on abort, on an `error` event or after a
 *  while without a frame). @param {OrbitViewer} viewer @param {AbortSignal | undefined} signal
 *  @returns {{promise: Promise<void>, cancel: () => void}} */
function nextRender(viewer, signal) {
  /** @type {() => void} */
  let cancel = () => {};
  const promise = new Promise((resolve, reject) => {
    const done = () => {
      viewer.removeEventListener('render', onRender);
      viewer.removeEventListener('error', onError);
      signal?.removeEventListener('abort', onAbort);
      clearTimeout(timer);
    };
    const onRender = () => {
      done();
      resolve(undefined);
    };
    /** @param {Event} event */
    const onError = (event) => {
      done();
      const detail = /** @type {CustomEvent} */ (event).detail;
      reject(new Error(`the viewer stopped drawing: ${detail?.message || detail?.type || 'error'}`));
    };
    const onAbort = () => {
      done();
      reject(aborted());
    };
    const timer = setTimeout(() => {
      done();
      reject(new Error(`the viewer drew no frame within ${RENDER_TIMEOUT_MS / 1000} s`));
    }, RENDER_TIMEOUT_MS);
    viewer.addEventListener('render', onRender);
    viewer.addEventListener('error', onError);
    signal?.addEventListener('abort', onAbort, { once: true });
    cancel = () => {
      done();
      resolve(undefined);
    };
  });
  return { promise, cancel };
}

/**
 * The stream of `canvas` that takes a frame when asked (captureStream(0) and requestFrame):
 * each rendered frame is recorded as it is drawn, never a frame the stream sampled before
 * the viewer drew (a 'bitmaprenderer' canvas captured by rate gave a black first frame).
 * @param {HTMLCanvasElement} canvas
 * @returns {{stream: MediaStream, request: () => void}}
 */
function requested(canvas) {
  const stream = canvas.captureStream(0);
  const track = /** @type {CanvasCaptureMediaStreamTrack | undefined} */ (stream.getVideoTracks()[0]);
  return { stream, request: () => track?.requestFrame() };
}

/**
 * The canvas to record and how frames reach it: the viewer's own canvas where its
 * captureStream works, else a 2D canvas that each rendered frame is copied into.
 * @param {HTMLCanvasElement} canvas @param {boolean} copy
 * @returns {{stream: MediaStream, afterRender: () => void}}
 */
function captureOf(canvas, copy) {
  if (!copy && typeof canvas.captureStream === 'function') {
    try {
      const { stream, request } = requested(canvas);
      return { stream, afterRender: request };
    } catch { /* a canvas that refuses (a tainted or unusual one): copy it instead */ }
  }
  const target = canvas.ownerDocument.createElement('canvas');
  target.width = canvas.width;
  target.height = canvas.height;
  const ctx = /** @type {CanvasRenderingContext2D | null} */ (target.getContext('2d'));
  if (!ctx || typeof target.captureStream !== 'function') {
    throw new Error('this browser cannot record a canvas (no captureStream)');
  }
  const { stream, request } = requested(target);
  return {
    stream,
    afterRender: () => {
      ctx.drawImage(canvas, 0, 0, target.width, target.height);
      request();
    },
  };
}

/**
 * Start `recorder` and give it the drawn frame until it is recording (its `start` event
 * comes with the first frame it takes: a frame asked for before that is lost, and a video
 * whose first frame comes with the next position opens on black until then).
 * @param {MediaRecorder} recorder @param {() => void} afterRender asks for the drawn frame
 * @param {Promise<void>} stopped rejects on a recorder error
 * @param {AbortSignal | undefined} signal @returns {Promise<void>}
 */
async function startRecording(recorder, afterRender, stopped, signal) {
  let started = false;
  recorder.addEventListener('start', () => { started = true; }, { once: true });
  recorder.start(1000);
  let failed = /** @type {unknown} */ (null);
  stopped.catch((error) => { failed = error; });
  const deadline = performance.now() + RENDER_TIMEOUT_MS;
  while (!started) {
    if (failed) throw failed;
    if (performance.now() > deadline) throw new Error(`the recorder took no frame within ${RENDER_TIMEOUT_MS / 1000} s`);
    afterRender();
    await sleep(20, signal);
  }
  // the frame asked for last may have come before the recorder started, and then the video
  // would open on black until the next position is drawn: once more, now that it records
  afterRender();
}

/**
 * Record a light-orbit video of what `viewer` shows.
 * @param {OrbitViewer} viewer a <mock3d-viewer> with its document loaded
 * @param {OrbitOptions} [options] seconds (4) and fps (30) of the video; radius and height of
 *   the orbit in canvas pixels (0.45 × the shorter side; the first point light's height);
 *   `signal` cancels (the promise rejects with an AbortError); `onProgress(fraction)`
 *   follows the orbit; `copy` records through a 2D canvas even where the viewer's own
 *   canvas could be captured
 * @returns {Promise<Blob>} a WebM video (type video/webm)
 */
export async function recordOrbit(viewer, options = {}) {
  const { seconds = 4, fps = 30, signal, onProgress } = options;
  if (!(seconds > 0 && seconds <= 120)) throw new RangeError(`seconds: expected more than 0 and at most 120, got ${seconds}`);
  if (!(fps >= 1 && fps <= 60)) throw new RangeError(`fps: expected 1 to 60, got ${fps}`);
  if (signal?.aborted) throw aborted();
  const document = viewer.document;
  const canvas = /** @type {HTMLCanvasElement | null | undefined} */ (viewer.shadowRoot?.querySelector('canvas.frame'));
  if (!document || !canvas) throw new Error('the viewer shows no document yet');
  if (typeof MediaRecorder === 'undefined') throw new Error('this browser cannot record video (no MediaRecorder)');
  const type = webmType((t) => MediaRecorder.isTypeSupported(t));
  if (!type) throw new Error('this browser cannot record WebM video');

  const original = viewer.lights;
  const frames = Math.max(1, Math.round(seconds * fps));
  const positions = orbitPositions(document.canvas, {
    frames,
    radius: options.radius,
    height: options.height ?? defaultHeight(original, document.canvas),
  });
  const { stream, afterRender } = captureOf(canvas, Boolean(options.copy));
  /** @type {Blob[]} */
  const chunks = [];
  const recorder = new MediaRecorder(stream, {
    mimeType: type,
    ...(options.bitsPerSecond ? { videoBitsPerSecond: options.bitsPerSecond } : {}),
  });
  recorder.addEventListener('dataavailable', (event) => {
    if (event.data && event.data.size) chunks.push(event.data);
  });
  /** @type {Promise<void>} */
  const stopped = new Promise((resolve, reject) => {
    recorder.addEventListener('stop', () => resolve());
    recorder.addEventListener('error', (event) => reject(
      new Error(`the recording failed: ${/** @type {any} */ (event).error?.message || 'MediaRecorder error'}`)));
  });
  stopped.catch(() => {}); // awaited below; an error after a cancel is nobody's to hear
  /** @type {{promise: Promise<void>, cancel: () => void} | null} */
  let waiting = null;
  try {
    let start = 0;
    let slot = 0;
    while (slot < frames) {
      if (signal?.aborted) throw aborted();
      waiting = nextRender(viewer, signal);
      viewer.lights = orbitLights(original, positions[slot]);
      await waiting.promise;
      waiting = null;
      if (recorder.state === 'inactive') {
        // recording starts once the first position is drawn: a video never opens on a
        // canvas the viewer has not drawn yet (its first frame can take longer than a slot)
        await startRecording(recorder, afterRender, stopped, signal);
        start = performance.now();
      } else {
        afterRender();
      }
      onProgress?.(Math.min(1, (slot + 1) / frames));
      await sleep(start + ((slot + 1) * 1000) / fps - performance.now(), signal);
      slot = Math.max(slot + 1, Math.floor(((performance.now() - start) * fps) / 1000));
    }
    await sleep(start + seconds * 1000 - performance.now(), signal);
    recorder.stop();
    await stopped;
    onProgress?.(1);
  } catch (error) {
    if (recorder.state !== 'inactive') recorder.stop();
    throw error;
  } finally {
    waiting?.cancel();
    for (const track of stream.getTracks()) track.stop();
    viewer.lights = original;
  }
  return new Blob(chunks, { type: 'video/webm' });
}
