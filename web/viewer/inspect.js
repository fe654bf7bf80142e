// @ts-check
// Inspection views of <mock3d-viewer> (its `inspect` attribute): what the renderer computed,
// painted into a 2D canvas in place of the relit frame. The pixel work is pure
// (`inspectionPixels`, `arrowLayout`, `arrowShape`, `rampColor`: tested under Node); only
// `drawInspection` touches a canvas.
//
// Inputs are the passes of the last full frame, as `viewer.passes()` reads them back: per
// layer (visible layers, back to front) canvas-frame RGBA float images, row 0 = top:
// prepared = (field x, field y, alpha, base) in the scene frame (y down), heights[light][layer]
// = (F0, F1, alpha, domain), visibility = lights 0..3, ao in r. Where layers overlap, the
// frontmost layer whose domain covers a texel is shown (list order, not per-pixel depth).

/** @typedef {{rows: number, cols: number, data: Float32Array}} Texels RGBA, row-major */
/**
 * @typedef {object} Passes
 * @property {Texels[]} prepared per layer
 * @property {Texels[][]} heights per light, per layer
 * @property {Texels[]} visibility per layer
 * @property {Texels[]} ao per layer
 */
/** @typedef {import('../render/scene/validate.js').Image} Image a decoded channel */
/** @typedef {{id: string, channels: Object<string, Image>}} LayerImages channels as decoded */
/**
 * A layer as the renderer set it up (web/render/uniforms.js LayerInputs): its channels as
 * RGBA float texels, the shape map decoded to (αN0, αN1, α, αT) in the scene frame.
 * @typedef {{layer: {id: string}, images: Object<string, Texels>}} LayerTexels
 */
/**
 * @typedef {object} InspectData
 * @property {Passes | null} passes null before the first full frame
 * @property {ReadonlyArray<LayerImages | LayerTexels>} layers every layer's channels (for
 *   `channel:` modes), decoded PNGs or the renderer's texels
 * @property {{width: number, height: number}} canvas the size to paint, in canvas pixels
 * @property {number | ReadonlyArray<number>} selected the selected light(s); the first is shown
 * @property {number} [spacing] between arrows, canvas pixels (default 16 CSS pixels' worth)
 */
/** @typedef {{rows: number, cols: number, rgba: Uint8ClampedArray}} Pixels row 0 = top */
/**
 * @typedef {{mode: 'none' | 'field' | 'arrows' | 'heights' | 'shadows' | 'ao'}
 *   | {mode: 'channel', layer: string, kind: string}} Mode
 */

/** the modes besides `channel:LAYER_ID:KIND` */
export const INSPECT_MODES = /** @type {const} */ (['none', 'field', 'arrows', 'heights', 'shadows', 'ao']);
export const ARROW_SPACING = 16;
/** viridis at 9 even steps (matplotlib's): perceptually even, readable in grey and by most
 * colour-blind readers */
