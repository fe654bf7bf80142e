// @ts-check
// WebGL2 helpers of the plan replay: the context (float32 targets or a loud failure),
// programs compiled from the plan's assembled `webgl2` text, uniforms set by registry type.

/**
 * @typedef {{type: string, array: number | null}} UniformSpec
 * @typedef {{vertex: string, fragment: string, uniforms: Object<string, UniformSpec>}} ProgramSpec
 */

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

/**
 * @param {WebGL2RenderingContext} gl
 * @param {number} type
 * @param {string} source
 * @param {string} program
 * @param {string} stage
 */
function compileShader(gl, type, source, program, stage) {
  const shader = /** @type {WebGLShader} */ (gl.createShader(type));
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
    const log = gl.getShaderInfoLog(shader) || '(no log)';
    throw replayError(`program '${program}': ${stage} shader (webgl2) failed to compile\n${log}`,
      { program, stage, log });
  }
  return shader;
}

/**
 * Compile and link every program of the plan; throws naming the program and stage.
 * @param {WebGL2RenderingContext} gl
 * @param {Object<string, ProgramSpec>} specs
 */
export function compilePrograms(gl, specs) {
  const programs = new Map();
  for (const [name, spec] of Object.entries(specs)) {
    const program = /** @type {WebGLProgram} */ (gl.createProgram());
    gl.attachShader(program, compileShader(gl, gl.VERTEX_SHADER, spec.vertex, name, 'vertex'));
    gl.attachShader(program, compileShader(gl, gl.FRAGMENT_SHADER, spec.fragment, name, 'fragment'));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
      const log = gl.getProgramInfoLog(program) || '(no log)';
      throw replayError(`program '${name}': link failed (webgl2)\n${log}`,
        { program: name, stage: 'link', log });
    }
    // compilers trim arrays to the elements used: set_uniforms sends only those, so do we
    const sizes = new Map();
    for (let i = 0; i < gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS); i += 1) {
      const active = /** @type {WebGLActiveInfo} */ (gl.getActiveUniform(program, i));
      sizes.set(active.name.replace(/\[0\]$/, ''), active.size);
    }
    programs.set(name, { name, program, uniforms: spec.uniforms, sizes, locations: new Map() });
  }
  return programs;
}

const COMPONENTS = {
  float: 1, int: 1, bool: 1, sampler2D: 1, vec2: 2, vec3: 3, vec4: 4,
  ivec2: 2, ivec3: 3, ivec4: 4, mat2: 4, mat3: 9, mat4: 16,
};

/**
 * Set one uniform by its registry type (arrays `u_x[N]` take N values at once).
 * @param {WebGL2RenderingContext} gl
 * @param {WebGLUniformLocation} location
 * @param {UniformSpec} spec
 * @param {number} active the elements the compiler kept (1 for a plain uniform)
 * @param {any} value
 * @param {string} where
 */
export function setUniform(gl, location, spec, active, value, where) {
  const all = [value].flat(Infinity).map(Number);
  const size = COMPONENTS[/** @type {keyof COMPONENTS} */ (spec.type)];
  if (!size) throw replayError(`${where}: unknown uniform type ${spec.type}`);
  if (all.length === 0 || all.length % size || all.length > size * (spec.array || 1)) {
    throw replayError(`${where}: ${all.length} values do not fit ${spec.type}` +
      (spec.array ? `[${spec.array}]` : ''));
  }
  const flat = all.slice(0, size * active);
  const t = spec.type;
  if (t === 'float') gl.uniform1fv(location, flat);
  else if (t === 'vec2') gl.uniform2fv(location, flat);
  else if (t === 'vec3') gl.uniform3fv(location, flat);
  else if (t === 'vec4') gl.uniform4fv(location, flat);
  else if (t === 'int' || t === 'bool' || t === 'sampler2D') gl.uniform1iv(location, flat);
  else if (t === 'ivec2') gl.uniform2iv(location, flat);
  else if (t === 'ivec3') gl.uniform3iv(location, flat);
  else if (t === 'ivec4') gl.uniform4iv(location, flat);
  else if (t === 'mat2') gl.uniformMatrix2fv(location, false, flat);
  else if (t === 'mat3') gl.uniformMatrix3fv(location, false, flat);
  else gl.uniformMatrix4fv(location, false, flat);
}

