// @ts-check
// A form generated from a builder's parameters' JSON schema: what `GET /api/v1/shape-maps`
// gives in `params` (pydantic's model_json_schema: properties typed number, integer, boolean
// or string with an enum; `anyOf` with null; `prefixItems` tuples for colours and
// directions; arrays of them; `$defs`/`$ref` objects; `oneOf` unions with a discriminator).
//
// Three pure steps and one DOM step:
//   fieldsOf(schema)           → Field[]: what each parameter is (label, kind, bounds, unit…)
//   valuesOf(fields, raw)      → {values, errors}: the form's strings as JSON values
//   check(fields, values)      → {name: message}: out-of-range and wrong-type values, by the
//                                rules pydantic applies on the server (which stays the
//                                authority: its 422 is shown through errorsFrom)
//   renderForm(doc, fields, values, options) → {element, values() → {params, errors},
//                                showErrors(map)}
//
// A field's `name` is its path as the server's 422 names it below `form.params`:
// `strength`, `material.s0`, and for a member of a discriminated union the tag too
// (`light.point.position`), so that an ApiError's fields map onto the controls.

/**
 * @typedef {'number' | 'integer' | 'boolean' | 'enum' | 'string' | 'const' | 'vector' |
 *   'list' | 'group' | 'choice' | 'json'} Kind
 *
 * @typedef {object} Field
 * @property {string} name path of the value (dots), as the server's 422 names it
 * @property {string} key the property's own name
 * @property {string} label what the form shows
 * @property {Kind} kind
 * @property {string} description the schema's, shown as help text
 * @property {string | null} unit 'px', 'deg' or '%' where the name or description says so
 * @property {number | null} min lower bound (inclusive unless exclusiveMin)
 * @property {number | null} max upper bound (inclusive unless exclusiveMax)
 * @property {boolean} exclusiveMin
 * @property {boolean} exclusiveMax
 * @property {number | 'any' | null} step spin increment of a number input (null: no number)
 * @property {any} default the default value (undefined: none)
 * @property {boolean} required the value must be given (no default)
 * @property {boolean} nullable null is a valid value (an empty control gives it)
 * @property {any[] | null} options the values of an enum (the value of a const)
 * @property {number | null} length the component count of a vector
 * @property {number | null} minItems a list's bounds
 * @property {number | null} maxItems
 * @property {number | null} minLength a string's bounds
 * @property {number | null} maxLength
 * @property {string | null} pattern
 * @property {Field[] | null} items a vector's components; a list's item (one field)
 * @property {Field[] | null} fields a group's fields
 * @property {string | null} discriminator a choice's tag property (`kind`)
 * @property {Variant[] | null} variants a choice's members
 *
 * @typedef {{value: string, label: string, fields: Field[]}} Variant
 * @typedef {Object<string, any>} Schema a JSON schema node
 * @typedef {Object<string, string>} Errors messages by field name
 * @typedef {string | boolean | string[] | undefined} Raw what a control holds
 */

const UNIT_SUFFIXES = /** @type {const} */ ([['_px', 'px'], ['_deg', 'deg'], ['_pct', '%'], ['_percent', '%']]);
const ACRONYMS = new Set(['ao', 'rgb', 'ior', 'gl', 'dx', 'px', 'deg', 'ui', 'id']);
const WORDS = new Map([['dir', 'direction'], ['dirs', 'directions'], ['env', 'environment']]);

/** @param {Schema} root @param {Schema} node @returns {Schema} the node with $ref and a
 *  one-element allOf followed (its own title, description and default kept) */
