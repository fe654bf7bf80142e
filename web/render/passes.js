// @ts-check
// The geometry passes of a frame, one function each (mirrors server/render/passes.py; see
// frame.py for the atlases; shade_passes.js has the shading passes).

import { AO_LOOPS } from './frame.js';
import { MAX_LAYERS, MAX_LIGHTS } from './limits.js';
import { SCAN_OVERSAMPLE } from './quality.js';
import { scanHeightsInto } from './scan_passes.js';
import { scanLightInto, scannable } from './shadow_passes.js';
import { defaultDirection } from './scene/lights.js';
import { hypot } from './scene/numeric.js'; // CPython's math.hypot, bit for bit
import { padded } from './uniforms.js';

/**
 * @typedef {import('./frame.js').FrameBase & Object<string, any>} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./uniforms.js').LayerInputs} LayerInputs
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 */

/** @param {Light} light @returns {[number, number[]]} */
function lightVec(light) {
  if (light.kind === 'directional') return [1, light.direction];
  return [0, light.position];
}

const DEG = Math.PI / 180; // math.radians multiplies by this constant

/**
 * The per-layer uniform arrays of lib/solids.glsl.
 * @param {LayerInputs[]} layers @param {number} width @param {number} height
 */
export function layerArrays(layers, width, height) {
  return {
    u_canvas: [width, height],
    u_layer_count: layers.length,
    u_layer_z: padded(layers.map((i) => i.uniforms.u_z), MAX_LAYERS, 0.0),
    u_layer_tilt: padded(layers.map((i) => i.uniforms.u_tilt), MAX_LAYERS, [0.0, 0.0]),
    u_layer_centre: padded(layers.map((i) => i.uniforms.u_centre), MAX_LAYERS, [0.0, 0.0]),
    u_layer_casts: padded(layers.map((i) => (i.layer.material.casts_shadows ? 1.0 : 0.0)),
      MAX_LAYERS, 0.0),
  };
}

/** What visibility.frag and ao.frag write where the receiver has no heights (passes.py). */
/** @type {[number, number, number, number]} */
export const UNSHADOWED = [1.0, 1.0, 1.0, 1.0];
/** @type {[number, number, number, number]} */
export const UNOCCLUDED = [1.0, 0.0, 0.0, 1.0];

/**
 * Where a receiver's visibility or AO draws: its covered rectangle of its column, the rest
 * of the column cleared to `outside` (passes.py: covered_draw_rect).
 * @param {Frame} frame @param {Framebuffer} fbo @param {LayerInputs} inputs
 * @param {[number, number]} column @param {number} width @param {number} height
 * @param {[number, number, number, number]} outside @returns {import('./frame.js').Rect}
 */
export function coveredDrawRect(frame, fbo, inputs, column, width, height, outside) {
  const [x, y, w, h] = inputs.covered;
  /** @type {import('./frame.js').Rect} */
  const whole = [column[0], column[1], width, height];
  if (w === width && h === height) return whole;
  frame.clear(fbo, outside, whole);
  return [column[0] + x, column[1] + y, w, h];
}

/** The march's constant layer loops (visibility.frag LAYER_LOOP; passes.py). */
export const MARCH_LAYER_LOOPS = [1, 2, 4];

/**
 * The visibility variant's suffix whose constant layer loop reaches the last casting layer
 * (passes.py: march_layers_suffix): only casters enter the march's loops.
 * @param {LayerInputs[]} layers @returns {string}
 */
export function marchLayersSuffix(layers) {
  let visits = 1;
  layers.forEach((inputs, i) => {
    if (inputs.layer.material.casts_shadows) visits = Math.max(visits, i + 1);
  });
  const loop = MARCH_LAYER_LOOPS.find((n) => visits <= n);
  return loop === undefined ? '' : `_layers${loop}`;
}

/**
 * The gradient AO variant's suffix whose constant direction and sample loops are the first
 * of AO_LOOPS to reach `directions` and `samples` (passes.py: ao_loops_suffix): CPU
 * rasterisers run every unrolled sample, taken or not.
 * @param {number} directions @param {number} samples @returns {string}
 */
export function aoLoopsSuffix(directions, samples) {
  const loops = AO_LOOPS.find(([d, s]) => directions <= d && samples <= s);
  return loops === undefined ? '' : `_d${loops[0]}s${loops[1]}`;
}

