// @ts-check
// WebGL2 helpers with no knowledge of documents: programs compiled from assembled `webgl2`
// text (GET /api/v1/shaders, or a plan's programs), compile errors with file:line and the
// numbered source around it, and uniforms set by their registry type. frame.js draws with
// them; bench/browser/replay.js replays plans with them.

/**
 * @typedef {{type: string, array: number | null}} UniformSpec
 * @typedef {{vertex: string, fragment: string, uniforms: Object<string, UniformSpec>,
 *   files?: {vertex: string[], fragment: string[]}, vertices?: number}} ProgramSpec
 *   (vertices: what a draw takes, registry.py VERTICES; 3, one full-screen triangle, if absent)
 * @typedef {{name: string, program: WebGLProgram, uniforms: Object<string, UniformSpec>,
 *   vertices: number,
 *   sizes: Map<string, number>, locations: Map<string, WebGLUniformLocation | null>,
 *   last: Map<string, Float32Array | Int32Array>, units: Map<string, number>}} Compiled
 *   (last, units: the values and texture units set, per uniform)
 */

/**
 * An Error with the fields a driver reports (program, stage and log for compile errors).
 * @param {string} message
 * @param {Object<string, string>} [fields]
 */
export function glError(message, fields = {}) {
  return Object.assign(new Error(message), fields);
}

/**
 * The compile log with each `0:LINE` (or `N:LINE`, source string N) rewritten as the file
 * and line it came from (the assembler's `#line` table), and the numbered source around
 * the first error line (±6 lines).
 * @param {string} log
 * @param {string} source
 * @param {string[] | undefined} files the assembler's source table: files[n] is string n
 */
export function describeCompileError(log, source, files) {
  const named = log.replace(/\b(\d+):(\d+)\b/g, (whole, string, line) => {
    const file = files && files[Number(string)];
    return file ? `${file}:${line}` : whole;
  });
  const first = /ERROR: (\d+):(\d+)/.exec(log);
  if (!first) return named;
  // the assembled text's own line numbers differ from the files' (includes); find the line
  // whose #line marker puts it at the reported place
  const lines = source.split('\n');
  const target = { string: Number(first[1]), line: Number(first[2]) };
  let string = 0;
  let next = 1;
  let at = -1;
  lines.forEach((text, index) => {
    const marker = /^#line (\d+)(?: (\d+))?/.exec(text);
    if (marker) {
      next = Number(marker[1]);
      if (marker[2] !== undefined) string = Number(marker[2]);
      return;
    }
    if (string === target.string && next === target.line && at < 0) at = index;
    next += 1;
  });
  if (at < 0) return named;
  const shown = lines.slice(Math.max(0, at - 6), at + 7).map((text, k) => {
    const index = Math.max(0, at - 6) + k;
    return `${index === at ? '>' : ' '} ${String(index + 1).padStart(4)} | ${text}`;
  });
  return `${named}\n${shown.join('\n')}`;
}

/**
 * @param {WebGL2RenderingContext} gl
 * @param {number} type
 * @param {string} source
 * @param {string} program
 * @param {string} stage
 * @param {string[] | undefined} files
 */
function compileShader(gl, type, source, program, stage, files) {
  const shader = /** @type {WebGLShader} */ (gl.createShader(type));
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS) && !gl.isContextLost()) {
    const log = gl.getShaderInfoLog(shader) || '(no log)';
    throw glError(`program '${program}': ${stage} shader (webgl2) failed to compile\n` +
      describeCompileError(log, source, files), { program, stage, log });
  }
  return shader;
}

/**
 * Compile and link programs; throws naming the program and stage.
 * @param {WebGL2RenderingContext} gl
 * @param {Object<string, ProgramSpec>} specs
 * @param {Iterable<string>} [names] the programs to compile (all by default)
 * @returns {Map<string, Compiled>}
 */
export function compilePrograms(gl, specs, names = Object.keys(specs)) {
  /** @type {Map<string, Compiled>} */
  const programs = new Map();
  for (const name of names) {
    const spec = specs[name];
    if (!spec) throw glError(`program '${name}' is not among the shaders served`);
    const program = /** @type {WebGLProgram} */ (gl.createProgram());
    const files = spec.files || { vertex: undefined, fragment: undefined };
    gl.attachShader(program,
      compileShader(gl, gl.VERTEX_SHADER, spec.vertex, name, 'vertex', files.vertex));
    gl.attachShader(program,
      compileShader(gl, gl.FRAGMENT_SHADER, spec.fragment, name, 'fragment', files.fragment));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS) && !gl.isContextLost()) {
      const log = gl.getProgramInfoLog(program) || '(no log)';
      throw glError(`program '${name}': link failed (webgl2)\n${log}`,
        { program: name, stage: 'link', log });
    }
    // compilers trim arrays to the elements used: set_uniforms sends only those, so do we
    const sizes = new Map();
    const count = Number(gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS)) || 0;
    for (let i = 0; i < count; i += 1) {
      const active = /** @type {WebGLActiveInfo} */ (gl.getActiveUniform(program, i));
      sizes.set(active.name.replace(/\[0\]$/, ''), active.size);
    }
    programs.set(name, { name, program, uniforms: spec.uniforms, vertices: spec.vertices ?? 3,
      sizes, locations: new Map(), last: new Map(), units: new Map() });
  }
  return programs;
}

