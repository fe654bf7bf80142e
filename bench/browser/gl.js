// @ts-check
// WebGL2 helpers of the plan replay: the context (float32 targets or a loud failure); the
// programs and uniforms are the viewer's own (web/render/gl.js, served beside the page as
// /web/ by bench/browser.py), so that a replay runs the same GL code as the viewer.

export { compilePrograms, setUniform } from '../../web/render/gl.js';

/** @typedef {import('../../web/render/gl.js').ProgramSpec} ProgramSpec */

/**
 * An Error with the fields the driver (bench/browser.py) reports.
 * @param {string} message
 * @param {Object<string, string>} [fields] program, stage and log for compile errors
 */
export function replayError(message, fields = {}) {
  return Object.assign(new Error(message), fields);
}

/**
 * A WebGL2 context able to draw into float32 targets; throws without EXT_color_buffer_float.
 * @param {HTMLCanvasElement} canvas
 * @param {boolean} blends whether the plan blends into float32 targets (EXT_float_blend)
 * @param {boolean} filters whether the plan filters float32 targets (OES_texture_float_linear)
 */
export function createContext(canvas, blends, filters = false) {
  const gl = canvas.getContext('webgl2', { antialias: false, depth: false, stencil: false });
  if (!gl) throw replayError('WebGL2 is not available in this browser');
  if (!gl.getExtension('EXT_color_buffer_float')) {
    throw replayError('EXT_color_buffer_float is missing: float32 render targets ' +
      '(web/shaders/README.md) cannot be drawn into');
  }
  if (blends && !gl.getExtension('EXT_float_blend')) {
    throw replayError('EXT_float_blend is missing: the plan blends into float32 targets');
  }
  if (filters && !gl.getExtension('OES_texture_float_linear')) {
    throw replayError('OES_texture_float_linear is missing: the plan filters float32 targets');
  }
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  return {
    gl,
    renderer: String(gl.getParameter(gl.RENDERER)),
    unmaskedRenderer: info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : '',
    maxTexture: Number(gl.getParameter(gl.MAX_TEXTURE_SIZE)),
  };
}
