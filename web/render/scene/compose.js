// @ts-check
/**
 * The document-level images of compositing (DESIGN.md §4); mirrors server/scene/compose.py
 * (rgb_plane, stretched, background_plane, environment_pyramid, unpremultiply). The
 * compositing itself runs on the GPU.
 */

import { checkImage, toUnit } from './validate.js';
import { bilinear, mipPyramid } from './sampling.js';
import { clip, repr } from './numeric.js';

/** @typedef {import('./validate.js').Image} Image */
/** @typedef {import('./validate.js').FloatImage} FloatImage */
/** @typedef {import('./model.js').Document} Document */

/**
 * Any grey/RGB/RGBA image as float64 RGB in [0, 1], alpha dropped (``rgb_plane``).
 *
 * @param {Image} image
 * @param {string} name for messages
 * @returns {FloatImage} 3 channels
 */
export function rgbPlane(image, name) {
  const checked = checkImage(image, { name, channels: [1, 2, 3, 4], allowGray: true });
  const unit = toUnit(checked);
  const { rows, cols, channels } = checked;
  const data = new Float64Array(rows * cols * 3);
  for (let p = 0; p < rows * cols; p++) {
    if (channels < 3) data.fill(unit[p * channels], 3 * p, 3 * p + 3);
    else data.set(unit.subarray(p * channels, p * channels + 3), 3 * p);
  }
  return { rows, cols, channels: 3, data };
}

/**
 * Resample an image bilinearly so that it spans a ``width × height`` canvas (``stretched``).
 *
 * @param {FloatImage} image
 * @param {number} width
 * @param {number} height
 * @returns {FloatImage}
 */
export function stretched(image, width, height) {
  const { rows, cols } = image;
  const xs = new Float64Array(width * height);
  const ys = new Float64Array(width * height);
  for (let i = 0; i < height; i++) {
    for (let j = 0; j < width; j++) {
      xs[i * width + j] = ((j + 0.5) * cols) / width;
      ys[i * width + j] = ((i + 0.5) * rows) / height;
    }
  }
  return { rows: height, cols: width, channels: image.channels, data: bilinear(image, xs, ys) };
}

/**
 * The premultiplied RGBA background over the canvas (``background_plane``): the colour,
 * or the image stretched over the canvas (opaque unless it has 4 channels).
 *
 * @param {Document} document
 * @param {Map<string, Image>} images
 * @returns {FloatImage} canvas height × width × 4
 */
export function backgroundPlane(document, images) {
  const { width, height } = document.canvas;
  const key = document.background.image;
  /** @type {Float64Array} */
  let rgba;
  if (key === null) {
    rgba = new Float64Array(width * height * 4);
    for (let p = 0; p < width * height; p++) rgba.set(document.background.color, 4 * p);
  } else {
    const image = images.get(key);
    if (image === undefined) throw new Error(`background: image ${repr(key)} is missing`);
    const checked = checkImage(image, { name: 'background image', channels: [1, 2, 3, 4], allowGray: true });
    if (checked.channels === 4) {
      rgba = stretched({ rows: checked.rows, cols: checked.cols, channels: 4, data: toUnit(checked) }, width, height).data;
    } else {
      const rgb = stretched(rgbPlane(image, 'background image'), width, height).data;
      rgba = new Float64Array(width * height * 4);
      for (let p = 0; p < width * height; p++) {
        rgba.set(rgb.subarray(3 * p, 3 * p + 3), 4 * p);
        rgba[4 * p + 3] = 1.0;
      }
    }
  }
  for (let p = 0; p < width * height; p++) {
    for (let k = 0; k < 3; k++) rgba[4 * p + k] *= rgba[4 * p + 3];
  }
  return { rows: height, cols: width, channels: 4, data: rgba };
}

/**
 * Mip chain of the environment image EI, a single texel for a plain colour
 * (``environment_pyramid``).
 *
 * @param {Document} document
 * @param {Map<string, Image>} images
 * @returns {FloatImage[]} level 0 first, RGB
 */
export function environmentPyramid(document, images) {
  const key = document.environment.image;
  if (key === null) return [{ rows: 1, cols: 1, channels: 3, data: Float64Array.from(document.environment.color) }];
  const image = images.get(key);
  if (image === undefined) throw new Error(`environment: image ${repr(key)} is missing`);
  return mipPyramid(rgbPlane(image, 'environment image'));
}

/**
 * Premultiplied RGBA → straight RGBA, clipped to [0, 1] (colour 0 where alpha is 0)
 * (``unpremultiply``). A float32 readback may be passed as it is: its values are read as
 * float64, as Python's ``astype(np.float64)`` reads them.
 *
 * @param {{rows: number, cols: number, data: Float64Array | Float32Array}} rgba 4 channels
 * @returns {FloatImage}
 */
export function unpremultiply(rgba) {
  const { rows, cols, data } = rgba;
  const out = new Float64Array(data.length);
  for (let p = 0; p < rows * cols; p++) {
    const alpha = data[4 * p + 3];
    for (let k = 0; k < 3; k++) out[4 * p + k] = clip(alpha > 0.0 ? data[4 * p + k] / alpha : 0.0, 0.0, 1.0);
    out[4 * p + 3] = clip(alpha, 0.0, 1.0);
  }
  return { rows, cols, channels: 4, data: out };
}
