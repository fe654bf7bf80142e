// @ts-check
// The share page's lights in the URL fragment: `#lights=p:x,y,z;d:x,y,z`, so that a copied
// link reopens with the same lighting. Pure functions, no DOM. A fragment never reaches the
// server; whatever it holds is checked here, and anything malformed is ignored (null), never
// thrown: a bad link opens with the document's own lights.

/** the fragment parameter that holds the lights */
export const FRAGMENT_KEY = 'lights';
/** as the document model's MAX_LIGHTS (server/scene/model.py) */
export const MAX_FRAGMENT_LIGHTS = 16;
/** decimals kept: a point's position in canvas pixels, a direction's (unit) components */
export const POINT_DECIMALS = 1;
export const DIRECTION_DECIMALS = 3;
/** a longer parameter is not ours (16 lights of 3 long numbers fit well inside it) */
const MAX_LENGTH = 2048;
/** beyond this a coordinate is surely a typo; the model itself only needs finite numbers */
const MAX_COORDINATE = 1e6;

/** @typedef {[number, number, number]} Vec3 */
/**
 * A light in the document's JSON form; what the fragment carries (kind and vector) plus any
 * fields a document light had (colour, intensity, …).
 * @typedef {({kind: 'point', position: Vec3} | {kind: 'directional', direction: Vec3})
 *   & Object<string, unknown>} Light
 */

/**
 * `value` rounded to `decimals`, as short text (`12.5`, `90`, never `-0`).
 * @param {number} value @param {number} decimals @returns {string}
 */
export function formatNumber(value, decimals) {
  const scale = 10 ** decimals;
  const rounded = Math.round(value * scale) / scale;
  return String(Object.is(rounded, -0) ? 0 : rounded);
}

/**
 * The fragment form of `lights`: `p:x,y,z` for a point light, `d:x,y,z` for a directional
 * one, joined by `;`. Lights of another kind, or without a vector, are left out.
 * @param {ReadonlyArray<Light>} lights @returns {string}
 */
export function encodeLights(lights) {
  const parts = [];
  for (const light of lights) {
    if (light.kind !== 'point' && light.kind !== 'directional') continue;
    const [tag, vector, decimals] = light.kind === 'point'
      ? ['p', light.position, POINT_DECIMALS]
      : ['d', light.direction, DIRECTION_DECIMALS];
    if (!Array.isArray(vector) || vector.length !== 3) continue;
    parts.push(`${tag}:${vector.map((v) => formatNumber(Number(v), decimals)).join(',')}`);
  }
  return parts.join(';');
}

/**
 * Three finite numbers of bounded size from `text` (`"1,2.5,-3"`), else null.
 * @param {string} text @returns {Vec3 | null}
 */
function parseVector(text) {
  const fields = text.split(',');
  if (fields.length !== 3) return null;
  const numbers = fields.map((field) => (/^[+-]?(\d+\.?\d*|\.\d+)(e[+-]?\d+)?$/i.test(field)
    ? Number(field) : NaN));
  if (!numbers.every((v) => Number.isFinite(v) && Math.abs(v) <= MAX_COORDINATE)) return null;
  return /** @type {Vec3} */ (numbers);
}

/**
 * The lights of a fragment parameter (`encodeLights`' form), or null where anything in it
 * is malformed: an unknown tag, not three finite numbers, a direction that does not point
 * toward the viewer (z > 0), no lights or more than MAX_FRAGMENT_LIGHTS. Directions come
 * back normalised, as the document model stores them.
 * @param {unknown} text @returns {Light[] | null}
 */
export function decodeLights(text) {
  if (typeof text !== 'string' || text.length === 0 || text.length > MAX_LENGTH) return null;
  const parts = text.split(';');
  if (parts.length > MAX_FRAGMENT_LIGHTS) return null;
  /** @type {Light[]} */
  const lights = [];
  for (const part of parts) {
    const vector = parseVector(part.slice(2));
    if (vector === null) return null;
    if (part.startsWith('p:')) {
      lights.push({ kind: 'point', position: vector });
    } else if (part.startsWith('d:')) {
      const length = Math.hypot(...vector);
      if (!(vector[2] > 0 && length > 0)) return null;
      lights.push({ kind: 'directional', direction: /** @type {Vec3} */ (vector.map((v) => v / length)) });
    } else {
      return null;
    }
  }
  return lights;
}

/**
 * The `key=value` parameters of a fragment (`#a=1&lights=…`), in order; the values are
 * percent-decoded where they can be and kept as they are where they cannot.
 * @param {string} hash @returns {Array<[string, string]>}
 */
function hashParams(hash) {
  const body = hash.startsWith('#') ? hash.slice(1) : hash;
  return body.split('&').filter((p) => p.length > 0).map((param) => {
    const cut = param.indexOf('=');
    const [key, value] = cut < 0 ? [param, ''] : [param.slice(0, cut), param.slice(cut + 1)];
    try {
      return [key, decodeURIComponent(value)];
    } catch {
      return [key, value];
    }
  });
}

/**
 * The lights named by a URL fragment (`location.hash`), or null where it names none or
 * names them badly.
 * @param {string} hash @returns {Light[] | null}
 */
export function lightsFromHash(hash) {
  const found = hashParams(typeof hash === 'string' ? hash : '').find(([key]) => key === FRAGMENT_KEY);
  return found === undefined ? null : decodeLights(found[1]);
}

/**
 * `hash` with its lights parameter set to `lights` (other parameters kept, in order); the
 * characters of the encoding (`:,;.-`) are valid in a fragment as they are.
 * @param {string} hash @param {ReadonlyArray<Light>} lights @returns {string}
 */
export function hashWithLights(hash, lights) {
  const body = hash.startsWith('#') ? hash.slice(1) : hash;
  const others = body.split('&').filter((p) => p.length > 0 && p.split('=')[0] !== FRAGMENT_KEY);
  return `#${[...others, `${FRAGMENT_KEY}=${encodeLights(lights)}`].join('&')}`;
}

/**
 * The fragment's lights on top of the document's: light `i` keeps the colour, intensity and
 * other fields of the document's light `i` (those its kind has) and takes its position or
 * direction from the fragment; lights past the document's get the model's defaults.
 * @param {ReadonlyArray<Light>} base the document's lights
 * @param {ReadonlyArray<Light>} decoded from `decodeLights`
 * @returns {Light[]}
 */
export function mergeLights(base, decoded) {
  return decoded.map((light, i) => {
    const previous = base[i];
    if (previous === undefined) return { ...light };
    if (previous.kind === light.kind) return { ...previous, ...light };
    // another kind: only the fields both kinds have
    const { color, intensity } = previous;
    return { ...light, ...(color === undefined ? {} : { color }),
      ...(intensity === undefined ? {} : { intensity }) };
  });
}