/**
 * The per-light uniform arrays of visibility.frag and paint.frag.
 * @param {Document} document @param {Light[]} lights
 */
export function lightArrays(document, lights) {
  const settings = document.render;
  /** @type {number[]} */ const kinds = [];
  /** @type {number[][]} */ const vectors = [];
  /** @type {number[]} */ const radii = [];
  /** @type {number[]} */ const rays = [];
  /** @type {number[][]} */ const colors = [];
  /** @type {number[]} */ const decays = [];
  for (const light of lights) {
    const [kind, vector] = lightVec(light);
    kinds.push(kind);
    vectors.push([...vector]);
    let radius;
    if (light.kind === 'point') {
      radius = light.radius_px;
      radii.push(radius);
      decays.push(light.decay);
    } else {
      radius = light.angular_radius_deg;
      radii.push(radius * DEG);
      decays.push(0.0);
    }
    rays.push(settings.soft_shadows && radius > 0.0 ? settings.soft_shadow_rays : 1);
    colors.push(light.color.map((c) => light.intensity * c));
  }
  return {
    u_light_count: lights.length,
    u_light_kinds: padded(kinds, MAX_LIGHTS, 0),
    u_lights: padded(vectors, MAX_LIGHTS, [0.0, 0.0, 1.0]),
    u_light_radii: padded(radii, MAX_LIGHTS, 0.0),
    u_light_rays: padded(rays, MAX_LIGHTS, 1),
    u_light_colors: padded(colors, MAX_LIGHTS, [0.0, 0.0, 0.0]),
    u_light_decays: padded(decays, MAX_LIGHTS, 0.0),
  };
}

/**
 * @param {Frame} frame @param {LayerInputs[]} layers @param {Object<string, Texture>[]} uploads
 * @param {Framebuffer} fbo @param {number} width @param {number} height
 */
export function preparePass(frame, layers, uploads, fbo, width, height) {
  layers.forEach((inputs, index) => {
    const origin = [index * width, 0];
    const uniforms = { ...inputs.uniforms, u_origin: origin };
    frame.draw('prepare', fbo, [origin[0], origin[1], width, height], uniforms,
      { u_shape: uploads[index].shape });
  });
}

/**
 * The uniforms of lib/walk.glsl for one layer and light (besides the shape's own).
 * @param {Document} document @param {LayerInputs} inputs @param {Light} light
 */
export function walkUniforms(document, inputs, light) {
  const step = document.render.step_px;
  const [kind, vector] = lightVec(light);
  const material = inputs.layer.material;
  const { rows, cols } = inputs.geometry.shape;
  const m = inputs.geometry.toCanvas;
  const scale = Math.sqrt(Math.abs(m[0][0] * m[1][1] - m[0][1] * m[1][0]));
  return {
    ...inputs.uniforms,
    u_light_kind: kind,
    u_light: [...vector],
    u_default_dir: defaultDirection(document.default_ray_angle_deg),
    u_step: step,
    // less 1e-9: a whole number of steps that rounds up in one language rounds down in another
    u_max_steps: Math.ceil((hypot(rows, cols) * scale + 4.0) / step - 1e-9) + 2,
    u_s0: material.s0,
    u_s1: material.s1,
    u_s2: material.s2,
    u_n: material.n,
  };
}

/**
 * The value of a generator of steps once every step is taken (the passes' `*Steps` taken
 * whole: Relighter.converge).
 * @template T @param {Generator<string, T, void>} steps @returns {T}
 */
export function drained(steps) {
  let step = steps.next();
  while (!step.done) step = steps.next();
  return step.value;
}

/**
 * Heights of every layer for every light: by the walk, or by scans along rays (passes.py
 * heights_pass), a step a layer and light (a page that waits for the GPU between steps
 * waits for one layer's scan at a time: Session.refine).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Object<string, Texture>[]} uploads @param {Light[]} lights @param {Framebuffer} fbo
 * @param {number} width @param {number} height
 * @param {{method?: string, oversample?: number, edges?: string, angular?: number}} [options]
 * @returns {Generator<string, void, void>}
 */
