// @ts-check
// What the shaders read of a layer: float32 RGBA images and uniform values, from the model
// (mirrors server/render/uniforms.py). Shape maps are decoded once here, as the server does
// (scene/shapemap.js), and uploaded premultiplied: (α·N0, α·N1, α, α·T) (lib/shape.glsl).

import { rgbPlane } from './scene/compose.js';
import { layerGeometry } from './scene/geometry.js';

export const PAINT_MODES = { dark_light: 0, albedo: 1, color: 2 };

/**
 * @typedef {import('./frame.js').Texels} Texels
 * @typedef {import('./scene/model.js').Layer} Layer
 * @typedef {{layer: Layer, geometry: import('./scene/geometry.js').LayerGeometry,
 *   images: Object<string, Texels>, uniforms: Object<string, any>, paintMode: number,
 *   covered: [number, number, number, number]}} LayerInputs covered: coveredRect's
 */

/** An RGB plane (float64) as RGBA float32 with alpha 1.
 *  @param {{rows: number, cols: number, channels: number, data: Float64Array}} rgb @returns {Texels} */
function rgba(rgb) {
  const count = rgb.rows * rgb.cols;
  const data = new Float32Array(count * 4);
  for (let i = 0; i < count; i += 1) {
    data[4 * i] = rgb.data[3 * i];
    data[4 * i + 1] = rgb.data[3 * i + 1];
    data[4 * i + 2] = rgb.data[3 * i + 2];
    data[4 * i + 3] = 1.0;
  }
  return { rows: rgb.rows, cols: rgb.cols, data };
}

/**
 * @param {Layer} layer @param {Map<string, import('./scene/png.js').Image>} images
 * @param {string} kind
 */
function channel(layer, images, kind) {
  const key = /** @type {Object<string, string>} */ (layer.channels)[kind];
  if (key === undefined) return null;
  const image = images.get(key);
  if (!image) throw new Error(`layer '${layer.id}': ${kind} image '${key}' is missing`);
  return rgba(rgbPlane(image, `layer '${layer.id}' channel '${kind}'`));
}

/**
 * Decode-check a layer (through the scene's own validation) and gather its inputs.
 * @param {Layer} layer
 * @param {Map<string, import('./scene/png.js').Image>} images
 * @param {number} width @param {number} height
 * @returns {LayerInputs}
 */
export function layerInputs(layer, images, width, height) {
  const geometry = layerGeometry(layer, images); // validates the shape and depth channels
  const shape = geometry.shape;
  const count = shape.rows * shape.cols;
  const decoded = new Float32Array(count * 4);
  for (let i = 0; i < count; i += 1) {
    const alpha = shape.alpha[i];
    decoded[4 * i] = alpha * shape.field[2 * i];
    decoded[4 * i + 1] = alpha * shape.field[2 * i + 1];
    decoded[4 * i + 2] = alpha;
    decoded[4 * i + 3] = alpha * shape.thickness[i];
  }
  /** @type {Object<string, Texels>} */
  const uploads = { shape: { rows: shape.rows, cols: shape.cols, data: decoded } };
  if (geometry.depth) {
    const { rows, cols, data } = geometry.depth;
    const depth = new Float32Array(rows * cols * 4);
    for (let i = 0; i < rows * cols; i += 1) depth[4 * i] = data[i];
    uploads.depth = { rows, cols, data: depth };
  }
  for (const kind of ['dark', 'light', 'albedo', 'specular', 'transparency']) {
    const made = channel(layer, images, kind);
    if (made) uploads[kind] = made;
  }
  const mode = 'dark' in uploads ? 0 : 'albedo' in uploads ? 1 : 2;
  const m = geometry.toLocal;
  const [cx, cy] = geometry.centre;
  const uniforms = {
    u_to_local_x: [m[0][0], m[0][1], m[0][2]],
    u_to_local_y: [m[1][0], m[1][1], m[1][2]],
    u_vectors_x: [geometry.vectors[0][0], geometry.vectors[0][1]],
    u_vectors_y: [geometry.vectors[1][0], geometry.vectors[1][1]],
    u_size_px: geometry.sizePx,
    u_has_depth: geometry.depth ? 1 : 0,
    u_z: layer.z,
    u_tilt: [layer.tilt[0], layer.tilt[1]],
    u_centre: [cx, cy],
  };
  return { layer, geometry, images: uploads, uniforms, paintMode: mode,
    covered: coveredRect(geometry, width, height) };
}

/**
 * [x, y, w, h]: the canvas pixels a layer's shape map can cover: its image rectangle, one
 * local pixel wider each way for the bilinear rim, mapped onto the canvas (toCanvas) and
 * clipped to it (uniforms.py covered_rect).
 * @param {import('./scene/geometry.js').LayerGeometry} geometry
 * @param {number} width @param {number} height @returns {[number, number, number, number]}
 */
export function coveredRect(geometry, width, height) {
  const { rows, cols } = geometry.shape;
  const m = geometry.toCanvas;
  const xs = [];
  const ys = [];
  for (const v of [-1.0, rows + 1.0]) {
    for (const u of [-1.0, cols + 1.0]) {
      xs.push(m[0][0] * u + m[0][1] * v + m[0][2]);
      ys.push(m[1][0] * u + m[1][1] * v + m[1][2]);
    }
  }
  const x0 = Math.max(0, Math.floor(Math.min(...xs)));
  const y0 = Math.max(0, Math.floor(Math.min(...ys)));
  const x1 = Math.min(width, Math.ceil(Math.max(...xs)));
  const y1 = Math.min(height, Math.ceil(Math.max(...ys)));
  return [x0, y0, Math.max(0, x1 - x0), Math.max(0, y1 - y0)];
}

/**
 * `values` padded with `fill` to a uniform array's `length`.
 * @template T @param {T[]} values @param {number} length @param {T} fill @returns {T[]}
 */
export function padded(values, length, fill) {
  const out = values.slice();
  while (out.length < length) out.push(fill);
  return out;
}
