// @ts-check
// The shading passes of a frame (DESIGN.md §4–5): the light-independent surface, paint and
// compositing, one function each (mirrors server/render/shade_passes.py).

import { lightArrays } from './passes.js';
import { OVERHEAD, lightVectors } from './scene/lights.js';
import { fresnelKnots } from './scene/shading.js';

/**
 * @typedef {import('./passes.js').Frame} Frame
 * @typedef {import('./frame.js').Texture} Texture
 * @typedef {import('./frame.js').Framebuffer} Framebuffer
 * @typedef {import('./uniforms.js').LayerInputs} LayerInputs
 * @typedef {import('./scene/model.js').Document} Document
 * @typedef {import('./scene/model.js').Light} Light
 */

/** @param {Document} document @param {LayerInputs} inputs */
function materialUniforms(document, inputs) {
  const material = inputs.layer.material;
  const settings = document.render;
  let xs;
  let ys;
  let mode;
  if (material.fresnel === 'schlick') {
    const f0 = ((material.ior - 1.0) / (material.ior + 1.0)) ** 2;
    [xs, ys, mode] = [[0.0, 0.0, 0.0, 1.0], [f0, 0.0, 0.0, 0.0], 1];
  } else {
    const { positions, values } = fresnelKnots(material);
    [xs, ys, mode] = [[...positions].reverse(), [...values].reverse(), 0];
  }
  const refraction = settings.refraction ? { linear: 0, snell: 1 }[material.refraction] : -1;
  const reflection = settings.reflection ? { field: 0, plane: 1 }[material.reflection] : -1;
  return {
    u_paint_mode: inputs.paintMode,
    u_color: material.color,
    u_shadow_tint: material.shadow_tint,
    u_s: material.s,
    u_ramp: [material.ramp_lo, material.ramp_hi],
    u_specular: settings.specular ? material.specular : 0.0,
    u_shininess: material.shininess,
    u_opacity: material.opacity,
    u_material_opacity: material.material_opacity,
    u_refraction_mode: refraction,
    u_refraction_a: material.refraction_a,
    u_ior: material.ior,
    u_gap: material.refraction_gap_px,
    u_reflection_mode: reflection,
    u_env_distance: material.env_distance_px,
    u_env_slide: material.env_slide,
    u_gloss: material.gloss,
    u_translucency: material.translucency,
    u_translucency_blur: material.translucency_blur,
    u_fresnel_mode: mode,
    u_fresnel_x: xs,
    u_fresnel_y: ys,
    u_fresnel_bias: material.fresnel_bias,
    u_has_specular_image: 'specular' in inputs.images ? 1 : 0,
    u_has_transparency_image: 'transparency' in inputs.images ? 1 : 0,
  };
}

/**
 * Whether any layer lets what is behind it through (opacity < 1 or a transparency image).
 * @param {LayerInputs[]} layers
 */
export function transmits(layers) {
  return layers.some((i) => i.layer.material.opacity < 1.0 || 'transparency' in i.images);
}

/**
 * What no light changes of each layer's shading (surface.frag) into a 4-output atlas
 * (packed: surface_packed, one output).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Object<string, Texture>[]} uploads @param {Texture} prepared @param {Framebuffer} fbo
 * @param {number} width @param {number} height @param {boolean} [packed]
 */
export function surfacePass(frame, document, layers, uploads, prepared, fbo, width, height,
  packed = false) {
  layers.forEach((inputs, index) => {
    /** @type {import('./frame.js').Rect} */
    const rect = [index * width, 0, width, height];
    const uniforms = {
      ...inputs.uniforms,
      ...materialUniforms(document, inputs),
      u_s2: inputs.layer.material.s2,
      u_canvas: [width, height],
      u_origin: [rect[0], rect[1]],
      u_layer: index,
    };
    const textures = uploads[index];
    const shape = textures.shape;
    const samplers = {
      u_prepared: prepared,
      u_shape: shape,
      u_dark_image: textures.dark || shape,
      u_light_image: textures.light || textures.albedo || shape,
      u_specular_image: textures.specular || shape,
      u_transparency_image: textures.transparency || shape,
    };
    frame.draw(packed ? 'surface_packed' : 'surface', fbo, rect, uniforms, samplers);
  });
}