/**
 * The location of a uniform (null where the compiler dropped it), cached per program.
 * @param {WebGL2RenderingContext} gl
 * @param {Compiled} compiled
 * @param {string} name
 */
export function uniformLocation(gl, compiled, name) {
  if (!compiled.locations.has(name)) {
    compiled.locations.set(name, gl.getUniformLocation(compiled.program, name));
  }
  return /** @type {WebGLUniformLocation | null} */ (compiled.locations.get(name));
}

const COMPONENTS = {
  float: 1, int: 1, bool: 1, sampler2D: 1, vec2: 2, vec3: 3, vec4: 4,
  ivec2: 2, ivec3: 3, ivec4: 4, mat2: 4, mat3: 9, mat4: 16,
};

/**
 * Write `value` (a number, a boolean or nested arrays of them) into `out` from `at`;
 * returns the next free index, or -1 where it does not fit.
 * @param {any} value @param {Float32Array | Int32Array} out @param {number} at
 * @returns {number}
 */
function pack(value, out, at) {
  if (typeof value === 'number' || typeof value === 'boolean') {
    if (at >= out.length) return -1;
    out[at] = Number(value);
    return at + 1;
  }
  let next = at;
  for (let i = 0; i < value.length && next >= 0; i += 1) next = pack(value[i], out, next);
  return next;
}

/** @type {WeakMap<UniformSpec, Float32Array | Int32Array>} one buffer per uniform, reused */
const BUFFERS = new WeakMap();

/**
 * Set one uniform by its registry type (arrays `u_x[N]` take N values at once). Values are
 * packed into a buffer kept per uniform: a frame sets thousands of them, and allocating
 * arrays for each was most of the orchestrator's own time per frame.
 * @param {WebGL2RenderingContext} gl
 * @param {WebGLUniformLocation} location
 * @param {UniformSpec} spec
 * @param {number} active the elements the compiler kept (1 for a plain uniform)
 * @param {any} value
 * @param {string} where
 * @param {Map<string, Float32Array | Int32Array>} [last] the values set before, by uniform
 *   name (a program keeps its uniforms): an unchanged value is not sent again
 * @param {string} [name]
 */
export function setUniform(gl, location, spec, active, value, where, last, name) {
  const size = COMPONENTS[/** @type {keyof COMPONENTS} */ (spec.type)];
  if (!size) throw glError(`${where}: unknown uniform type ${spec.type}`);
  const t = spec.type;
  const ints = t === 'int' || t === 'bool' || t === 'sampler2D' || t.startsWith('ivec');
  let buffer = BUFFERS.get(spec);
  if (!buffer) {
    const length = size * (spec.array || 1);
    buffer = ints ? new Int32Array(length) : new Float32Array(length);
    BUFFERS.set(spec, buffer);
  }
  const count = pack(value, buffer, 0);
  if (count <= 0 || count % size) {
    throw glError(`${where}: ${count < 0 ? 'too many' : count} values do not fit ${spec.type}` +
      (spec.array ? `[${spec.array}]` : ''));
  }
  const flat = buffer.subarray(0, Math.min(count, size * active));
  if (last && name !== undefined) {
    const before = last.get(name);
    if (before && before.length === flat.length) {
      let same = true;
      for (let i = 0; i < flat.length && same; i += 1) same = before[i] === flat[i];
      if (same) return;
      before.set(flat); // the same length: kept in place
    } else {
      last.set(name, flat.slice());
    }
  }
  if (t === 'float') gl.uniform1fv(location, flat);
  else if (t === 'vec2') gl.uniform2fv(location, flat);
  else if (t === 'vec3') gl.uniform3fv(location, flat);
  else if (t === 'vec4') gl.uniform4fv(location, flat);
  else if (ints && size === 1) gl.uniform1iv(location, flat);
  else if (t === 'ivec2') gl.uniform2iv(location, flat);
  else if (t === 'ivec3') gl.uniform3iv(location, flat);
  else if (t === 'ivec4') gl.uniform4iv(location, flat);
  else if (t === 'mat2') gl.uniformMatrix2fv(location, false, flat);
  else if (t === 'mat3') gl.uniformMatrix3fv(location, false, flat);
  else gl.uniformMatrix4fv(location, false, flat);
}
