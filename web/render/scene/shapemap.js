// @ts-check
/**
 * Shape maps: RGBA images that hold a 2D vector field, a thickness and a domain; mirrors
 * server/scene/shapemap.py (decode_shape_map, gl_to_scene, shading_normals).
 *
 * Encoding (DESIGN.md §1): ``r = (N0 + 1)/2``, ``g = (N1 + 1)/2``, ``b = T``, ``a`` =
 * domain, with ``(N0, N1)`` in the OpenGL normal-map convention (N1 toward *up*). In the
 * scene frame y points down, so the scene field is ``(N0, −N1)``: that flip lives in
 * decodeShapeMap here, as in gl_to_scene there.
 */

import { checkImage, toUnit } from './validate.js';
import { clip, floatRepr, repr } from './numeric.js';

/** @typedef {import('./validate.js').Image} Image */
/** @typedef {'normal_gl' | 'normal_dx' | 'painted_lit_left'} Convention */
/** @typedef {'thickness' | 'nz_signed' | 'nz_unsigned'} BlueMode */

/** @type {readonly Convention[]} */
export const CONVENTIONS = ['normal_gl', 'normal_dx', 'painted_lit_left'];
/** @type {readonly BlueMode[]} */
export const BLUE_MODES = ['thickness', 'nz_signed', 'nz_unsigned'];

/**
 * A decoded shape map (Python's ShapeField), float64 arrays over the image's rows × cols.
 *
 * @typedef {object} ShapeField
 * @property {number} rows
 * @property {number} cols
 * @property {Float64Array} field rows·cols·2: the field N in the scene frame (x right, y down)
 * @property {Float64Array} alpha rows·cols: the domain channel in [0, 1]
 * @property {Float64Array} thickness rows·cols: T in [0, 1]
 */

/**
 * ``2c − 1`` of one channel, with the two integer codes nearest the middle decoded as
 * exactly 0 (``_signed``): an 8-bit channel cannot hold 0.5, so 127 and 128 both mean
 * "no tilt" (else a flat painted area integrates into a slope of 1/255 per pixel).
 *
 * @param {number} unit the channel in [0, 1]
 * @param {number} raw the stored value
 * @param {number} top the largest code (255, 65535), or 0 for float images (no dead zone)
 * @returns {number}
 */
function signed(unit, raw, top) {
  const value = 2.0 * unit - 1.0;
  return top > 0 && Math.abs(2 * raw - top) <= 1 ? 0.0 : value;
}

/**
 * Decode a shape-map image into field, thickness and domain (``decode_shape_map``).
 *
 * @param {Image} image RGB or RGBA: Uint8Array, Uint16Array or floats in [0, 1]; without
 *   alpha the whole image is the domain
 * @param {Convention} [convention] ``normal_dx`` has green flipped (N1 toward down);
 *   ``painted_lit_left`` is the paper's painting convention (red = light from the left),
 *   so red is flipped
 * @param {BlueMode} [blue] the meaning of blue; for ``nz_*`` (n_z stored as ``(nz+1)/2``
 *   or ``nz``) the thickness is ``clip(nz, 0, 1)``
 * @returns {ShapeField}
 */
export function decodeShapeMap(image, convention = 'normal_gl', blue = 'thickness') {
  const rgba = checkImage(image, { name: 'rgba', channels: [3, 4] });
  if (!CONVENTIONS.includes(convention)) {
    throw new Error(`convention: expected one of ${CONVENTIONS.join(', ')}, got ${repr(convention)}`);
  }
  if (!BLUE_MODES.includes(blue)) {
    throw new Error(`blue: expected one of ${BLUE_MODES.join(', ')}, got ${repr(blue)}`);
  }
  const unit = toUnit(rgba);
  const raw = rgba.data;
  const top = raw instanceof Uint8Array ? 255 : raw instanceof Uint16Array ? 65535 : 0;
  const { rows, cols, channels } = rgba;
  const pixels = rows * cols;
  const field = new Float64Array(pixels * 2);
  const alpha = new Float64Array(pixels);
  const thickness = new Float64Array(pixels);
  for (let p = 0; p < pixels; p++) {
    const at = p * channels;
    let n0 = signed(unit[at], raw[at], top);
    let n1 = signed(unit[at + 1], raw[at + 1], top);
    if (convention === 'normal_dx') n1 = -n1;
    else if (convention === 'painted_lit_left') n0 = -n0;
    // the one y flip: GL's N1 points up, the scene's y down
    field[2 * p] = n0;
    field[2 * p + 1] = -n1;
    const b = unit[at + 2];
    thickness[p] = blue === 'nz_signed' ? clip(signed(b, raw[at + 2], top), 0.0, 1.0) : b;
    alpha[p] = channels === 4 ? unit[at + 3] : 1.0;
  }
  return { rows, cols, field, alpha, thickness };
}

/**
 * Unit normals ``(sN0, sN1, sqrt(1 − s²|N|²))`` for local shading (``shading_normals``);
 * where ``s²|N|² > 1`` the root is clamped to 0 and the vector normalised.
 *
 * @param {Float64Array} field n·2 interleaved components
 * @param {number} [s] in (0, 1]
 * @returns {Float64Array} n·3 interleaved components
 */
export function shadingNormals(field, s = 1.0) {
  if (!(s > 0.0 && s <= 1.0)) throw new Error(`s: expected a value in (0, 1], got ${floatRepr(s)}`);
  const count = field.length / 2;
  const out = new Float64Array(count * 3);
  for (let p = 0; p < count; p++) {
    const x = s * field[2 * p];
    const y = s * field[2 * p + 1];
    const nz = Math.sqrt(Math.max(0.0, 1.0 - (x * x + y * y)));
    // np.linalg.norm over the last axis: the root of the squares summed in order
    const length = Math.sqrt(x * x + y * y + nz * nz);
    const safe = length > 0.0 ? length : 1.0;
    out[3 * p] = x / safe;
    out[3 * p + 1] = y / safe;
    out[3 * p + 2] = nz / safe;
  }
  return out;
}