function resolve(root, node) {
  let current = node;
  for (let depth = 0; depth < 32; depth += 1) {
    const { $ref, allOf, ...rest } = current;
    if (typeof $ref === 'string') {
      const path = $ref.replace(/^#\//, '').split('/');
      /** @type {any} */
      let target = root;
      for (const part of path) target = target?.[part];
      if (!target) throw new Error(`schema: cannot resolve ${$ref}`);
      current = { ...target, ...rest };
    } else if (Array.isArray(allOf) && allOf.length === 1) {
      current = { ...allOf[0], ...rest };
    } else {
      return current;
    }
  }
  throw new Error('schema: $ref cycle');
}

/** The label pydantic would have made from the key ("smoothing_px" → "Smoothing Px").
 *  @param {string} key */
function autoTitle(key) {
  return key.split('_').filter(Boolean).map((w) => w[0].toUpperCase() + w.slice(1)).join(' ');
}

/** "smoothing_px" → "Smoothing" (the unit is shown beside it), "ao_radius" → "AO radius".
 *  @param {string} key @param {string | null} unit */
function labelOf(key, unit) {
  let words = key.split('_').filter(Boolean);
  if (unit && words.length > 1 && ['px', 'deg', 'pct', 'percent'].includes(words[words.length - 1])) {
    words = words.slice(0, -1);
  }
  const text = words.map((w) => (ACRONYMS.has(w) ? w.toUpperCase() : WORDS.get(w) ?? w)).join(' ');
  return text ? text[0].toUpperCase() + text.slice(1) : key;
}

/** The unit a parameter is in, from its name, else its description ('px', 'deg', '%').
 *  @param {string} key @param {string} description @returns {string | null} */
export function unitOf(key, description) {
  for (const [suffix, unit] of UNIT_SUFFIXES) if (key.endsWith(suffix)) return unit;
  if (/percentile|percent/.test(key)) return '%';
  // "in pixels", "in canvas pixels": a unit; "keyed pixels go …", "pixels per unit": not
  if (/\bin (?:canvas |image )?pixels\b/i.test(description) || /\bpx\b/.test(description)) return 'px';
  if (/\bdeg(?:rees?)?\b|°/i.test(description)) return 'deg';
  if (/%|\bper ?cent\b|\bpercentile\b/i.test(description)) return '%';
  return null;
}

/** @param {number} value the number of decimals it is written with */
function decimals(value) {
  if (!Number.isFinite(value) || Number.isInteger(value)) return 0;
  const text = String(value);
  const exp = text.match(/e-(\d+)$/);
  if (exp) return Number(exp[1]) + (text.split('e')[0].split('.')[1] || '').length;
  return (text.split('.')[1] || '').length;
}

/**
 * The spin increment of a number input: a hundredth of the range's order of magnitude,
 * refined so that the minimum and the default lie on its grid; 'any' with nothing to go by.
 * @param {number | null} min @param {number | null} max @param {any} fallback the default
 * @returns {number | 'any'}
 */
function stepOf(min, max, fallback) {
  /** @type {number[]} */
  const candidates = [];
  if (min !== null && max !== null && max > min) {
    candidates.push(10 ** (Math.floor(Math.log10(max - min)) - 2));
  }
  for (const value of [min, typeof fallback === 'number' ? fallback : null]) {
    if (value !== null && Number.isFinite(value)) candidates.push(10 ** -decimals(value));
  }
  if (!candidates.length) return 'any';
  const step = Math.min(...candidates, 1);
  return Number(step.toPrecision(1));
}

/** @param {Schema} node @returns {{min: number | null, max: number | null,
 *  exclusiveMin: boolean, exclusiveMax: boolean}} */
function boundsOf(node) {
  const exMin = typeof node.exclusiveMinimum === 'number';
  const exMax = typeof node.exclusiveMaximum === 'number';
  return {
    min: exMin ? node.exclusiveMinimum : typeof node.minimum === 'number' ? node.minimum : null,
    max: exMax ? node.exclusiveMaximum : typeof node.maximum === 'number' ? node.maximum : null,
    exclusiveMin: exMin,
    exclusiveMax: exMax,
  };
}

/** Axis names of a vector's components, by what the vector is. @param {string} key
 *  @param {number} length @returns {string[]} */
function axesOf(key, length) {
  if (/colou?r|tint|rgb|opacity/.test(key) && (length === 3 || length === 4)) return ['R', 'G', 'B', 'A'].slice(0, length);
  if (/dir|direction|position|view|offset|tilt|light|point/.test(key) && length <= 3) return ['x', 'y', 'z'].slice(0, length);
  return Array.from({ length }, (_, i) => String(i + 1));
}

/** @param {Partial<Field>} parts @returns {Field} */
function field(parts) {
  return {
    name: '', key: '', label: '', kind: 'json', description: '', unit: null,
    min: null, max: null, exclusiveMin: false, exclusiveMax: false, step: null,
    default: undefined, required: false, nullable: false, options: null, length: null,
    minItems: null, maxItems: null, minLength: null, maxLength: null, pattern: null,
    items: null, fields: null, discriminator: null, variants: null,
    ...parts,
  };
}

/** A deep copy of a JSON value. @param {any} value */
function clone(value) {
  return value === undefined ? undefined : JSON.parse(JSON.stringify(value));
}

/**
 * One field from a property's schema.
 * @param {Schema} root @param {Schema} raw the property's schema
 * @param {string} key @param {string} name @param {boolean} required
 * @param {any} inherited the default the enclosing object's default gives it
 * @returns {Field}
 */
function fieldOf(root, raw, key, name, required, inherited) {
  let node = resolve(root, raw);
  let nullable = false;
  if (Array.isArray(node.anyOf)) {
    const members = node.anyOf.map((/** @type {Schema} */ m) => resolve(root, m));
    const others = members.filter((/** @type {Schema} */ m) => m.type !== 'null');
    nullable = others.length < members.length;
    const { anyOf, ...outer } = node;
    node = others.length === 1 ? { ...others[0], ...outer } : { ...outer, anyOf: others };
  }
  if (Array.isArray(node.type) && node.type.includes('null')) {
    nullable = true;
    const types = node.type.filter((/** @type {string} */ t) => t !== 'null');
    node = { ...node, type: types.length === 1 ? types[0] : types };
  }
  const description = typeof node.description === 'string' ? node.description : '';
  const hasDefault = 'default' in node;
  const fallback = hasDefault ? clone(node.default) : clone(inherited);
  const unit = unitOf(key, description);
  // the property's own title (a $ref's is its model's class name); pydantic's automatic one
  // ("Smoothing Px") gives way to a label made from the key ("Smoothing", unit px)
  const title = typeof raw.title === 'string' && raw.title !== autoTitle(key) ? raw.title : null;
  const base = {
    name, key, description, nullable,
    label: title || labelOf(key, unit),
    default: fallback,
    required: required && fallback === undefined,
  };

  if ('const' in node) return field({ ...base, kind: 'const', options: [node.const], default: node.const });
  if (Array.isArray(node.enum)) {
    return field({ ...base, kind: 'enum', options: [...node.enum] });
  }
  const union = node.oneOf || node.anyOf;
  if (Array.isArray(union)) {
    const choice = choiceOf(root, node, union, name, fallback);
    if (choice) return field({ ...base, ...choice, kind: 'choice' });
    return field({ ...base, kind: 'json' });
  }
  const type = node.type;
  if (type === 'number' || type === 'integer') {
    const bounds = boundsOf(node);
    return field({
      ...base, ...bounds, kind: type, unit,
      step: type === 'integer' ? 1 : stepOf(bounds.min, bounds.max, fallback),
    });
  }
  if (type === 'boolean') return field({ ...base, kind: 'boolean' });
  if (type === 'string') {
    return field({
      ...base, kind: 'string',
      minLength: typeof node.minLength === 'number' ? node.minLength : null,
      maxLength: typeof node.maxLength === 'number' ? node.maxLength : null,
      pattern: typeof node.pattern === 'string' ? node.pattern : null,
    });
  }
  if (type === 'array' && Array.isArray(node.prefixItems)) {
    const length = node.prefixItems.length;
    const axes = axesOf(key, length);
    const items = node.prefixItems.map((/** @type {Schema} */ item, /** @type {number} */ i) => {
      const component = fieldOf(root, item, String(i), `${name}.${i}`, true,
        Array.isArray(fallback) ? fallback[i] : undefined);
      return { ...component, label: axes[i], unit };
    });
    const numeric = items.every((/** @type {Field} */ f) => f.kind === 'number' || f.kind === 'integer');
    if (!numeric || node.minItems !== length || (node.maxItems ?? length) !== length) {
      return field({ ...base, kind: 'json' });
    }
    const same = (/** @type {keyof Field} */ k) => (items.every((/** @type {Field} */ f) => f[k] === items[0][k]) ? items[0][k] : null);
    return field({
      ...base, kind: 'vector', unit, length, items,
      min: /** @type {number | null} */ (same('min')), max: /** @type {number | null} */ (same('max')),
      exclusiveMin: Boolean(same('exclusiveMin')), exclusiveMax: Boolean(same('exclusiveMax')),
      step: /** @type {number | 'any' | null} */ (same('step')) ?? 'any',
    });
  }
  if (type === 'array' && node.items && typeof node.items === 'object') {
    const item = fieldOf(root, node.items, key, `${name}.*`, true, undefined);
    const simple = ['number', 'integer', 'vector', 'enum', 'string'].includes(item.kind);
    return field({
      ...base, kind: simple ? 'list' : 'json', unit,
      items: [{ ...item, label: base.label }],
      minItems: typeof node.minItems === 'number' ? node.minItems : null,
      maxItems: typeof node.maxItems === 'number' ? node.maxItems : null,
    });
  }
  if (type === 'object' && node.properties) {
    return field({ ...base, kind: 'group', fields: propertiesOf(root, node, name, fallback) });
  }
  return field({ ...base, kind: 'json' });
}

/**
 * A discriminated union (pydantic's `oneOf` + `discriminator`, or members that each fix one
 * property to a const): its tag and members; null when it is no such union.
 * @param {Schema} root @param {Schema} node @param {Schema[]} members @param {string} name
 * @param {any} fallback
 * @returns {{discriminator: string, variants: Variant[], options: string[]} | null}
 */
function choiceOf(root, node, members, name, fallback) {
  const resolved = members.map((m) => resolve(root, m));
  if (!resolved.every((m) => m.type === 'object' && m.properties)) return null;
  let tag = node.discriminator?.propertyName;
  if (typeof tag !== 'string') {
    const first = Object.keys(resolved[0].properties);
    tag = first.find((k) => resolved.every((m) => m.properties[k] && 'const' in resolve(root, m.properties[k])));
  }
  if (typeof tag !== 'string') return null;
  /** @type {Variant[]} */
  const variants = [];
  for (const member of resolved) {
    const tagNode = member.properties[tag] && resolve(root, member.properties[tag]);
    if (!tagNode || !('const' in tagNode)) return null;
    const value = String(tagNode.const);
    const own = fallback && typeof fallback === 'object' && fallback[tag] === tagNode.const ? fallback : undefined;
    const label = typeof member.title === 'string' ? member.title.replace(/(?<=[a-z])(?=[A-Z])/g, ' ') : value;
    variants.push({ value, label: label[0].toUpperCase() + label.slice(1).toLowerCase(),
      fields: propertiesOf(root, member, `${name}.${value}`, own) });
  }
  return { discriminator: tag, variants, options: variants.map((v) => v.value) };
}

/** @param {Schema} root @param {Schema} node an object schema @param {string} prefix
 *  @param {any} fallback the object's default @returns {Field[]} */
function propertiesOf(root, node, prefix, fallback) {
  const required = new Set(Array.isArray(node.required) ? node.required : []);
  return Object.entries(node.properties || {}).map(([key, property]) => fieldOf(root, property, key,
    prefix ? `${prefix}.${key}` : key, required.has(key),
    fallback && typeof fallback === 'object' ? fallback[key] : undefined));
}

/**
 * The fields of an object schema (a builder's `params`), in the schema's order.
 * @param {Schema} schema @returns {Field[]}
 */
export function fieldsOf(schema) {
  const node = resolve(schema, schema);
  if (node.type !== 'object') throw new Error('fieldsOf: the schema is not an object');
  return propertiesOf(schema, node, '', undefined);
}

// ----- values -----

/** @param {Field} f @param {number} value a number as the field shows it (with its unit) */
function shown(f, value) {
  const text = String(value);
  return f.unit && f.unit !== 'deg' ? `${text} ${f.unit}`.replace(' %', '%') : f.unit === 'deg' ? `${text}°` : text;
}

/**
 * One value from what its control holds: a number input's text, a checkbox's state, a
 * select's value, a vector's component texts, a list's lines. An empty control gives null
 * where the field is nullable, else undefined (the server's default; an error if required).
 * @param {Field} f @param {Raw} raw @returns {{value?: any, error?: string}}
 */
export function coerce(f, raw) {
  const blank = raw === undefined || (typeof raw === 'string' && raw.trim() === '') ||
    (Array.isArray(raw) && raw.every((part) => String(part).trim() === ''));
  if (f.kind === 'const') return { value: f.options?.[0] };
  if (f.kind === 'boolean') {
    if (typeof raw === 'boolean') return { value: raw };
    if (blank) return f.nullable ? { value: null } : f.required ? { error: `${f.label} is required` } : {};
    if (raw === 'true' || raw === 'on') return { value: true };
    if (raw === 'false' || raw === 'off') return { value: false };
    return { error: `${f.label} must be on or off` };
  }
  if (blank) {
    if (f.nullable) return { value: null };
    if (f.required) return { error: `${f.label} is required` };
    return {};
  }
  if (f.kind === 'number' || f.kind === 'integer') {
    const text = String(raw).trim().replace(/^\+/, '').replace(/\u2212/g, '-');
    const value = /^-?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$/i.test(text) ? Number(text) : NaN;
    if (!Number.isFinite(value)) return { error: `${f.label} must be a number` };
    return { value };
  }
  if (f.kind === 'enum') {
    const hit = (f.options || []).find((option) => String(option) === String(raw));
    return hit === undefined ? { error: `${f.label} must be one of ${(f.options || []).join(', ')}` } : { value: hit };
  }
  if (f.kind === 'string') return { value: String(raw) };
  if (f.kind === 'vector') {
    const parts = Array.isArray(raw) ? raw : String(raw).split(/[\s,;]+/).filter(Boolean);
    const items = /** @type {Field[]} */ (f.items);
    if (parts.length !== items.length) return { error: `${f.label} needs ${items.length} numbers` };
    const values = [];
    for (let i = 0; i < items.length; i += 1) {
      const one = coerce({ ...items[i], label: `${f.label} ${items[i].label}`, nullable: false, required: true }, parts[i]);
      if (one.error) return one;
      values.push(one.value);
    }
    return { value: values };
  }
  if (f.kind === 'list') {
    const item = /** @type {Field[]} */ (f.items)[0];
    const lines = String(raw).split('\n').map((line) => line.trim()).filter(Boolean);
    const values = [];
    for (let i = 0; i < lines.length; i += 1) {
      const one = coerce({ ...item, label: `${f.label}, line ${i + 1}:`, required: true, nullable: false }, lines[i]);
      if (one.error) return one;
      values.push(one.value);
    }
    return { value: values };
  }
  if (f.kind === 'json') {
    try {
      return { value: JSON.parse(String(raw)) };
    } catch {
      return { error: `${f.label} is not JSON` };
    }
  }
  return { error: `${f.label}: cannot be typed here` };
}

/**
 * The JSON parameters from what the controls hold, by field name (a group's and a choice's
 * members under their own names; a choice's selected member under the choice's name).
 * @param {Field[]} fields @param {Object<string, Raw>} raw
 * @returns {{values: Object<string, any>, errors: Errors}}
 */
export function valuesOf(fields, raw) {
  /** @type {Errors} */
  const errors = {};
  /** @param {Field[]} list @returns {Object<string, any>} */
  const collect = (list) => {
    /** @type {Object<string, any>} */
    const out = {};
    for (const f of list) {
      if (f.kind === 'group') {
        out[f.key] = collect(/** @type {Field[]} */ (f.fields));
        continue;
      }
      if (f.kind === 'choice') {
        const chosen = raw[f.name];
        const variant = (f.variants || []).find((v) => v.value === chosen);
        if (!variant) {
          if (chosen === undefined || chosen === '') {
            if (f.nullable) out[f.key] = null;
            else if (f.required) errors[f.name] = `${f.label} is required`;
          } else {
            errors[f.name] = `${f.label} must be one of ${(f.options || []).join(', ')}`;
          }
          continue;
        }
        out[f.key] = collect(variant.fields);
        continue;
      }
      const one = coerce(f, raw[f.name]);
      if (one.error) errors[f.name] = one.error;
      else if ('value' in one && one.value !== undefined) out[f.key] = one.value;
    }
    return out;
  };
  return { values: collect(fields), errors };
}

/**
 * What the controls show for a value (the inverse of valuesOf), by field name.
 * @param {Field[]} fields @param {Object<string, any>} values (missing: the defaults)
 * @returns {Object<string, Raw>}
 */
export function rawOf(fields, values = {}) {
  /** @type {Object<string, Raw>} */
  const raw = {};
  /** @param {Field[]} list @param {any} source */
  const walk = (list, source) => {
    for (const f of list) {
      const given = source && typeof source === 'object' && f.key in source ? source[f.key] : undefined;
      const value = given === undefined ? f.default : given;
      if (f.kind === 'group') walk(/** @type {Field[]} */ (f.fields), value);
      else if (f.kind === 'choice') {
        const tag = value && typeof value === 'object' ? String(value[/** @type {string} */ (f.discriminator)]) : '';
        const variants = f.variants || [];
        const chosen = variants.find((v) => v.value === tag) || (f.nullable ? null : variants[0]);
        raw[f.name] = chosen ? chosen.value : '';
        for (const variant of variants) walk(variant.fields, variant === chosen ? value : undefined);
      } else if (f.kind === 'boolean') raw[f.name] = value === undefined || value === null ? false : Boolean(value);
      else if (f.kind === 'vector') {
        raw[f.name] = Array.isArray(value) ? value.map((v) => String(v))
          : /** @type {string[]} */ (Array(f.length ?? 0).fill(''));
      } else if (f.kind === 'list') {
        raw[f.name] = Array.isArray(value)
          ? value.map((v) => (Array.isArray(v) ? v.join(', ') : String(v))).join('\n') : '';
      } else if (f.kind === 'json') raw[f.name] = value === undefined ? '' : JSON.stringify(value);
      else raw[f.name] = value === undefined || value === null ? '' : String(value);
    }
  };
  walk(fields, values);
  return raw;
}

// ----- checks -----

/** The range of a number field in words ("from 0 to 64 px", "greater than 0, at most
 *  10000"); '' when unbounded. @param {Field} f */
export function rangeText(f) {
  const low = f.min === null ? '' : f.exclusiveMin ? `greater than ${shown(f, f.min)}` : `at least ${shown(f, f.min)}`;
  const high = f.max === null ? '' : f.exclusiveMax ? `less than ${shown(f, f.max)}` : `at most ${shown(f, f.max)}`;
  const whole = f.kind === 'integer' ? 'a whole number' : '';
  if (!f.exclusiveMin && !f.exclusiveMax && f.min !== null && f.max !== null) {
    return `${whole ? `${whole} ` : ''}from ${f.min} to ${shown(f, f.max)}`;
  }
  return [whole, low, high].filter(Boolean).join(', ');
}

/** @param {Field} f @param {number} value @returns {string | null} */
function numberProblem(f, value) {
  if (typeof value !== 'number' || !Number.isFinite(value)) return `${f.label} must be a number`;
  if (f.kind === 'integer' && !Number.isInteger(value)) return `${f.label} must be a whole number`;
  if (f.min !== null && (f.exclusiveMin ? !(value > f.min) : !(value >= f.min))) {
    return `${f.label} must be ${f.exclusiveMin ? 'greater than' : 'at least'} ${shown(f, f.min)}`;
  }
  if (f.max !== null && (f.exclusiveMax ? !(value < f.max) : !(value <= f.max))) {
    return `${f.label} must be ${f.exclusiveMax ? 'less than' : 'at most'} ${shown(f, f.max)}`;
  }
  return null;
}

/** What is wrong with one value, or null. @param {Field} f @param {any} value
 *  @param {Errors} errors where a group's and a choice's members put theirs @returns {string | null} */
function problem(f, value, errors) {
  if (value === null) return f.nullable || f.kind === 'json' ? null : `${f.label} must be given`;
  switch (f.kind) {
    case 'number':
    case 'integer':
      return numberProblem(f, value);
    case 'boolean':
      return typeof value === 'boolean' ? null : `${f.label} must be on or off`;
    case 'const':
      return value === f.options?.[0] ? null : `${f.label} must be ${f.options?.[0]}`;
    case 'enum':
      return (f.options || []).includes(value) ? null : `${f.label} must be one of ${(f.options || []).join(', ')}`;
    case 'string': {
      if (typeof value !== 'string') return `${f.label} must be text`;
      if (f.minLength !== null && [...value].length < f.minLength) return `${f.label} needs at least ${f.minLength} characters`;
      if (f.maxLength !== null && [...value].length > f.maxLength) return `${f.label} takes at most ${f.maxLength} characters`;
      if (f.pattern !== null && !new RegExp(f.pattern, 'u').test(value)) return `${f.label} has characters it does not take`;
      return null;
    }
    case 'vector': {
      const items = /** @type {Field[]} */ (f.items);
      if (!Array.isArray(value) || value.length !== items.length) return `${f.label} needs ${items.length} numbers`;
      for (let i = 0; i < items.length; i += 1) {
        const bad = numberProblem({ ...items[i], label: `${f.label} ${items[i].label}` }, value[i]);
        if (bad) return bad;
      }
      return null;
    }
    case 'list': {
      if (!Array.isArray(value)) return `${f.label} must be a list`;
      if (f.minItems !== null && value.length < f.minItems) return `${f.label} needs at least ${f.minItems} entries (one per line), not ${value.length}`;
      if (f.maxItems !== null && value.length > f.maxItems) return `${f.label} takes at most ${f.maxItems} entries, not ${value.length}`;
      const item = /** @type {Field[]} */ (f.items)[0];
      for (let i = 0; i < value.length; i += 1) {
        const bad = problem({ ...item, label: `${f.label}, line ${i + 1}:`, nullable: false }, value[i], {});
        if (bad) return bad;
      }
      return null;
    }
    case 'group':
      if (typeof value !== 'object' || Array.isArray(value)) return `${f.label} must be an object`;
      Object.assign(errors, checkObject(/** @type {Field[]} */ (f.fields), value, f.name));
      return null;
    case 'choice': {
      if (typeof value !== 'object' || Array.isArray(value)) return `${f.label} must be an object`;
      const tag = value[/** @type {string} */ (f.discriminator)];
      const variant = (f.variants || []).find((v) => v.value === tag);
      if (!variant) return `${f.label} must be one of ${(f.options || []).join(', ')}`;
      Object.assign(errors, checkObject(variant.fields, value, `${f.name}.${variant.value}`));
      return null;
    }
    default:
      return null; // json: the server says
  }
}

/** @param {Field[]} fields @param {Object<string, any>} values @param {string} prefix
 *  @returns {Errors} */
function checkObject(fields, values, prefix) {
  /** @type {Errors} */
  const errors = {};
  const known = new Set(fields.map((f) => f.key));
  for (const key of Object.keys(values)) {
    if (!known.has(key)) errors[prefix ? `${prefix}.${key}` : key] = `${key} is not a parameter here`;
  }
  for (const f of fields) {
    const value = values[f.key];
    if (value === undefined) {
      if (f.required) errors[f.name] = `${f.label} is required`;
      continue;
    }
    const bad = problem(f, value, errors);
    if (bad) errors[f.name] = bad;
  }
  return errors;
}

/**
 * What is wrong with `values` (the JSON parameters) by the schema's rules, as the server
 * checks them: types, bounds (exclusive ones too), whole numbers, enums, lengths, required
 * and unknown keys. Rules across fields (a key colour required by `background: key`) are
 * the server's alone. Messages name the field by its label.
 * @param {Field[]} fields @param {Object<string, any>} values @returns {Errors}
 */
export function check(fields, values) {
  if (!values || typeof values !== 'object' || Array.isArray(values)) return { '': 'the parameters must be an object' };
  return checkObject(fields, values, '');
}

/** Every field below a list, groups and choices opened (vectors and lists as one).
 *  @param {Field[]} fields @returns {Field[]} */
export function flatFields(fields) {
  return fields.flatMap((f) => {
    if (f.kind === 'group') return [f, ...flatFields(/** @type {Field[]} */ (f.fields))];
    if (f.kind === 'choice') return [f, ...(f.variants || []).flatMap((v) => flatFields(v.fields))];
    return [f];
  });
}

/**
 * The messages of a server's 422 (an ApiError's `errors`) by the field they name: each goes
 * to the deepest field whose name starts its path below `prefix` (a vector's component to
 * the vector); anything else under ''.
 * @param {{errors?: {field: string, detail: string}[]}} error @param {Field[]} fields
 * @param {string} [prefix] @returns {Errors}
 */
export function errorsFrom(error, fields, prefix = 'form.params') {
  const names = flatFields(fields).map((f) => f.name).sort((a, b) => b.length - a.length);
  /** @type {Errors} */
  const out = {};
  for (const { field: path, detail } of error.errors || []) {
    const inner = path === prefix ? '' : path.startsWith(`${prefix}.`) ? path.slice(prefix.length + 1) : null;
    const name = inner === null ? '' : names.find((n) => inner === n || inner.startsWith(`${n}.`)) ?? '';
    out[name] = out[name] ? `${out[name]}; ${detail}` : detail;
  }
  return out;
}

// ----- the DOM -----

/**
 * @typedef {{element: HTMLElement,
 *   values: () => {params: Object<string, any>, errors: Errors},
 *   showErrors: (errors: Errors) => void}} Form
 * @typedef {{onInput?: (values: Object<string, any>, errors: Errors) => void,
 *   idPrefix?: string}} FormOptions
 */

/**
 * Labelled controls for `fields`, showing `values` (missing ones: the defaults): number
 * inputs with min/max/step, checkboxes, selects, vectors and unions in fieldsets, groups in
 * a disclosure; each with its description as help text and an error slot beside it, both
 * named by aria-describedby. A control's error shows when it is committed (change) or typed
 * far enough to judge (it holds a digit), and goes as soon as it is mended; `showErrors` shows others (the server's, by field name: see
 * errorsFrom). `values()` gives the parameters and every message (coercion and check).
 * @param {Document} doc @param {Field[]} fields @param {Object<string, any>} values
 * @param {FormOptions} [options] @returns {Form}
 */
export function renderForm(doc, fields, values, options = {}) {
  const prefix = options.idPrefix ?? 'sf-';
  const initial = rawOf(fields, values);
  /** @type {Map<string, {read: () => Raw, error: HTMLElement, controls: HTMLElement[], box: HTMLElement}>} */
  const slots = new Map();
  const root = doc.createElement('div');
  root.className = 'schema-form';
  const general = doc.createElement('p');
  general.className = 'sf-error';
  general.setAttribute('aria-live', 'polite');
  root.append(general);

  /** @param {string} name */
  const idOf = (name) => `${prefix}${name.replace(/[^A-Za-z0-9_-]/g, '-')}`;
  /** @template {keyof HTMLElementTagNameMap} K @param {K} tag @param {string} [className]
   *  @param {string} [text] @returns {HTMLElementTagNameMap[K]} */
  const make = (tag, className, text) => {
    const node = doc.createElement(tag);
    if (className) node.className = className;
    if (text) node.textContent = text;
    return node;
  };
  /** @param {Field} f */
  const helpText = (f) => {
    const parts = [];
    if (f.description) parts.push(f.description.replace(/\s+$/, '').replace(/([^.!?])$/, '$1.'));
    const range = f.kind === 'number' || f.kind === 'integer' || f.kind === 'vector' ? rangeText(f) : '';
    if (range) parts.push(`${range[0].toUpperCase()}${range.slice(1)}.`);
    if (f.kind === 'list') {
      const item = /** @type {Field[]} */ (f.items)[0];
      const what = item.kind === 'vector' ? `${item.length} numbers (${(item.items || []).map((c) => c.label).join(', ')})` : 'one value';
      parts.push(`One entry per line, each ${what}${f.minItems !== null ? `; at least ${f.minItems}` : ''}${f.maxItems !== null ? `, at most ${f.maxItems}` : ''}.`);
    }
    if (f.nullable) parts.push('Leave empty for none.');
    if (f.required) parts.push('Required.');
    return parts.join(' ');
  };
  /** Help and error paragraphs for a field, named by its controls. @param {Field} f
   *  @param {HTMLElement} box @param {HTMLElement[]} controls @param {() => Raw} read */
  const finish = (f, box, controls, read) => {
    const id = idOf(f.name);
    const help = make('p', 'sf-help', helpText(f));
    help.id = `${id}-help`;
    const error = make('p', 'sf-error');
    error.id = `${id}-error`;
    error.setAttribute('aria-live', 'polite');
    box.append(...(help.textContent ? [help] : []), error);
    const described = [help.textContent ? help.id : '', error.id].filter(Boolean).join(' ');
    for (const control of controls) control.setAttribute('aria-describedby', described);
    slots.set(f.name, { read, error, controls, box });
  };
  /** @param {Field} f @param {HTMLInputElement} input @param {string} value */
  const numberInput = (f, input, value) => {
    input.type = 'number';
    input.inputMode = f.kind === 'integer' && (f.min ?? 0) >= 0 ? 'numeric' : 'decimal';
    if (f.min !== null && !f.exclusiveMin) input.min = String(f.min);
    if (f.max !== null && !f.exclusiveMax) input.max = String(f.max);
    input.step = String(f.step ?? 'any');
    input.value = value;
    if (f.default !== undefined && f.default !== null && typeof f.default !== 'object') {
      input.placeholder = String(f.default);
    }
  };
  /** The text of a number input, or a marker where the browser holds text that is no number.
   *  @param {HTMLInputElement} input */
  const numberText = (input) => (input.validity && input.validity.badInput ? 'not a number' : input.value);

  /** @param {Field} f @param {HTMLElement} parent */
  const build = (f, parent) => {
    const id = idOf(f.name);
    const raw = initial[f.name];
    if (f.kind === 'const') return;
    if (f.kind === 'group') {
      const box = make('details', 'sf-group');
      box.dataset.field = f.name;
      const summary = make('summary', '', f.label);
      box.append(summary);
      if (f.description) box.append(make('p', 'sf-help', f.description));
      for (const child of f.fields || []) build(child, box);
      parent.append(box);
      return;
    }
    if (f.kind === 'choice') {
      const box = make('fieldset', 'sf-field sf-choice');
      box.dataset.field = f.name;
      box.append(make('legend', '', f.label));
      const label = make('label', 'sf-label', 'Kind'); // read with the legend: "Light, Kind"
      label.htmlFor = id;
      const select = make('select');
      select.id = id;
      select.name = f.name;
      if (f.nullable) select.append(new Option('None', ''));
      for (const variant of f.variants || []) select.append(new Option(variant.label, variant.value));
      select.value = String(raw ?? '');
      box.append(label, select);
      /** @type {HTMLElement[]} */
      const panels = [];
      for (const variant of f.variants || []) {
        const panel = make('div', 'sf-variant');
        panel.dataset.variant = variant.value;
        panel.hidden = variant.value !== select.value;
        for (const child of variant.fields) build(child, panel);
        panels.push(panel);
      }
      finish(f, box, [select], () => select.value);
      box.append(...panels);
      select.addEventListener('change', () => {
        for (const panel of panels) panel.hidden = panel.dataset.variant !== select.value;
      });
      parent.append(box);
      return;
    }
    if (f.kind === 'vector') {
      const box = make('fieldset', 'sf-field sf-vector');
      box.dataset.field = f.name;
      box.append(make('legend', '', f.label + (f.unit ? ` (${f.unit})` : '')));
      const row = make('div', 'sf-components');
      const parts = /** @type {string[]} */ (raw);
      /** @type {HTMLInputElement[]} */
      const inputs = (f.items || []).map((item, i) => {
        const label = make('label', 'sf-component');
        const input = make('input');
        input.id = `${id}-${i}`;
        input.name = item.name;
        numberInput(item, input, parts[i] ?? '');
        input.placeholder = '';
        label.append(make('span', '', item.label), input);
        input.setAttribute('aria-label', `${f.label} ${item.label}`);
        row.append(label);
        return input;
      });
      box.append(row);
      finish(f, box, inputs, () => inputs.map(numberText));
      parent.append(box);
      return;
    }
    const box = make('div', `sf-field sf-${f.kind}`);
    box.dataset.field = f.name;
    const label = make('label', 'sf-label', f.label);
    label.htmlFor = id;
    if (f.unit) label.append(' ', make('span', 'sf-unit', `(${f.unit})`));
    if (f.kind === 'boolean') {
      const input = make('input');
      input.type = 'checkbox';
      input.id = id;
      input.name = f.name;
      input.checked = raw === true;
      const line = make('div', 'sf-check');
      line.append(input, label);
      box.append(line);
      finish(f, box, [input], () => input.checked);
    } else if (f.kind === 'enum') {
      const select = make('select');
      select.id = id;
      select.name = f.name;
      if (f.nullable || f.default === undefined) select.append(new Option(f.nullable ? 'None' : 'Choose…', ''));
      for (const option of f.options || []) select.append(new Option(String(option).replace(/_/g, ' '), String(option)));
      select.value = String(raw ?? '');
      box.append(label, select);
      finish(f, box, [select], () => select.value);
    } else if (f.kind === 'list' || f.kind === 'json') {
      const area = make('textarea');
      area.id = id;
      area.name = f.name;
      area.rows = Math.max(3, Math.min(8, String(raw ?? '').split('\n').length + 1));
      area.spellcheck = false;
      area.value = String(raw ?? '');
      if (f.kind === 'list' && f.items?.[0].kind === 'vector') {
        area.placeholder = (f.items[0].items || []).map((c) => c.label).join(', ');
      }
      box.append(label, area);
      finish(f, box, [area], () => area.value);
    } else {
      const input = make('input');
      input.id = id;
      input.name = f.name;
      if (f.kind === 'number' || f.kind === 'integer') numberInput(f, input, String(raw ?? ''));
      else {
        input.type = 'text';
        input.value = String(raw ?? '');
        if (f.maxLength !== null) input.maxLength = f.maxLength;
      }
      box.append(label, input);
      finish(f, box, [input], () => (input.type === 'number' ? numberText(input) : input.value));
    }
    parent.append(box);
  };

  for (const f of fields) build(f, root);

  /** @returns {Object<string, Raw>} */
  const readAll = () => {
    /** @type {Object<string, Raw>} */
    const raw = {};
    for (const [name, slot] of slots) raw[name] = slot.read();
    return raw;
  };
  const current = () => {
    const { values: parsed, errors } = valuesOf(fields, readAll());
    return { parsed, errors: { ...check(fields, parsed), ...errors } };
  };
  /** @param {string} name @param {string} message */
  const mark = (name, message) => {
    const slot = slots.get(name);
    if (!slot) return;
    slot.error.textContent = message;
    for (const control of slot.controls) control.toggleAttribute('aria-invalid', Boolean(message));
    slot.box.classList.toggle('sf-invalid', Boolean(message));
    // a message inside a closed group opens it
    for (let node = slot.box.parentElement; message && node && node !== root; node = node.parentElement) {
      if (node instanceof HTMLDetailsElement && !node.open) node.open = true;
    }
  };
  /** @param {Errors} errors */
  const show = (errors) => {
    for (const name of slots.keys()) mark(name, errors[name] || '');
    general.textContent = Object.entries(errors).filter(([name]) => !slots.has(name))
      .map(([, message]) => message).join('; ');
  };
  /** A committed control shows its message; any control that is mended loses its own.
   *  @param {Event} event @param {boolean} committed */
  const changed = (event, committed) => {
    const { parsed, errors } = current();
    const box = /** @type {HTMLElement} */ (event.target).closest('[data-field]');
    const name = box instanceof HTMLElement ? box.dataset.field || '' : '';
    // committed, or typed far enough to judge (a digit in it): shown while typing, so that
    // no message appears at blur and moves the button the pointer is pressing
    const typed = /** @type {HTMLInputElement} */ (event.target).value;
    if (committed || (typeof typed === 'string' && /\d/.test(typed))) mark(name, errors[name] || '');
    for (const [other, slot] of slots) if (slot.error.textContent && !errors[other]) mark(other, '');
    options.onInput?.(parsed, errors);
  };
  root.addEventListener('input', (event) => changed(event, false));
  root.addEventListener('change', (event) => changed(event, true));

  return {
    element: root,
    values: () => {
      const { parsed, errors } = current();
      return { params: parsed, errors };
    },
    showErrors: show,
  };
}
