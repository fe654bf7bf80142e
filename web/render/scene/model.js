// @ts-check
/**
 * The document model as JSON (DESIGN.md §5); mirrors server/scene/model.py. A document is
 * what pydantic's ``model_dump(mode="json")`` gives: every field present, tuples as arrays.
 * ``checkDocument`` checks the fields the renderer reads and their types; the full rules
 * (ranges, cross-field checks) are pydantic's, applied where documents are written.
 */

import { repr } from './numeric.js';

export const SCHEMA_VERSION = 1;
/** @type {readonly string[]} */
export const CHANNEL_KINDS = ['shape', 'dark', 'light', 'albedo', 'specular', 'transparency', 'depth'];

/** @typedef {[number, number, number]} Rgb */
/** @typedef {[number, number, number, number]} Rgba */
/** @typedef {{width: number, height: number}} Canvas */

/**
 * @typedef {object} PointLight
 * @property {'point'} kind
 * @property {[number, number, number]} position x, y on the canvas, z above it
 * @property {Rgb} color
 * @property {number} intensity
 * @property {number} radius_px
 * @property {number} decay
 */

/**
 * @typedef {object} DirectionalLight
 * @property {'directional'} kind
 * @property {[number, number, number]} direction unit, toward the light, z > 0
 * @property {Rgb} color
 * @property {number} intensity
 * @property {number} angular_radius_deg
 */

/** @typedef {PointLight | DirectionalLight} Light */

/**
 * @typedef {object} Placement
 * @property {number} x
 * @property {number} y
 * @property {number} scale
 * @property {number} rotation_deg
 * @property {boolean} flip_x
 * @property {boolean} flip_y
 */

/**
 * @typedef {object} Material
 * @property {number} s0
 * @property {number} s1
 * @property {number} s2
 * @property {number} n
 * @property {number} s
 * @property {number} ramp_lo
 * @property {number} ramp_hi
 * @property {Rgb} color
 * @property {Rgb} shadow_tint
 * @property {number} specular
 * @property {number} shininess
 * @property {number} opacity
 * @property {Rgb} material_opacity
 * @property {'linear' | 'snell'} refraction
 * @property {number} refraction_a
 * @property {number} ior
 * @property {number} refraction_gap_px
 * @property {'field' | 'plane'} reflection
 * @property {number} env_distance_px
 * @property {number} env_slide
 * @property {number} gloss
 * @property {number} translucency
 * @property {number} translucency_blur
 * @property {'mock3d' | 'shapemap' | 'schlick'} fresnel
 * @property {number} fresnel_bias
 * @property {number} fresnel_beta
 * @property {number} fresnel_gamma
 * @property {boolean} casts_shadows
 * @property {boolean} receives_shadows
 * @property {boolean} receives_ao
 */

/**
 * @typedef {object} ShapeImport
 * @property {'normal_gl' | 'normal_dx' | 'painted_lit_left'} convention
 * @property {'thickness' | 'nz_signed' | 'nz_unsigned'} blue
 */

/**
 * @typedef {object} Channels image keys by channel kind; ``shape`` is always there
 * @property {string} shape
 * @property {string} [dark]
 * @property {string} [light]
 * @property {string} [albedo]
 * @property {string} [specular]
 * @property {string} [transparency]
 * @property {string} [depth]
 */

/**
 * @typedef {object} Layer
 * @property {string} id
 * @property {string} name
 * @property {boolean} visible
 * @property {Placement} placement
 * @property {number} z
 * @property {[number, number]} tilt
 * @property {Material} material
 * @property {ShapeImport} shape_import
 * @property {Channels} channels
 */

/**
 * @typedef {object} RenderSettings
 * @property {boolean} shadows
 * @property {boolean} soft_shadows
 * @property {'off' | 'horizon' | 'divergence' | 'multiscale'} ao
 * @property {number} ao_directions
 * @property {number} ao_radius
 * @property {number} ao_strength
 * @property {boolean} specular
 * @property {boolean} reflection
 * @property {boolean} refraction
 * @property {'auto' | 'list' | 'depth'} layer_order
 * @property {number} step_px
 * @property {number} shadow_step_px
 * @property {number} soft_shadow_rays
 */

