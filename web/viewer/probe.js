// @ts-check
// What this device can render into, probed at start-up by attaching targets and checking
// the framebuffer status (an extension can be listed and still not complete a framebuffer).
//
// The renderer's targets are RGBA32F (EXT_color_buffer_float), or RGBA16F where float32
// cannot be drawn into (EXT_color_buffer_half_float: iPhones); its band scans and "over"
// paint blend into them (EXT_float_blend for float32), and the merged real-time geometry
// is filtered bilinearly (OES_texture_float_linear for float32; half floats filter anyway).

/**
 * @typedef {{targetFormat: 'rgba32f' | 'rgba16f', maxTexture: number, renderer: string,
 *   notes: string[]}} Capabilities
 */

/** Why a device cannot run the viewer. */
export class UnsupportedError extends Error {
  /** @param {string} message */
  constructor(message) {
    super(message);
    this.name = 'UnsupportedError';
  }
}

/**
 * Whether a framebuffer with one `format` texture attached is complete.
 * @param {WebGL2RenderingContext} gl @param {number} format
 */
function completes(gl, format) {
  const texture = gl.createTexture();
  const fbo = gl.createFramebuffer();
  try {
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texStorage2D(gl.TEXTURE_2D, 1, format, 4, 4);
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
    return gl.checkFramebufferStatus(gl.FRAMEBUFFER) === gl.FRAMEBUFFER_COMPLETE;
  } finally {
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.bindTexture(gl.TEXTURE_2D, null);
    gl.deleteFramebuffer(fbo);
    gl.deleteTexture(texture);
    while (gl.getError() !== gl.NO_ERROR && !gl.isContextLost()) { /* drain the probe's errors */ }
  }
}

/**
 * Probe `gl`; `forceHalf` takes the half-float path even where float32 works (for tests and
 * to measure what the fallback costs). Throws UnsupportedError naming what is missing.
 * @param {WebGL2RenderingContext} gl
 * @param {{forceHalf?: boolean}} [options]
 * @returns {Capabilities}
 */
export function probe(gl, options = {}) {
  /** @type {string[]} */
  const notes = [];
  const float32 = !options.forceHalf && Boolean(gl.getExtension('EXT_color_buffer_float')) &&
    completes(gl, gl.RGBA32F);
  const blend32 = float32 && Boolean(gl.getExtension('EXT_float_blend'));
  const linear32 = float32 && Boolean(gl.getExtension('OES_texture_float_linear'));
  /** @type {'rgba32f' | 'rgba16f'} */
  let targetFormat = 'rgba32f';
  if (!float32 || !blend32 || !linear32) {
    const half = Boolean(gl.getExtension('EXT_color_buffer_half_float')) ||
      Boolean(gl.getExtension('EXT_color_buffer_float'));
    if (!half || !completes(gl, gl.RGBA16F)) {
      throw new UnsupportedError('this browser cannot render into floating-point textures ' +
        '(neither RGBA32F nor RGBA16F framebuffers complete), which the relighting needs');
    }
    targetFormat = 'rgba16f';
    const why = options.forceHalf ? 'forced'
      : !float32 ? 'float32 targets are not renderable here'
        : !blend32 ? 'EXT_float_blend is missing' : 'OES_texture_float_linear is missing';
    notes.push(`half-float targets (${why}): heights and shadows carry about 3 significant ` +
      'digits (docs/conventions.md gives the measured error)');
  }
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const renderer = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  return { targetFormat, maxTexture: Number(gl.getParameter(gl.MAX_TEXTURE_SIZE)), renderer, notes };
}

/**
 * The largest working width ≤ `width` at which every atlas of a document with `layers`
 * visible layers and `lights` lights (L·W × NL·H) fits `maxTexture`, keeping the aspect.
 * @param {number} width @param {number} aspect height / width
 * @param {number} layers @param {number} lights @param {number} maxTexture
 */
export function fittedWidth(width, aspect, layers, lights, maxTexture) {
  const byColumns = Math.floor(maxTexture / Math.max(1, layers));
  const byRows = Math.floor(maxTexture / (Math.max(1, lights) * aspect));
  return Math.max(1, Math.min(width, byColumns, byRows));
}