const VIRIDIS = [
  [68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
  [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37],
];

/**
 * A mode from the attribute's text, or null where it names none.
 * @param {unknown} text @returns {Mode | null}
 */
export function parseInspectMode(text) {
  if (text === null || text === undefined || text === '') return { mode: 'none' };
  if (typeof text !== 'string') return null;
  const simple = INSPECT_MODES.find((m) => m === text);
  if (simple !== undefined) return { mode: simple };
  const parts = text.split(':');
  if (parts.length === 3 && parts[0] === 'channel' && parts[1] !== '' && parts[2] !== '') {
    return { mode: 'channel', layer: parts[1], kind: parts[2] };
  }
  return null;
}

/**
 * The perceptual ramp at `t` in [0, 1] (clamped; NaN gives the low end), as RGB bytes.
 * @param {number} t @returns {[number, number, number]}
 */
export function rampColor(t) {
  const x = Number.isFinite(t) ? Math.min(Math.max(t, 0), 1) * (VIRIDIS.length - 1) : 0;
  const i = Math.min(Math.floor(x), VIRIDIS.length - 2);
  const f = x - i;
  const [a, b] = [VIRIDIS[i], VIRIDIS[i + 1]];
  return /** @type {[number, number, number]} */ ([0, 1, 2].map((c) => Math.round(a[c] + (b[c] - a[c]) * f)));
}

/**
 * Centres of an even grid of arrows over a `width` × `height` canvas, `spacing` apart, the
 * grid centred (equal margins), row by row from the top left.
 * @param {number} width @param {number} height @param {number} [spacing]
 * @returns {Array<{x: number, y: number}>}
 */
export function arrowLayout(width, height, spacing = ARROW_SPACING) {
  if (!(spacing > 0) || !(width > 0) || !(height > 0)) return [];
  const axis = (/** @type {number} */ size) => {
    const count = Math.floor(size / spacing);
    const start = (size - count * spacing) / 2 + spacing / 2;
    return Array.from({ length: count }, (_, k) => start + k * spacing);
  };
  const xs = axis(width);
  return axis(height).flatMap((y) => xs.map((x) => ({ x, y })));
}

/**
 * The strokes of one arrow at (x, y) for the field (fx, fy) (scene frame, y down, as the
 * canvas): a shaft centred on the point, 0.85 spacing long per unit of |N| (|N| ≥ 1 gives
 * the full 0.85), and two head strokes at ±150° from its direction. A field shorter than
 * 0.05 draws nothing (null): flat regions stay clear.
 * @param {number} x @param {number} y @param {number} fx @param {number} fy
 * @param {number} [spacing]
 * @returns {{tail: [number, number], tip: [number, number], head: Array<[number, number]>} | null}
 */
export function arrowShape(x, y, fx, fy, spacing = ARROW_SPACING) {
  const magnitude = Math.hypot(fx, fy);
  if (!(magnitude >= 0.05)) return null;
  const length = 0.85 * spacing * Math.min(magnitude, 1);
  const [ux, uy] = [fx / magnitude, fy / magnitude];
  /** @type {[number, number]} */
  const tip = [x + ux * length / 2, y + uy * length / 2];
  const headLength = Math.min(Math.max(0.4 * length, 0.2 * spacing), length);
  const head = [150, -150].map((deg) => {
    const [c, s] = [Math.cos(deg * Math.PI / 180), Math.sin(deg * Math.PI / 180)];
    return /** @type {[number, number]} */ ([tip[0] + (ux * c - uy * s) * headLength,
      tip[1] + (ux * s + uy * c) * headLength]);
  });
  return { tail: [x - ux * length / 2, y - uy * length / 2], tip, head };
}

/**
 * The frontmost layer covering each texel: the index into `images` of the last one whose
 * channel `channel` is ≥ 0.5 there, or -1.
 * @param {ReadonlyArray<Texels>} images @param {number} channel @returns {Int32Array}
 */
export function frontLayers(images, channel) {
  const count = images.length === 0 ? 0 : images[0].rows * images[0].cols;
  const front = new Int32Array(count).fill(-1);
  images.forEach((image, layer) => {
    for (let i = 0; i < count; i += 1) if (image.data[4 * i + channel] >= 0.5) front[i] = layer;
  });
  return front;
}

/**
 * The least and greatest F0 of the texels `front` covers, or null where it covers none.
 * @param {ReadonlyArray<Texels>} heights one light's, per layer @param {Int32Array} front
 * @returns {{min: number, max: number} | null}
 */
export function heightRange(heights, front) {
  let [min, max] = [Infinity, -Infinity];
  front.forEach((layer, i) => {
    if (layer < 0) return;
    const f0 = heights[layer].data[4 * i];
    if (Number.isFinite(f0)) [min, max] = [Math.min(min, f0), Math.max(max, f0)];
  });
  return min <= max ? { min, max } : null;
}

/** @param {number} v a value in [0, 1] @returns {number} a byte */
const byte = (v) => Math.round(Math.min(Math.max(v, 0), 1) * 255);

/**
 * A layer's channel image as RGBA bytes: grey, grey + alpha, RGB or RGBA; 8-bit codes,
 * 16-bit codes or floats in [0, 1].
 * @param {Image} image @returns {Pixels}
 */
export function channelPixels(image) {
  const { rows, cols, channels, data } = image;
  const scale = data instanceof Uint8Array ? 255 : data instanceof Uint16Array ? 65535 : 1;
  const rgba = new Uint8ClampedArray(rows * cols * 4);
  for (let i = 0; i < rows * cols; i += 1) {
    const at = (/** @type {number} */ c) => byte(data[i * channels + c] / scale);
    const grey = channels < 3;
    rgba.set([at(0), grey ? at(0) : at(1), grey ? at(0) : at(2),
      channels === 2 ? at(1) : channels === 4 ? at(3) : 255], 4 * i);
  }
  return { rows, cols, rgba };
}

/**
 * Layer `id`'s channel `kind` as an image, from either form of `layers`; a decoded shape map
 * goes back to its stored encoding (r = (N0 + 1) / 2, g = (N1 + 1) / 2 with N1 up, b = T,
 * a = α) so that both forms show the same picture.
 * @param {ReadonlyArray<LayerImages | LayerTexels>} layers @param {string} id
 * @param {string} kind @returns {Image | undefined}
 */
export function channelImage(layers, id, kind) {
  for (const item of layers) {
    if ('channels' in item) {
      if (item.id === id) return item.channels[kind];
      continue;
    }
    if (item.layer.id !== id) continue;
    const texels = item.images[kind];
    if (texels === undefined) return undefined;
    const { rows, cols } = texels;
    if (kind !== 'shape') return { rows, cols, channels: 4, data: texels.data };
    const data = new Float32Array(rows * cols * 4);
    for (let i = 0; i < rows * cols; i += 1) {
      const [n0, n1, alpha, thick] = texels.data.subarray(4 * i, 4 * i + 4);
      if (alpha > 0) data.set([(n0 / alpha + 1) / 2, (1 - n1 / alpha) / 2, thick / alpha, alpha], 4 * i);
    }
    return { rows, cols, channels: 4, data };
  }
  return undefined;
}

/**
 * The pixels of a pass-based view (`field`, `arrows`' background, `heights`, `shadows`,
 * `ao`) at the passes' resolution, transparent outside every layer's domain; null where
 * the passes are missing (no full frame yet, or no such light).
 * @param {'field' | 'arrows' | 'heights' | 'shadows' | 'ao'} mode
 * @param {Passes | null} passes @param {number} light the light shown
 * @returns {{pixels: Pixels, caption: string} | null}
 */
export function inspectionPixels(mode, passes, light) {
  if (passes === null || passes.prepared.length === 0) return null;
  const { rows, cols } = passes.prepared[0];
  const rgba = new Uint8ClampedArray(rows * cols * 4);
  const heights = mode === 'heights' ? passes.heights[light] : undefined;
  if (mode === 'heights' && heights === undefined) return null;
  if (mode === 'shadows' && !(light >= 0 && light < 4)) return null;
  const front = heights !== undefined ? frontLayers(heights, 3) : frontLayers(passes.prepared, 2);
  const range = heights !== undefined ? heightRange(heights, front) : null;
  front.forEach((layer, i) => {
    if (layer < 0) return;
    const k = 4 * i;
    if (heights !== undefined && range !== null) {
      const t = range.max > range.min ? (heights[layer].data[k] - range.min) / (range.max - range.min) : 0.5;
      rgba.set([...rampColor(t), 255], k);
    } else if (mode === 'shadows' || mode === 'ao') {
      const value = mode === 'ao' ? passes.ao[layer].data[k] : passes.visibility[layer].data[k + light];
      const g = byte(value);
      rgba.set([g, g, g, 255], k);
    } else {
      // the field as a shape map draws it: r = (N0 + 1) / 2, g = (N1 + 1) / 2 with N1 up
      const data = passes.prepared[layer].data;
      rgba.set([byte((data[k] + 1) / 2), byte((1 - data[k + 1]) / 2), 0, 255], k);
    }
  });
  const captions = {
    field: 'field: red = N0 (right), green = N1 (up)',
    arrows: 'field: arrows along N, over its colours',
    heights: range === null ? `heights of light ${light + 1}: none`
      : `heights of light ${light + 1}: F0 ${range.min.toFixed(1)} to ${range.max.toFixed(1)} px`,
    shadows: `shadow mask of light ${light + 1}: white lit, black shadowed`,
    ao: 'ambient occlusion: white open, black occluded',
  };
  return { pixels: { rows, cols, rgba }, caption: captions[mode] };
}

/**
 * A canvas holding `pixels` (an OffscreenCanvas where there is one), to scale from.
 * @param {Pixels} pixels @returns {CanvasImageSource}
 */
function pixelCanvas({ rows, cols, rgba }) {
  const canvas = typeof OffscreenCanvas === 'function'
    ? new OffscreenCanvas(cols, rows)
    : Object.assign(document.createElement('canvas'), { width: cols, height: rows });
  const context = /** @type {CanvasRenderingContext2D | OffscreenCanvasRenderingContext2D} */ (canvas.getContext('2d'));
  context.putImageData(new ImageData(new Uint8ClampedArray(rgba), cols, rows), 0, 0);
  return canvas;
}

/**
 * Canvas pixels per CSS pixel of `ctx`'s canvas where it is on screen (else 1), so that
 * arrows and squares keep their size on screen at any devicePixelRatio.
 * @param {CanvasRenderingContext2D} ctx @param {number} width @returns {number}
 */
function pixelsPerCssPixel(ctx, width) {
  const shown = typeof HTMLCanvasElement === 'function' && ctx.canvas instanceof HTMLCanvasElement
    ? ctx.canvas.clientWidth : 0;
  return shown > 0 ? width / shown : 1;
}

/**
 * A grey checkerboard over the whole canvas: what shows through a channel's transparency.
 * @param {CanvasRenderingContext2D} ctx @param {number} width @param {number} height
 * @param {number} square side, canvas pixels
 */
function drawCheckerboard(ctx, width, height, square) {
  ctx.fillStyle = '#d6d6d6';
  ctx.fillRect(0, 0, width, height);
  ctx.fillStyle = '#f2f2f2';
  for (let row = 0; row * square < height; row += 1) {
    for (let col = row % 2; col * square < width; col += 2) ctx.fillRect(col * square, row * square, square, square);
  }
}

/**
 * Arrows of the field over `ctx`, sampled at each grid point from the frontmost layer.
 * @param {CanvasRenderingContext2D} ctx @param {Passes} passes
 * @param {{width: number, height: number}} size @param {number} spacing @param {number} scale
 *   canvas pixels per CSS pixel (line widths)
 */
function drawArrows(ctx, passes, size, spacing, scale) {
  const { rows, cols } = passes.prepared[0];
  const front = frontLayers(passes.prepared, 2);
  ctx.save();
  ctx.lineCap = 'round';
  for (const [style, width] of /** @type {const} */ ([['rgba(0,0,0,0.7)', 3], ['#fff', 1.25]])) {
    ctx.strokeStyle = style;
    ctx.lineWidth = width * scale;
    ctx.beginPath();
    for (const { x, y } of arrowLayout(size.width, size.height, spacing)) {
      const i = Math.floor(y * rows / size.height) * cols + Math.floor(x * cols / size.width);
      if (front[i] < 0) continue;
      const data = passes.prepared[front[i]].data;
      const arrow = arrowShape(x, y, data[4 * i], data[4 * i + 1], spacing);
      if (arrow === null) continue;
      ctx.moveTo(...arrow.tail);
      ctx.lineTo(...arrow.tip);
      for (const end of arrow.head) {
        ctx.moveTo(...arrow.tip);
        ctx.lineTo(...end);
      }
    }
    ctx.stroke();
  }
  ctx.restore();
}

/**
 * Paints the inspection view `mode` over the whole of `ctx`'s canvas (cleared first) and
 * returns a one-line caption for it ('' for `none`; a reason where there is nothing to show).
 * @param {CanvasRenderingContext2D} ctx
 * @param {string} mode an `inspect` value: one of INSPECT_MODES or `channel:LAYER_ID:KIND`
 * @param {InspectData} data
 * @returns {string}
 */
export function drawInspection(ctx, mode, data) {
  const { width, height } = data.canvas;
  ctx.clearRect(0, 0, width, height);
  const parsed = parseInspectMode(mode);
  if (parsed === null) return `unknown inspection view ${JSON.stringify(mode)}`;
  if (parsed.mode === 'none') return '';
  const scale = pixelsPerCssPixel(ctx, width);
  ctx.save();
  ctx.imageSmoothingEnabled = false;  // texels stay texels: this is for looking closely
  try {
    if (parsed.mode === 'channel') {
      const { layer, kind } = parsed;
      const image = channelImage(data.layers, layer, kind);
      if (image === undefined) return `layer ${layer} has no ${kind} channel`;
      // the channel as stored, fitted into the canvas (its own pixels, not placed)
      const fit = Math.min(width / image.cols, height / image.rows);
      const [w, h] = [image.cols * fit, image.rows * fit];
      drawCheckerboard(ctx, width, height, 8 * scale);
      ctx.drawImage(pixelCanvas(channelPixels(image)), (width - w) / 2, (height - h) / 2, w, h);
      return `layer ${layer}, channel ${kind} (${image.cols}×${image.rows}, as stored)`;
    }
    const light = typeof data.selected === 'number' ? data.selected : (data.selected[0] ?? 0);
    const view = inspectionPixels(parsed.mode, data.passes, light);
    if (view === null || data.passes === null) return 'nothing to inspect yet: waiting for a full frame';
    ctx.drawImage(pixelCanvas(view.pixels), 0, 0, width, height);
    if (parsed.mode === 'arrows') {
      drawArrows(ctx, data.passes, data.canvas, data.spacing ?? ARROW_SPACING * scale, scale);
    }
    return view.caption;
  } finally {
    ctx.restore();
  }
}