/**
 * @typedef {{background?: Texture | null, extra?: Object<string, any>, merged?: boolean,
 *   plainBackground?: number[] | null}} PainterOptions
 */

/**
 * The paint of one frame: the uniforms its layers share, and one layer's draw, into the paint
 * atlas (intoAtlas) or over a buffer (over) (shade_passes.py Painter).
 */
export class Painter {
  /**
   * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
   * @param {Light[]} lights @param {Object<string, Texture>} atlases
   * @param {[Texture, number, [number, number]]} env @param {number} width
   * @param {number} height @param {PainterOptions} [options]
   */
  constructor(frame, document, layers, lights, atlases, env, width, height, options = {}) {
    const { background = null, extra = {}, merged = false, plainBackground = null } = options;
    this.frame = frame;
    this.document = document;
    this.layers = layers;
    this.lights = lights;
    this.width = width;
    this.height = height;
    this.merged = merged;
    this.plain = plainBackground !== null;
    const { toward } = lightVectors(lights.length ? lights[0] : OVERHEAD, width / 2, height / 2,
      0.0);
    /** @type {Object<string, any>} */
    this.common = {
      ...lightArrays(document, lights),
      u_opaque_document: transmits(layers) ? 0 : 1,
      u_canvas: [width, height],
      u_ambient: document.ambient,
      u_toward: [...toward],
      u_env_size: env[2],
      u_env_levels: env[1],
      ...extra,
    };
    /** @type {Object<string, Texture>} */
    this.samplers = { ...atlases, u_env: env[0] };
    if (background !== null) this.samplers.u_background = background;
    if (plainBackground !== null) this.common.u_background_color = plainBackground;
  }

  /** Layer `index`'s three outputs into its column of the paint atlas, where it can cover.
   *  @param {number} index @param {Framebuffer} fbo */
  intoAtlas(index, fbo) {
    /** @type {import('./frame.js').Rect} */
    const column = [index * this.width, 0, this.width, this.height];
    const rect = paintRect(this.layers[index], column, false, false, this.width, this.height);
    this._draw(index, fbo, rect, column, false, {});
  }

  /**
   * Layer `index` (which lets nothing through) onto `fbo`: `under`, unblended over the
   * background, every pixel; otherwise under "over" blending, where it can cover.
   * `sceneRows`: onto a compositing buffer; otherwise onto the presented target, in the rows
   * present would give.
   * @param {number} index @param {Framebuffer} fbo
   * @param {{under: boolean, sceneRows: boolean}} how
   */
  over(index, fbo, { under, sceneRows }) {
    /** @type {import('./frame.js').Rect} */
    const column = [0, 0, this.width, this.height];
    const rect = paintRect(this.layers[index], column, under, !sceneRows, this.width,
      this.height);
    const extra = { u_under: under ? 1 : 0, u_scene_rows: sceneRows ? 1 : 0 };
    if (under) {
      this._draw(index, fbo, rect, column, true, extra);
    } else {
      this.frame.blendOver(() => this._draw(index, fbo, rect, column, true, extra));
    }
  }

  /**
   * @param {number} index @param {Framebuffer} fbo @param {import('./frame.js').Rect} rect
   * @param {import('./frame.js').Rect} column @param {boolean} over
   * @param {Object<string, number>} extra
   */
  _draw(index, fbo, rect, column, over, extra) {
    const inputs = this.layers[index];
    const uniforms = {
      ...this.common,
      ...materialUniforms(this.document, inputs),
      u_origin: [column[0], column[1]],
      u_layer: index,
      u_over: over ? 1 : 0,
      u_under: 0,
      u_scene_rows: 0,
      ...extra,
    };
    const packed = 'u_surface_packed' in this.samplers && !('specular' in inputs.images);
    const program = paintProgram(this.lights.length, over, this.merged, packed, this.plain,
      uniforms.u_specular > 0.0);
    this.frame.draw(program, fbo, rect, uniforms, this.samplers);
  }
}