/** @typedef {{color: Rgba, image: string | null}} Background */
/** @typedef {{color: Rgb, image: string | null}} Environment */

/**
 * @typedef {object} Document
 * @property {1} schema_version
 * @property {string} id
 * @property {string} title
 * @property {Canvas} canvas
 * @property {Background} background
 * @property {Environment} environment
 * @property {Light[]} lights
 * @property {number} ambient
 * @property {RenderSettings} render
 * @property {number} default_ray_angle_deg
 * @property {Layer[]} layers
 * @property {number} version
 */

// Field specs: a type name, an enum (array of allowed strings) or a nested object spec.
const num = 'number';
const int = 'integer';
const bool = 'boolean';
const str = 'string';
const rgb = 'rgb';
const rgba = 'rgba';

const PLACEMENT = { x: num, y: num, scale: 'positive', rotation_deg: num, flip_x: bool, flip_y: bool };
const MATERIAL = {
  s0: num, s1: num, s2: num, n: int, s: 'positive', ramp_lo: num, ramp_hi: num, color: rgb,
  shadow_tint: rgb, specular: num, shininess: num, opacity: num, material_opacity: rgb,
  refraction: ['linear', 'snell'], refraction_a: num, ior: num, refraction_gap_px: num,
  reflection: ['field', 'plane'], env_distance_px: num, env_slide: num, gloss: num,
  translucency: num, translucency_blur: num, fresnel: ['mock3d', 'shapemap', 'schlick'],
  fresnel_bias: num, fresnel_beta: num, fresnel_gamma: num, casts_shadows: bool,
  receives_shadows: bool, receives_ao: bool,
};
const LAYER = {
  id: str, name: str, visible: bool, placement: PLACEMENT, z: num, tilt: 'pair', material: MATERIAL,
  shape_import: { convention: ['normal_gl', 'normal_dx', 'painted_lit_left'], blue: ['thickness', 'nz_signed', 'nz_unsigned'] },
  channels: 'channels', complex: 'complex',
};
const RENDER = {
  shadows: bool, soft_shadows: bool, ao: ['off', 'horizon', 'divergence', 'multiscale'], ao_directions: int,
  ao_radius: num, ao_strength: num, specular: bool, reflection: bool, refraction: bool,
  layer_order: ['auto', 'list', 'depth'], step_px: 'positive', shadow_step_px: 'positive', soft_shadow_rays: int,
};
const POINT = { kind: ['point'], position: 'triple', color: rgb, intensity: num, radius_px: num, decay: num };
const DIRECTIONAL = { kind: ['directional'], direction: 'triple', color: rgb, intensity: num, angular_radius_deg: num };
const DOCUMENT = {
  schema_version: int, id: str, title: str, canvas: { width: 'size', height: 'size' },
  background: { color: rgba, image: 'key' }, environment: { color: rgb, image: 'key' }, lights: 'lights',
  ambient: num, render: RENDER, default_ray_angle_deg: num, layers: 'layers', version: int,
};

/**
 * @param {unknown} value
 * @returns {value is Record<string, unknown>}
 */
function isObject(value) {
  return typeof value === 'object' && value !== null && !Array.isArray(value);
}

/**
 * @param {unknown} value
 * @param {number} length
 * @returns {boolean}
 */
function isNumbers(value, length) {
  return Array.isArray(value) && value.length === length && value.every((v) => typeof v === 'number' && Number.isFinite(v));
}

/**
 * Check one value against its spec; the message starts with the field's path.
 *
 * @param {unknown} value
 * @param {unknown} spec
 * @param {string} path
 * @returns {void}
 */