export function* heightsSteps(frame, document, layers, uploads, lights, fbo, width, height,
  options = {}) {
  const { method = 'walk', oversample = SCAN_OVERSAMPLE, edges = 'walk', angular = 1.0 } = options;
  for (const [row, light] of lights.entries()) {
    for (const [index, inputs] of layers.entries()) {
      const origin = [index * width, row * height];
      const uniforms = { ...walkUniforms(document, inputs, light), u_origin: origin };
      const textures = uploads[index];
      const samplers = { u_shape: textures.shape, u_depth: textures.depth || textures.shape };
      // where the layer can cover (fbo is cleared, and outside that the shaders write 0 too)
      const [x, y, w, h] = inputs.covered;
      /** @type {import('./frame.js').Rect} */
      const rect = [origin[0] + x, origin[1] + y, w, h];
      if (!(method === 'scan' && scanHeightsInto(frame, document, inputs, light, uniforms,
        samplers, fbo, rect, oversample, edges, angular))) {
        frame.draw('heights', fbo, rect, uniforms, samplers);
      }
      yield 'heights';
    }
  }
}

/** The side (px) of the march's tiles (passes.py TILE_PX). */
export const TILE_PX = 8;

/**
 * Per light and TILE_PX tile of the canvas, a height that no casting layer's solid exceeds
 * within a march step of the tile, or -1e30 where no solid comes near (ceilings.frag: light
 * i's rows from i · tilesY), and per light the highest of them (ceilings_top.frag, texel
 * (0, i)); passes.py ceiling_tiles says how the march uses them. Drawn on the GPU, so that a
 * frame reads nothing back mid-way.
 * @param {Frame} frame @param {LayerInputs[]} layers @param {Light[]} lights
 * @param {Texture} heights @param {number} width @param {number} height
 * @param {number} stepPx the march's step
 * @returns {{tiles: Texture, tops: Texture, owned: (Texture | Framebuffer)[]}}
 */
export function ceilingTiles(frame, layers, lights, heights, width, height, stepPx) {
  const tilesX = Math.ceil(width / TILE_PX);
  const tilesY = Math.ceil(height / TILE_PX);
  const rows = lights.length;
  const [tiles, tilesFbo] = frame.target(tilesX, rows * tilesY, 1, { cleared: false });
  const [tops, topsFbo] = frame.target(1, rows, 1, { cleared: false });
  const uniforms = {
    ...layerArrays(layers, width, height),
    // a piece reaches stepPx from its far end, and a bilinear sample 1 px further
    u_reach: Math.ceil(stepPx) + 1,
  };
  frame.draw('ceilings', tilesFbo, [0, 0, tilesX, rows * tilesY], uniforms,
    { u_heights: heights });
  frame.draw('ceilings_top', topsFbo, [0, 0, 1, rows], { u_canvas: [width, height] },
    { u_tiles: tiles[0] });
  return { tiles: tiles[0], tops: tops[0], owned: [...tiles, tilesFbo, ...tops, topsFbo] };
}

/**
 * The first `rows` light rows of the heights atlas premultiplied by their domain
 * (premultiply.frag) in a bilinearly filtered target, for the *_filtered and *_gradient
 * variants' one fetch a sample. The caller releases it (passes.py premultiplied_heights).
 * @param {Frame} frame @param {Texture} heights @param {number} columns @param {number} width
 * @param {number} height @param {number} rows @returns {import('./frame.js').Target}
 */
export function premultipliedHeights(frame, heights, columns, width, height, rows) {
  const made = frame.target(columns * width, rows * height, 1, { linear: true, cleared: false });
  frame.draw('premultiply', made[1], [0, 0, columns * width, rows * height], {},
    { u_heights: heights });
  return made;
}

/**
 * Visibility of every light on every layer: marched, or (scan) hard shadows by band scans
 * along rays (shadow_passes.js) and the rest marched; a step a receiving layer and a
 * band-scanned light (passes.py visibility_pass).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Light[]} lights @param {Texture} heights @param {Framebuffer} fbo
 * @param {number} width @param {number} height
 * `rayPhase`: where in its share of the light's diameter each soft ray lies (0.5: the
 * middle; the frames at rest step it, Relighter.converge). `filtered`: the march reads the
 * heights premultiplied and filtered (premultipliedHeights: every level's frames).
 * @param {{method?: string, oversample?: number, angular?: number, rayPhase?: number,
 *   filtered?: boolean}} [options]
 * @returns {Generator<string, void, void>}
 */