/**
 * Shade every layer of `painter` into the paint atlas, or, with `over` (nothing transmits,
 * list order), straight onto `fbo` in the rows present would give, back to front. In list
 * order where some layer transmits, only the layers that do go into the atlas: the others are
 * painted over the buffer as compositing reaches them (composePass, with the same painter)
 * (shade_passes.py paint_pass).
 * @param {Painter} painter @param {Framebuffer} fbo @param {boolean} [over]
 */
export function paintPass(painter, fbo, over = false) {
  const listed = layerOrder(painter.document, painter.layers) === 'list';
  painter.layers.forEach((inputs, index) => {
    if (over) {
      painter.over(index, fbo, { under: index === 0, sceneRows: false });
    } else if (!listed || transmits([inputs])) {
      painter.intoAtlas(index, fbo);
    }
  });
}

/**
 * Where a layer's paint draws: only the pixels it can cover (inputs.covered; compose reads the
 * paint atlas only there, and "over" adds nothing elsewhere), in the rows of its target
 * (`flipped`: the over path's, present's rows), but all of `column` for the over path's
 * bottom layer, which writes the background too (shade_passes.py _paint_rect).
 * @param {LayerInputs} inputs @param {import('./frame.js').Rect} column
 * @param {boolean} whole @param {boolean} flipped @param {number} width @param {number} height
 * @returns {import('./frame.js').Rect}
 */
function paintRect(inputs, column, whole, flipped, width, height) {
  if (whole) return column;
  const [x, y, w, h] = inputs.covered;
  return [column[0] + x, column[1] + (flipped ? height - y - h : y), w, h];
}

/**
 * The paint variant (programs.json) that compiles only what a layer's paint uses, its light
 * loop bounded by 1, 2 or 4 (paint.frag LIGHT_LOOP).
 * @param {number} lights @param {boolean} over @param {boolean} merged @param {boolean} packed
 * @param {boolean} plain @param {boolean} specular
 */
function paintProgram(lights, over, merged, packed, plain, specular) {
  const two = lights === 2 ? '_two_lights' : '';
  if (!over) return (merged ? 'paint_merged' : 'paint') + (lights <= 1 ? '_one_light' : two);
  const many = lights > 1 ? two || '_lights' : '';
  if (!merged) return lights > 1 ? `paint${two}` : 'paint_over';
  if (!packed) return `paint_over_merged${many}`;
  return `paint_over_packed${plain ? '_plain' : ''}${specular ? '' : '_matte'}${many}`;
}

/**
 * `list` or `depth`: the document's order, `auto` resolved (docs/conventions.md).
 * @param {Document} document @param {LayerInputs[]} layers
 */
export function layerOrder(document, layers) {
  const mode = document.render.layer_order;
  if (mode !== 'auto') return mode;
  return layers.some((i) => hasDepth(i.layer)) ? 'depth' : 'list';
}

/** Whether a layer carries depth beyond its field (model.py Layer.has_depth).
 *  @param {import('./scene/model.js').Layer} layer */
export function hasDepth(layer) {
  return layer.z !== 0.0 || layer.tilt[0] !== 0.0 || layer.tilt[1] !== 0.0 ||
    'depth' in layer.channels;
}

/**
 * Composite all layers over `background`; the composite and the textures made for it (the
 * caller releases them).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Texture} background @param {Object<string, Texture>} atlases
 * @param {number} width @param {number} height
 * @param {Painter | null} [painter] in list order, paintPass's: it paints the layers that let
 *   nothing through
 * @returns {[Texture, Texture[]]}
 */
