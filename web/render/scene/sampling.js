// @ts-check
/**
 * Bilinear sampling and mip chains in scene coordinates (float64); mirrors
 * server/scene/sampling.py (bilinear, mip_pyramid).
 *
 * Scene coordinates are pixel units with pixel ``(row, col)`` centred at
 * ``(col + 0.5, row + 0.5)`` (DESIGN.md §1), so an image of ``cols × rows`` spans
 * ``[0, cols] × [0, rows]``.
 */

/** @typedef {import('./validate.js').FloatImage} FloatImage */

/**
 * Sample ``image`` bilinearly at the scene points ``(xs[k], ys[k])`` (``bilinear``): edges
 * clamped, or with ``zeroOutside`` the image surrounded by zeros (a full-alpha image then
 * crosses 0.5 exactly on its border).
 *
 * @param {FloatImage} image
 * @param {ArrayLike<number>} xs
 * @param {ArrayLike<number>} ys
 * @param {{zeroOutside?: boolean}} [options]
 * @returns {Float64Array} xs.length · channels values
 */
export function bilinear(image, xs, ys, { zeroOutside = false } = {}) {
  const { rows, cols, channels, data } = image;
  // zero padding as numpy's pad: one ring of zeros, coordinates shifted by one texel
  const pad = zeroOutside ? 1 : 0;
  const [prows, pcols] = [rows + 2 * pad, cols + 2 * pad];
  /**
   * @param {number} i
   * @param {number} j
   * @param {number} k
   * @returns {number}
   */
  const texel = (i, j, k) => {
    const [r, c] = [i - pad, j - pad];
    return r < 0 || r >= rows || c < 0 || c >= cols ? 0.0 : data[(r * cols + c) * channels + k];
  };
  const out = new Float64Array(xs.length * channels);
  for (let p = 0; p < xs.length; p++) {
    const u = xs[p] + pad - 0.5;
    const v = ys[p] + pad - 0.5;
    const j0 = Math.floor(u);
    const i0 = Math.floor(v);
    const fx = u - j0;
    const fy = v - i0;
    const ja = Math.min(Math.max(j0, 0), pcols - 1);
    const jb = Math.min(Math.max(j0 + 1, 0), pcols - 1);
    const ia = Math.min(Math.max(i0, 0), prows - 1);
    const ib = Math.min(Math.max(i0 + 1, 0), prows - 1);
    const w0 = (1 - fx) * (1 - fy);
    const w1 = fx * (1 - fy);
    const w2 = (1 - fx) * fy;
    const w3 = fx * fy;
    for (let k = 0; k < channels; k++) {
      out[p * channels + k] =
        w0 * texel(ia, ja, k) + w1 * texel(ia, jb, k) + w2 * texel(ib, ja, k) + w3 * texel(ib, jb, k);
    }
  }
  return out;
}

/**
 * Box-filtered mip chain of ``image`` (``mip_pyramid``): level 0 first (a copy), down to
 * 1×1. Odd sizes repeat their last row or column before halving, and a side of 1 is
 * doubled, so every texel of a level is the mean of a 2×2 block of the one above — the
 * rule the GPU's chain of the compositing buffer follows too.
 *
 * @param {FloatImage} image
 * @returns {FloatImage[]}
 */
export function mipPyramid(image) {
  const levels = [{ ...image, data: Float64Array.from(image.data) }];
  const { channels } = image;
  for (;;) {
    const { rows, cols, data } = levels[levels.length - 1];
    if (Math.max(rows, cols) <= 1) return levels;
    // after padding to even sizes (and doubling a side of 1) the level is halved
    const [nrows, ncols] = [Math.max(1, Math.ceil(rows / 2)), Math.max(1, Math.ceil(cols / 2))];
    const next = new Float64Array(nrows * ncols * channels);
    /**
     * @param {number} i
     * @param {number} j
     * @param {number} k
     * @returns {number}
     */
    const at = (i, j, k) => data[(Math.min(i, rows - 1) * cols + Math.min(j, cols - 1)) * channels + k];
    for (let i = 0; i < nrows; i++) {
      for (let j = 0; j < ncols; j++) {
        for (let k = 0; k < channels; k++) {
          // (2i, 2j) + (2i+1, 2j) + (2i, 2j+1) + (2i+1, 2j+1), summed in numpy's order
          const sum = at(2 * i, 2 * j, k) + at(2 * i + 1, 2 * j, k) + at(2 * i, 2 * j + 1, k) + at(2 * i + 1, 2 * j + 1, k);
          next[(i * ncols + j) * channels + k] = 0.25 * sum;
        }
      }
    }
    levels.push({ rows: nrows, cols: ncols, channels, data: next });
  }
}