export function* visibilitySteps(frame, document, layers, lights, heights, fbo, width, height,
  options = {}) {
  const { method = 'walk', oversample = SCAN_OVERSAMPLE, angular = 1.0, rayPhase = 0.5,
    filtered = false } = options;
  const useScan = lights.map((light) => method === 'scan' && document.render.shadows &&
    scannable(frame, document, light, oversample, angular));
  const marched = !useScan.every(Boolean);
  // the march skips pieces above every solid near them and stops above all
  const ceilings = marched ? ceilingTiles(frame, layers, lights, heights, width, height,
    document.render.shadow_step_px) : null;
  const common = {
    ...layerArrays(layers, width, height),
    ...lightArrays(document, lights),
    u_shadow_step: document.render.shadow_step_px,
    u_ray_phase: rayPhase,
    u_light_skip: padded(useScan.map((flag) => (flag ? 1 : 0)), MAX_LIGHTS, 0),
  };
  /** @type {Object<string, Texture>} */
  const samplers = { u_heights: heights };
  /** @type {import('./frame.js').Target | null} */
  let premultiplied = null;
  if (filtered && ceilings) {
    premultiplied = premultipliedHeights(frame, heights, Math.max(1, layers.length), width,
      height, lights.length);
    samplers.u_heights_filtered = premultiplied[0][0];
  }
  const program = `visibility${premultiplied !== null ? '_filtered' : ''}` +
    marchLayersSuffix(layers);
  try {
    for (const [index, inputs] of layers.entries()) {
      /** @type {import('./frame.js').Rect} */
      const rect = [index * width, 0, width, height];
      const receives = lights.length && document.render.shadows &&
        inputs.layer.material.receives_shadows;
      if (!receives || !ceilings) {
        // lit; scanned lights' channels are written by the band scans below
        frame.clear(fbo, UNSHADOWED, rect);
        continue;
      }
      const uniforms = { ...common, u_origin: [rect[0], rect[1]], u_receiver: index };
      const drawn = coveredDrawRect(frame, fbo, inputs, [rect[0], rect[1]], width, height,
        UNSHADOWED);
      frame.draw(program, fbo, drawn, uniforms,
        { ...samplers, u_tiles: ceilings.tiles, u_tops: ceilings.tops });
      yield 'visibility';
    }
  } finally {
    // also where the steps are given up (return()) between receivers
    if (ceilings) frame.release(...ceilings.owned);
    if (premultiplied !== null) frame.release(...premultiplied[0], premultiplied[1]);
  }
  for (const [row, light] of lights.entries()) {
    if (useScan[row]) {
      scanLightInto(frame, layers, light, row, common, heights, fbo, width, height, oversample,
        angular);
      yield 'visibility';
    }
  }
}

/**
 * AO of every receiving layer; `maxSamples` caps the samples per direction, and `phase`
 * places the horizon directions in their share of the circle (0.5: the middle; the frames
 * at rest step it, Relighter.converge). `filtered`: the horizon AO reads light 0's heights
 * premultiplied and bilinearly filtered by the GPU (one fetch per sample in place of four:
 * every level's frames), and with `gradient` takes the receiver's slope along each
 * direction from its gradient (the reduced levels); a step a receiving layer (passes.py
 * ao_pass).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Texture} heights @param {Texture} prepared @param {Framebuffer} fbo
 * @param {number} width @param {number} height @param {number | null} [maxSamples]
 * @param {number} [phase] @param {boolean} [filtered] @param {boolean} [gradient]
 * @returns {Generator<string, void, void>}
 */