function checkValue(value, spec, path) {
  /** @param {string} expected */
  const fail = (expected) => new Error(`${path}: expected ${expected}, got ${JSON.stringify(value) ?? String(value)}`);
  if (Array.isArray(spec)) {
    if (typeof value !== 'string' || !spec.includes(value)) throw fail(`one of ${spec.map(repr).join(', ')}`);
    return;
  }
  if (isObject(spec)) {
    if (!isObject(value)) throw fail('an object');
    for (const [field, inner] of Object.entries(spec)) {
      if (!(field in value)) throw new Error(`${path}.${field}: missing`);
      checkValue(value[field], inner, `${path}.${field}`);
    }
    return;
  }
  const finite = typeof value === 'number' && Number.isFinite(value);
  switch (spec) {
    case 'number': if (!finite) throw fail('a finite number'); return;
    case 'positive': if (!finite || value <= 0) throw fail('a number > 0'); return;
    case 'integer': if (!Number.isInteger(value)) throw fail('an integer'); return;
    case 'size': if (!Number.isInteger(value) || /** @type {number} */ (value) < 1) throw fail('an integer ≥ 1'); return;
    case 'boolean': if (typeof value !== 'boolean') throw fail('true or false'); return;
    case 'string': if (typeof value !== 'string') throw fail('a string'); return;
    case 'key': if (value !== null && typeof value !== 'string') throw fail('an image key or null'); return;
    // a 2-complex layer's geometry: the renderer reads its rasterised channels, not it
    case 'complex': if (value !== null && !(isObject(value) && value.format === 'mock3d-complex')) throw fail('a 2-complex or null'); return;
    case 'pair': if (!isNumbers(value, 2)) throw fail('2 finite numbers'); return;
    case 'triple': if (!isNumbers(value, 3)) throw fail('3 finite numbers'); return;
    case 'rgb': if (!isNumbers(value, 3)) throw fail('3 finite numbers'); return;
    case 'rgba': if (!isNumbers(value, 4)) throw fail('4 finite numbers'); return;
    case 'channels': {
      if (!isObject(value)) throw fail('an object');
      for (const [kind, key] of Object.entries(value)) {
        if (!CHANNEL_KINDS.includes(kind)) throw new Error(`${path}.${kind}: not a channel kind (${CHANNEL_KINDS.join(', ')})`);
        if (typeof key !== 'string') throw new Error(`${path}.${kind}: expected an image key, got ${JSON.stringify(key)}`);
      }
      if (!('shape' in value)) throw new Error(`${path}.shape: missing`);
      // the pairings the paint passes rely on (Layer._channel_set)
      if (('dark' in value) !== ('light' in value)) throw new Error(`${path}: channels 'dark' and 'light' come together`);
      if ('albedo' in value && 'dark' in value) throw new Error(`${path}: give either 'albedo' or 'dark' and 'light', not both`);
      return;
    }
    case 'lights':
    case 'layers': {
      if (!Array.isArray(value)) throw fail('an array');
      value.forEach((item, i) => {
        const at = `${path}[${i}]`;
        if (spec === 'layers') return checkValue(item, LAYER, at);
        if (!isObject(item)) throw new Error(`${at}: expected an object, got ${JSON.stringify(item)}`);
        if (!('kind' in item)) throw new Error(`${at}.kind: missing`);
        if (item.kind !== 'point' && item.kind !== 'directional') {
          throw new Error(`${at}.kind: expected 'point' or 'directional', got ${JSON.stringify(item.kind)}`);
        }
        checkValue(item, item.kind === 'point' ? POINT : DIRECTIONAL, at);
      });
      return;
    }
    default:
      throw new Error(`${path}: no rule for ${String(spec)}`);
  }
}

/**
 * Check that ``json`` is a document of schema version 1 with every field the renderer
 * reads, of the right type; throw an Error naming the first bad field's path
 * (``document.layers[0].placement.scale: ...``).
 *
 * @param {unknown} json a parsed document.json
 * @returns {Document} the same object
 */
export function checkDocument(json) {
  if (!isObject(json)) throw new Error(`document: expected an object, got ${JSON.stringify(json) ?? String(json)}`);
  if (json.schema_version !== SCHEMA_VERSION) {
    throw new Error(`document.schema_version: unsupported schema_version ${JSON.stringify(json.schema_version) ?? 'missing'}; this version reads ${SCHEMA_VERSION}`);
  }
  checkValue(json, DOCUMENT, 'document');
  const ids = /** @type {Layer[]} */ (json.layers).map((layer) => layer.id);
  const repeated = [...new Set(ids.filter((id, i) => ids.indexOf(id) !== i))].sort();
  if (repeated.length > 0) throw new Error(`document.layers: layer ids must be unique; repeated: ${repeated.join(', ')}`);
  return /** @type {Document} */ (/** @type {unknown} */ (json));
}