export function composePass(frame, document, layers, background, atlases, width, height,
  painter = null) {
  const mode = layerOrder(document, layers);
  let current = background;
  /** @type {Texture[]} */
  const made = [];
  if (!transmits(layers)) {
    const [textures, fbo] = frame.target(width, height);
    const uniforms = { u_canvas: [width, height], u_layer_count: layers.length,
      u_depth_order: mode === 'depth' ? 1 : 0 };
    const samplers = { u_prepared: atlases.u_prepared, u_heights: atlases.u_heights,
      u_paint_color: atlases.u_paint_color, u_background: background };
    frame.draw('compose_opaque', fbo, [0, 0, width, height], uniforms, samplers);
    frame.release(fbo);
    return [textures[0], textures];
  }
  if (mode === 'list') {
    if (painter === null) throw new Error("composePass: list order needs paintPass's painter");
    return composeListed(frame, layers, background, atlases, painter, width, height);
  }
  for (let step = 0; step < layers.length; step += 1) {
    const [composed, fbo] = composeStep(frame, layers.length, atlases, current, step,
      [0, 0, width, height], made, [width, height], false);
    frame.release(fbo);
    current = composed;
  }
  return [current, made];
}

/**
 * compose.frag's step `step` of `count` over `current` into a new buffer (its textures added
 * to `made`), drawn over `rect`: where that is not the whole canvas the rest of the buffer is
 * a copy of `current` (`size`: the canvas's). `listed`: list order. `into`: `current`'s own
 * framebuffer, drawn in place, the buffer as it stood read from its mip atlas's level 0. The
 * buffer and its framebuffer (shade_passes.py _compose_step).
 * @param {Frame} frame @param {number} count @param {Object<string, Texture>} atlases
 * @param {Texture} current @param {number} step @param {import('./frame.js').Rect} rect
 * @param {Texture[]} made @param {[number, number]} size @param {boolean} listed
 * @param {Framebuffer | null} [into]
 * @returns {[Texture, Framebuffer]}
 */
function composeStep(frame, count, atlases, current, step, rect, made, size, listed,
  into = null) {
  const [width, height] = size;
  const [behind, levels] = frame.mipAtlas(current);
  made.push(behind);
  const previous = into !== null ? behind : current;
  /** @type {[Texture, Framebuffer]} */
  let out;
  if (into !== null) {
    out = [current, into];
  } else {
    const [textures, fbo] = frame.target(width, height, 1, { cleared: false });
    made.push(...textures);
    if (rect[0] !== 0 || rect[1] !== 0 || rect[2] !== width || rect[3] !== height) {
      frame.draw('copy', fbo, [0, 0, width, height], {}, { u_source: current });
    }
    out = [textures[0], fbo];
  }
  const uniforms = { u_canvas: [width, height], u_step: step, u_layer_count: count,
    u_depth_order: listed ? 0 : 1, u_behind_levels: levels };
  frame.draw('compose', out[1], rect, uniforms,
    { ...atlases, u_previous: previous, u_behind: behind });
  return out;
}

/**
 * composePass in list order, where step k is layer k at every pixel, so that a step changes
 * only the pixels its layer covers (inputs.covered). A layer that lets nothing through is
 * painted straight over the buffer (painter.over; the bottom one over the background into the
 * buffer); compose.frag draws the step of one that transmits, which reads what is behind it
 * from the buffer's mip atlas, in place over its covered rectangle (the bottom one into a
 * new buffer, over a copy of the background where it does not cover the whole canvas;
 * shade_passes.py _compose_listed).
 * @param {Frame} frame @param {LayerInputs[]} layers @param {Texture} background
 * @param {Object<string, Texture>} atlases @param {Painter} painter @param {number} width
 * @param {number} height @returns {[Texture, Texture[]]}
 */
function composeListed(frame, layers, background, atlases, painter, width, height) {
  /** @type {Texture[]} */
  const made = [];
  let current = background;
  /** @type {Framebuffer | null} */
  let currentFbo = null;
  layers.forEach((inputs, step) => {
    if (!transmits([inputs])) {
      if (currentFbo === null) {
        const [textures, fbo] = frame.target(width, height, 1, { cleared: false });
        made.push(...textures);
        [current, currentFbo] = [textures[0], fbo];
        painter.over(step, fbo, { under: true, sceneRows: true });
      } else {
        painter.over(step, currentFbo, { under: false, sceneRows: true });
      }
      return;
    }
    [current, currentFbo] = composeStep(frame, layers.length, atlases, current, step,
      inputs.covered, made, [width, height], true, currentFbo);
  });
  if (currentFbo !== null) frame.release(currentFbo);
  return [current, made];
}
