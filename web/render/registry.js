// @ts-check
// web/shaders/programs.json read in JS (mirrors server/render/registry.py, the parts a
// recording needs): each program's uniforms by name, variants taking their base's table.

/**
 * @typedef {{type: string, unit?: string, array?: number}} RegistryUniform
 * @typedef {Map<string, Object<string, {type: string, array: number | null}>>} UniformTables
 */

/**
 * The uniform table of every program of programs.json (variants: their base's).
 * @param {string} text programs.json
 * @returns {UniformTables}
 */
export function uniformTables(text) {
  /** @type {{programs: Object<string, any>}} */
  const parsed = JSON.parse(text);
  if (!parsed || typeof parsed.programs !== 'object') {
    throw new Error('programs.json: the top level must be an object with "programs"');
  }
  /** @type {UniformTables} */
  const tables = new Map();
  for (const [name, spec] of Object.entries(parsed.programs)) {
    const own = 'base' in spec ? parsed.programs[spec.base] : spec;
    if (!own || 'base' in own) {
      throw new Error(`programs.json: programs.${name}.base must name a program that is no variant`);
    }
    /** @type {Object<string, {type: string, array: number | null}>} */
    const table = {};
    for (const [uniform, u] of Object.entries(/** @type {Object<string, RegistryUniform>} */ (own.uniforms))) {
      table[uniform] = { type: u.type, array: u.array ?? null };
    }
    tables.set(name, table);
  }
  return tables;
}
