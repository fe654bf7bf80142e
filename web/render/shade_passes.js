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
 * Shade every layer into the paint atlas; with `over` (the premultiplied background: nothing
 * transmits, list order) straight onto `fbo`, back to front (shade_passes.py paint_pass).
 * @param {Frame} frame @param {Document} document @param {LayerInputs[]} layers
 * @param {Light[]} lights @param {Object<string, Texture>} atlases
 * @param {[Texture, number, [number, number]]} env @param {Framebuffer} fbo
 * @param {number} width @param {number} height
 * @param {{over?: Texture | null, extra?: Object<string, any>, merged?: boolean,
 *   plainBackground?: number[] | null}} [options]
 */
export function paintPass(frame, document, layers, lights, atlases, env, fbo, width, height,
  options = {}) {
  const { over = null, extra = {}, merged = false, plainBackground = null } = options;
  const { toward } = lightVectors(lights.length ? lights[0] : OVERHEAD, width / 2, height / 2, 0.0);
  /** @type {Object<string, any>} */
  const common = {
    ...lightArrays(document, lights),
    u_opaque_document: transmits(layers) ? 0 : 1,
    u_over: over !== null ? 1 : 0,
    u_canvas: [width, height],
    u_ambient: document.ambient,
    u_toward: [...toward],
    u_env_size: env[2],
    u_env_levels: env[1],
    ...extra,
  };
  /** @type {Object<string, Texture>} */
  const samplers = { ...atlases, u_env: env[0] };
  if (over !== null) samplers.u_background = over;
  if (plainBackground !== null) common.u_background_color = plainBackground;
  layers.forEach((inputs, index) => {
    /** @type {import('./frame.js').Rect} */
    const origin = over !== null ? [0, 0, width, height] : [index * width, 0, width, height];
    const rect = paintRect(inputs, origin, over !== null && index === 0, over !== null, width,
      height);
    const uniforms = {
      ...common,
      ...materialUniforms(document, inputs),
      u_origin: [origin[0], origin[1]],
      u_layer: index,
      u_under: over !== null && index === 0 ? 1 : 0,
    };
    const packed = 'u_surface_packed' in atlases && !('specular' in inputs.images);
    const program = paintProgram(lights.length, over !== null, merged, packed,
      plainBackground !== null, uniforms.u_specular > 0.0);
    if (over !== null && index > 0) {
      frame.blendOver(() => frame.draw(program, fbo, rect, uniforms, samplers));
    } else {
      frame.draw(program, fbo, rect, uniforms, samplers);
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
 * The paint variant (programs.json) that compiles only what a layer's paint uses.
 * @param {number} lights @param {boolean} over @param {boolean} merged @param {boolean} packed
 * @param {boolean} plain @param {boolean} specular
 */
function paintProgram(lights, over, merged, packed, plain, specular) {
  if (!over) return (merged ? 'paint_merged' : 'paint') + (lights <= 1 ? '_one_light' : '');
  const many = lights > 1;
  if (!merged) return many ? 'paint' : 'paint_over';
  if (!packed) return many ? 'paint_over_merged_lights' : 'paint_over_merged';
  return `paint_over_packed${plain ? '_plain' : ''}${specular ? '' : '_matte'}${many ? '_lights' : ''}`;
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
 * @param {number} width @param {number} height @returns {[Texture, Texture[]]}
 */
export function composePass(frame, document, layers, background, atlases, width, height) {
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
  if (mode === 'list') return composeListed(frame, layers, background, atlases, width, height);
  for (let step = 0; step < layers.length; step += 1) {
    const [behind, levels] = frame.mipAtlas(current);
    made.push(behind);
    const [textures, fbo] = frame.target(width, height, 1, { cleared: false });
    made.push(...textures);
    const uniforms = { u_canvas: [width, height], u_step: step, u_layer_count: layers.length,
      u_depth_order: 1, u_behind_levels: levels };
    frame.draw('compose', fbo, [0, 0, width, height], uniforms,
      { ...atlases, u_previous: current, u_behind: behind });
    frame.release(fbo);
    current = textures[0];
  }
  return [current, made];
}

/**
 * composePass in list order, where step k is layer k at every pixel, so that a step changes
 * only the pixels its layer covers (inputs.covered). A layer that lets nothing through is
 * drawn in place over what is there (compose_over; the bottom one, compose_under, over the
 * background into the buffer); one that transmits reads what is behind it, so the buffer is
 * copied and compose.frag draws over the copy (shade_passes.py _compose_listed).
 * @param {Frame} frame @param {LayerInputs[]} layers @param {Texture} background
 * @param {Object<string, Texture>} atlases @param {number} width @param {number} height
 * @returns {[Texture, Texture[]]}
 */
function composeListed(frame, layers, background, atlases, width, height) {
  /** @type {Texture[]} */
  const made = [];
  let current = background;
  /** @type {Framebuffer | null} */
  let currentFbo = null;
  const paint = { u_prepared: atlases.u_prepared, u_paint_color: atlases.u_paint_color,
    u_paint_refract: atlases.u_paint_refract };
  layers.forEach((inputs, step) => {
    const layer = { u_canvas: [width, height], u_layer: step };
    if (!transmits([inputs])) {
      if (currentFbo === null) {
        // the bottom step, every pixel
        const [textures, fbo] = frame.target(width, height, 1, { cleared: false });
        made.push(...textures);
        frame.draw('compose_under', fbo, [0, 0, width, height], layer,
          { ...paint, u_previous: current });
        [current, currentFbo] = [textures[0], fbo];
      } else {
        const into = currentFbo;
        frame.blendOver(() => frame.draw('compose_over', into, inputs.covered, layer, paint));
      }
      return;
    }
    const [behind, levels] = frame.mipAtlas(current);
    made.push(behind);
    const [textures, fbo] = frame.target(width, height, 1, { cleared: false });
    made.push(...textures);
    frame.draw('copy', fbo, [0, 0, width, height], {}, { u_source: current });
    const uniforms = { u_canvas: [width, height], u_step: step, u_layer_count: layers.length,
      u_depth_order: 0, u_behind_levels: levels };
    frame.draw('compose', fbo, inputs.covered, uniforms,
      { ...atlases, u_previous: current, u_behind: behind });
    if (currentFbo !== null) frame.release(currentFbo);
    [current, currentFbo] = [textures[0], fbo];
  });
  if (currentFbo !== null) frame.release(currentFbo);
  return [current, made];
}
