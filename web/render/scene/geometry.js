// @ts-check
/**
 * A layer as the renderer sees it: decoded shape (and depth) channels and the placement's
 * matrices; mirrors server/scene/geometry.py (placement_matrices, vector_matrix, _plane,
 * layer_geometry and LayerGeometry's fields and centre, local).
 *
 * The placement (DESIGN.md §5) maps local image points to the canvas; the field is a
 * vector, so it is rotated and flipped with the layer (and not scaled: slopes are
 * scale-free, heights scale with the layer because they are integrated in canvas pixels).
 * Matrices are nested arrays, ``[[a, b, c], [d, e, f]]``, products summed in numpy's order.
 */

import { checkImage, toUnit } from './validate.js';
import { decodeShapeMap } from './shapemap.js';
import { radians, repr } from './numeric.js';

/** @typedef {import('./validate.js').Image} Image */
/** @typedef {import('./validate.js').Plane} Plane */
/** @typedef {import('./shapemap.js').ShapeField} ShapeField */
/** @typedef {import('./model.js').Layer} Layer */
/** @typedef {import('./model.js').Placement} Placement */
/** @typedef {[[number, number], [number, number]]} Matrix2 */
/** @typedef {[[number, number, number], [number, number, number]]} Affine */

/**
 * What the renderer reads of one layer (Python's LayerGeometry).
 *
 * @typedef {object} LayerGeometry
 * @property {ShapeField} shape
 * @property {Plane | null} depth the depth channel's first channel in [0, 1], or null
 * @property {Affine} toCanvas local → canvas
 * @property {Affine} toLocal canvas → local
 * @property {Matrix2} vectors field vectors local → canvas (rotation times flips)
 * @property {number} sizePx D_layer = max(rows, cols) · scale
 * @property {number} z base depth
 * @property {[number, number]} tilt slope of the base plane
 * @property {[number, number]} centre the layer centre on the canvas
 */

/**
 * The (2, 2) map of field vectors local → canvas: rotation times flips (``vector_matrix``).
 *
 * @param {Placement} placement
 * @returns {Matrix2}
 */
export function vectorMatrix(placement) {
  const theta = radians(placement.rotation_deg);
  const [c, s] = [Math.cos(theta), Math.sin(theta)];
  /** @type {Matrix2} */
  const rot = [[c, -s], [s, c]];
  const fx = placement.flip_x ? -1.0 : 1.0;
  const fy = placement.flip_y ? -1.0 : 1.0;
  // rot @ diag(fx, fy), with the zero terms of the product kept (they decide signed zeros)
  return [
    [rot[0][0] * fx + rot[0][1] * 0.0, rot[0][0] * 0.0 + rot[0][1] * fy],
    [rot[1][0] * fx + rot[1][1] * 0.0, rot[1][0] * 0.0 + rot[1][1] * fy],
  ];
}

/**
 * Affine maps local → canvas and canvas → local (``placement_matrices``):
 * ``P = (x, y) + c + R·scale·F·(u − c)`` with ``c = (cols/2, rows/2)``. The inverse is the
 * exact 2×2 formula (numpy's LU-based inv can differ from it in the last bit).
 *
 * @param {Placement} placement
 * @param {number} rows
 * @param {number} cols
 * @returns {{forward: Affine, backward: Affine}}
 */
export function placementMatrices(placement, rows, cols) {
  const v = vectorMatrix(placement);
  const k = placement.scale;
  const [a, b, c, d] = [k * v[0][0], k * v[0][1], k * v[1][0], k * v[1][1]];
  const [cx, cy] = [cols / 2.0, rows / 2.0];
  const ox = placement.x + cx - (a * cx + b * cy);
  const oy = placement.y + cy - (c * cx + d * cy);
  const det = a * d - b * c;
  const [ia, ib, ic, id] = [d / det, -b / det, -c / det, a / det];
  return {
    forward: [[a, b, ox], [c, d, oy]],
    // (−inverse) @ offset, negated before the product as numpy does
    backward: [[ia, ib, -ia * ox + -ib * oy], [ic, id, -ic * ox + -id * oy]],
  };
}

/**
 * The first channel of a grey or colour image as float64 in [0, 1] (``_plane``).
 *
 * @param {Image} image
 * @param {string} name
 * @returns {Plane}
 */
export function plane(image, name) {
  const checked = checkImage(image, { name, channels: [1, 2, 3, 4], allowGray: true });
  const unit = toUnit(checked);
  const { rows, cols, channels } = checked;
  if (channels === 1) return { rows, cols, data: unit };
  const data = new Float64Array(rows * cols);
  for (let p = 0; p < data.length; p++) data[p] = unit[p * channels];
  return { rows, cols, data };
}

/**
 * Canvas point → local shape-map point (``LayerGeometry.local``).
 *
 * @param {LayerGeometry} geometry
 * @param {number} x
 * @param {number} y
 * @returns {[number, number]}
 */
export function local(geometry, x, y) {
  const m = geometry.toLocal;
  return [m[0][0] * x + m[0][1] * y + m[0][2], m[1][0] * x + m[1][1] * y + m[1][2]];
}

/**
 * Decode a layer's shape (and depth) channels and its placement (``layer_geometry``).
 *
 * @param {Layer} layer
 * @param {Map<string, Image>} images the image table, by key
 * @returns {LayerGeometry}
 */
export function layerGeometry(layer, images) {
  const shapeKey = layer.channels.shape;
  const shapeImage = images.get(shapeKey);
  if (shapeImage === undefined) throw new Error(`layer ${repr(layer.id)}: shape image ${repr(shapeKey)} is missing`);
  /** @type {ShapeField} */
  let shape;
  try {
    shape = decodeShapeMap(shapeImage, layer.shape_import.convention, layer.shape_import.blue);
  } catch (error) {
    const message = error instanceof Error ? error.message : String(error);
    throw new Error(`layer ${repr(layer.id)} channel 'shape': ${message}`, { cause: error });
  }
  const { rows, cols } = shape;
  let depth = null;
  const depthKey = layer.channels.depth;
  if (depthKey !== undefined) {
    const depthImage = images.get(depthKey);
    if (depthImage === undefined) throw new Error(`layer ${repr(layer.id)}: depth image ${repr(depthKey)} is missing`);
    depth = plane(depthImage, `layer ${repr(layer.id)} channel 'depth'`);
  }
  const { forward, backward } = placementMatrices(layer.placement, rows, cols);
  const [cx, cy] = [cols / 2.0, rows / 2.0];
  return {
    shape,
    depth,
    toCanvas: forward,
    toLocal: backward,
    vectors: vectorMatrix(layer.placement),
    sizePx: Math.max(rows, cols) * layer.placement.scale,
    z: layer.z,
    tilt: [layer.tilt[0], layer.tilt[1]],
    // to_canvas @ (cx, cy, 1)
    centre: [forward[0][0] * cx + forward[0][1] * cy + forward[0][2] * 1.0, forward[1][0] * cx + forward[1][1] * cy + forward[1][2] * 1.0],
  };
}