export function* aoSteps(frame, document, layers, heights, prepared, fbo, width, height,
  maxSamples = null, phase = 0.5, filtered = false, gradient = false) {
  const settings = document.render;
  const radius = settings.ao_radius * width;
  let samples = Math.max(2, Math.min(16, Math.ceil(radius)));
  if (maxSamples !== null) samples = Math.max(1, Math.min(samples, maxSamples));
  /** @type {Object<string, any>} */
  const common = {
    ...layerArrays(layers, width, height),
    u_mode: settings.ao === 'divergence' ? 2 : 1,
    u_radius: radius,
    u_directions: settings.ao_directions,
    u_samples: samples,
    u_strength: settings.ao_strength,
    u_phase: phase,
  };
  /** @type {number[]} */
  const receivers = [];
  layers.forEach((inputs, index) => {
    if (settings.ao !== 'off' && inputs.layer.material.receives_ao) receivers.push(index);
  });
  for (let index = 0; index < layers.length; index += 1) {
    if (!receivers.includes(index)) frame.clear(fbo, [1.0, 1.0, 1.0, 1.0], [index * width, 0, width, height]);
  }
  if (settings.ao === 'multiscale' && receivers.length) {
    multiscaleAo(frame, common, receivers, heights, fbo, width, height);
    yield 'ao';
    return;
  }
  /** @type {Object<string, Texture>} */
  const samplers = { u_heights: heights, u_prepared: prepared };
  let program = 'ao';
  /** @type {import('./frame.js').Target | null} */
  let premultiplied = null;
  if (filtered && settings.ao === 'horizon' && receivers.length) {
    // light 0's row (receivers: at least one layer)
    premultiplied = premultipliedHeights(frame, heights, layers.length, width, height, 1);
    samplers.u_heights_filtered = premultiplied[0][0];
    program = gradient ? 'ao_gradient' : 'ao_filtered';
  }
  const casters = layers.flatMap((inputs, index) => (inputs.layer.material.casts_shadows ? [index] : []));
  if (settings.ao === 'horizon' && casters.length >= 1 && casters.length <= 2) {
    // the bands' union written out (ao.frag CASTERS)
    program += casters.length === 1 ? '_one' : '_two';
    common.u_casters = [casters[0], casters[casters.length - 1]];
  }
  if (program.startsWith('ao_gradient')) program += aoLoopsSuffix(settings.ao_directions, samples);
  try {
    for (const index of receivers) {
      /** @type {[number, number]} */
      const column = [index * width, 0];
      const uniforms = { ...common, u_origin: column, u_receiver: index };
      const drawn = coveredDrawRect(frame, fbo, layers[index], column, width, height,
        UNOCCLUDED);
      frame.draw(program, fbo, drawn, uniforms, samplers);
      yield 'ao';
    }
  } finally {
    // also where the steps are given up (return()) between receivers
    if (premultiplied !== null) frame.release(...premultiplied[0], premultiplied[1]);
  }
}

/**
 * Multi-scale AO (scene/ao.py: multiscale_ao): the casting layers' upper envelope, its mip
 * atlas, then one pass per receiving layer.
 * @param {Frame} frame @param {Object<string, any>} common @param {number[]} receivers
 * @param {Texture} heights @param {Framebuffer} fbo @param {number} width @param {number} height
 */
function multiscaleAo(frame, common, receivers, heights, fbo, width, height) {
  const [textures, envelopeFbo] = frame.target(width, height);
  frame.draw('ao_envelope', envelopeFbo, [0, 0, width, height], common, { u_heights: heights });
  frame.release(envelopeFbo);
  // the levels 2^k <= R_ao it reads (at least level 1), no more
  const needed = 1 + Math.max(1, Math.floor(Math.log2(Math.max(common.u_radius, 1.0))));
  const [atlas, levels] = frame.mipAtlas(textures[0], needed);
  try {
    for (const index of receivers) {
      /** @type {import('./frame.js').Rect} */
      const rect = [index * width, 0, width, height];
      const uniforms = { ...common, u_origin: [rect[0], rect[1]], u_receiver: index,
        u_envelope_levels: levels };
      frame.draw('ao_multiscale', fbo, rect, uniforms, { u_heights: heights, u_envelope: atlas });
    }
  } finally {
    frame.release(atlas, ...textures);
  }
}

/**
 * One layer and light of an atlas: (rows·H, columns·W, 4) texels → the (H, W, 4) block.
 * @param {import('./frame.js').Texels} atlas @param {number} column @param {number} row
 * @param {number} width @param {number} height @returns {import('./frame.js').Texels}
 */
export function atlasBlock(atlas, column, row, width, height) {
  const data = new Float32Array(width * height * 4);
  for (let i = 0; i < height; i += 1) {
    const from = ((row * height + i) * atlas.cols + column * width) * 4;
    data.set(atlas.data.subarray(from, from + width * 4), i * width * 4);
  }
  return { rows: height, cols: width, data };
}
