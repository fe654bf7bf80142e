// @ts-check
/**
 * Argument checks shared by the scene functions; mirrors server/scene/_validate.py
 * (check_image, to_unit). Each check throws an Error naming the argument, so a bad image
 * is reported where it enters.
 *
 * Images are ``{rows, cols, channels, data}``: row-major, row 0 = top, channels
 * interleaved (1 grey, 2 grey+alpha, 3 RGB, 4 RGBA). A Python ``(rows, cols)`` array is
 * ``channels: 1`` here; the two are not told apart.
 */

import { repr } from './numeric.js';

/**
 * @typedef {Uint8Array | Uint16Array | Float32Array | Float64Array} ImageData
 * What an image may hold: integer codes or floats in [0, 1].
 */

/**
 * @typedef {object} Image
 * @property {number} rows
 * @property {number} cols
 * @property {number} channels 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA
 * @property {ImageData} data rows·cols·channels values, row-major, interleaved
 */

/**
 * @typedef {object} FloatImage
 * @property {number} rows
 * @property {number} cols
 * @property {number} channels
 * @property {Float64Array} data rows·cols·channels values, row-major, interleaved
 */

/**
 * @typedef {object} Plane
 * @property {number} rows
 * @property {number} cols
 * @property {Float64Array} data rows·cols values, row-major (a Python (rows, cols) array)
 */

/**
 * The shape as numpy prints it: ``(rows, cols)`` for grey, ``(rows, cols, ch)`` otherwise.
 *
 * @param {{rows: number, cols: number, channels: number}} image
 * @returns {string}
 */
export function shapeText(image) {
  return image.channels === 1
    ? `(${image.rows}, ${image.cols})`
    : `(${image.rows}, ${image.cols}, ${image.channels})`;
}

/**
 * @param {unknown} data
 * @returns {data is ImageData}
 */
function isImageData(data) {
  return (
    data instanceof Uint8Array ||
    data instanceof Uint16Array ||
    data instanceof Float32Array ||
    data instanceof Float64Array
  );
}

/**
 * Check an image and return it (not copied); mirrors ``check_image``.
 *
 * @param {unknown} image
 * @param {object} options
 * @param {string} options.name argument name used in messages
 * @param {readonly number[]} [options.channels] allowed channel counts (beyond grey)
 * @param {boolean} [options.allowGray] whether a grey (1-channel) image is accepted
 * @returns {Image}
 */
export function checkImage(image, { name, channels, allowGray = false }) {
  if (typeof image !== 'object' || image === null || !('data' in image)) {
    throw new Error(`${name}: expected an image {rows, cols, channels, data}, got ${repr(image)}`);
  }
  const { rows, cols, channels: ch, data } = /** @type {Record<string, unknown>} */ (image);
  if (!isImageData(data)) {
    const kind = data === null || data === undefined ? String(data) : data.constructor.name;
    throw new Error(
      `${name}: dtype ${kind} not supported (Uint8Array, Uint16Array, Float32Array, Float64Array)`,
    );
  }
  for (const [field, value] of /** @type {const} */ ([['rows', rows], ['cols', cols], ['channels', ch]])) {
    if (typeof value !== 'number' || !Number.isInteger(value) || value < 0) {
      throw new Error(`${name}: ${field} must be a non-negative integer, got ${repr(value)}`);
    }
  }
  const checked = /** @type {Image} */ (image);
  if (checked.channels === 1 && !allowGray) {
    throw new Error(`${name}: expected (rows, cols, ch), got shape ${shapeText(checked)}`);
  }
  if (checked.channels === 0) {
    throw new Error(`${name}: expected at least one channel, got shape ${shapeText(checked)}`);
  }
  if (checked.rows === 0 || checked.cols === 0) {
    throw new Error(`${name}: image is empty (shape ${shapeText(checked)})`);
  }
  if (channels !== undefined && checked.channels !== 1 && !channels.includes(checked.channels)) {
    throw new Error(`${name}: expected ${channels.join(' or ')} channels, got ${checked.channels}`);
  }
  const size = checked.rows * checked.cols * checked.channels;
  if (data.length !== size) {
    throw new Error(`${name}: data holds ${data.length} values; shape ${shapeText(checked)} needs ${size}`);
  }
  if (data instanceof Float32Array || data instanceof Float64Array) {
    let inRange = true;
    for (let i = 0; i < data.length; i++) {
      const v = data[i];
      if (!Number.isFinite(v)) throw new Error(`${name}: contains NaN or infinite values`);
      if (v < 0.0 || v > 1.0) inRange = false;
    }
    if (!inRange) throw new Error(`${name}: float values must lie in [0, 1]`);
  }
  return checked;
}

/**
 * A new Float64Array in [0, 1]: uint8 / 255, uint16 / 65535, floats as they are (``to_unit``).
 *
 * @param {Image} image
 * @returns {Float64Array}
 */
export function toUnit(image) {
  const { data } = image;
  const out = new Float64Array(data.length);
  if (data instanceof Uint8Array) {
    for (let i = 0; i < data.length; i++) out[i] = data[i] / 255.0;
  } else if (data instanceof Uint16Array) {
    for (let i = 0; i < data.length; i++) out[i] = data[i] / 65535.0;
  } else {
    out.set(data);
  }
  return out;
}
