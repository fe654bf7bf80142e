// @ts-check
// The builder form's pure parts over the real parameter schemas of every builder (as
// GET /api/v1/shape-maps gives them): the fields, the strings → JSON values, and check()
// against pydantic's own verdict on the same values (the server's rules, one Python run).

import assert from 'node:assert/strict';
import { before, test } from 'node:test';

import { check, coerce, errorsFrom, fieldsOf, flatFields, rawOf, unitOf, valuesOf } from '../../editor/schema_form.js';
import { pyValue, python } from '../python.js';

/** @typedef {import('../../editor/schema_form.js').Field} Field */

/** @type {Object<string, any>} */
let schemas;

const SCHEMAS = `
import json
from server.scene.builders.mesh import MeshParams
from server.scene.builders.registry import BUILDERS
schemas = {name: b.params.model_json_schema() for name, b in BUILDERS.items()}
schemas["mesh"] = MeshParams.model_json_schema()  # GET /shape-maps lists it too
print(json.dumps(schemas))
`;

before(() => {
  schemas = python(SCHEMAS);
});

/** Values for the required parameters (they have no default). @type {Object<string, any>} */
const REQUIRED = {
  photometric: { light_dirs: [[0, 0, 1], [1, 0, 1], [0, 1, 1]] },
  extract: { light: { kind: 'point', position: [10, 20, 30] } },
};

/** @param {string} name */
function fields(name) {
  return fieldsOf(schemas[name]);
}

/** @param {Field[]} list @param {string} name @returns {Field} */
function find(list, name) {
  const hit = flatFields(list).find((f) => f.name === name);
  assert.ok(hit, `no field ${name}`);
  return hit;
}

test('every property of every builder becomes a field the form can show', () => {
  assert.ok(Object.keys(schemas).length >= 9, Object.keys(schemas).join(', '));
  for (const [name, schema] of Object.entries(schemas)) {
    const list = fieldsOf(schema);
    assert.deepEqual(list.map((f) => f.key), Object.keys(schema.properties), name);
    for (const f of flatFields(list)) {
      assert.notEqual(f.kind, 'json', `${name}.${f.name}: no control for its schema`);
      assert.ok(f.label && !/_/.test(f.label), `${name}.${f.name}: label ${f.label}`);
      if (f.kind === 'number' || f.kind === 'integer') assert.ok(f.step === 'any' || (typeof f.step === 'number' && f.step > 0));
    }
    for (const f of list) {
      const property = schema.properties[f.key];
      if ('default' in property) assert.deepEqual(f.default, property.default, `${name}.${f.key} default`);
      assert.equal(f.required, (schema.required || []).includes(f.key), `${name}.${f.key} required`);
    }
  }
});

test("height's strength: an exclusive minimum 0, a maximum 10000, in px, default 16", () => {
  const strength = find(fields('height'), 'strength');
  assert.equal(strength.kind, 'number');
  assert.equal(strength.label, 'Strength');
  assert.equal(strength.min, 0);
  assert.equal(strength.exclusiveMin, true);
  assert.equal(strength.max, 10000);
  assert.equal(strength.exclusiveMax, false);
  assert.equal(strength.unit, 'px');
  assert.equal(strength.default, 16);
  assert.equal(strength.step, 1);
  const smoothing = find(fields('height'), 'smoothing_px');
  assert.equal(smoothing.label, 'Smoothing');
  assert.equal(smoothing.unit, 'px');
});

test('vectors, nullable tuples, lists, groups and unions are described', () => {
  const inflate = fields('inflate');
  const key = find(inflate, 'key_color');
  assert.equal(key.kind, 'vector');
  assert.equal(key.nullable, true);
  assert.equal(key.length, 3);
  assert.deepEqual(key.items?.map((c) => c.label), ['R', 'G', 'B']);
  assert.equal(key.min, 0);
  assert.equal(key.max, 1);
  assert.deepEqual(find(inflate, 'background').options, ['alpha', 'key']);
  assert.equal(find(inflate, 'slope').exclusiveMin, true);

  const dirs = find(fields('photometric'), 'light_dirs');
  assert.equal(dirs.kind, 'list');
  assert.equal(dirs.required, true);
  assert.equal(dirs.minItems, 3);
  assert.equal(dirs.maxItems, 32);
  assert.equal(dirs.items?.[0].kind, 'vector');

  const extract = fields('extract');
  const light = find(extract, 'light');
  assert.equal(light.kind, 'choice');
  assert.equal(light.discriminator, 'kind');
  assert.deepEqual(light.options, ['point', 'directional']);
  assert.equal(find(extract, 'light.point.position').kind, 'vector');
  assert.equal(find(extract, 'light.directional.angular_radius_deg').unit, 'deg');
  assert.equal(find(extract, 'material').kind, 'group');
  assert.equal(find(extract, 'material').label, 'Material');
  assert.equal(find(extract, 'material.n').kind, 'integer');
  assert.equal(find(extract, 'material.s').exclusiveMin, true);
  assert.equal(find(extract, 'material.shininess').default, 50);
  assert.equal(find(extract, 'render.ao_directions').label, 'AO directions');
  assert.equal(find(extract, 'dark_factor').exclusiveMax, true);
  assert.equal(find(extract, 'dark_factor').unit, null); // "an unlit pixel" names no unit
  assert.equal(find(inflate, 'softness').unit, null);
  assert.equal(find(extract, 'material.env_distance_px').label, 'Environment distance');
  assert.equal(dirs.label, 'Light directions');

  const mesh = fields('mesh');
  const width = find(mesh, 'width_px');
  assert.equal(width.kind, 'integer');
  assert.equal(width.nullable, true);
  assert.equal(width.unit, 'px');
  assert.equal(find(mesh, 'crease_deg').unit, 'deg');
  assert.equal(find(fields('photo-rg'), 'white_percentile').unit, '%');
});

test('units are read from names and descriptions, not guessed from a word in passing', () => {
  assert.equal(unitOf('margin_px', ''), 'px');
  assert.equal(unitOf('angle_deg', ''), 'deg');
  assert.equal(unitOf('strength', 'height in canvas pixels of a white pixel'), 'px');
  assert.equal(unitOf('detail', 'bright strokes bulge by about `detail` pixels per unit of luminance'), null);
  assert.equal(unitOf('tolerance', 'up to which a pixel is background'), null);
  assert.equal(unitOf('softness', 'the ramp over which keyed pixels go from transparent to opaque'), null);
  assert.equal(unitOf('blur', 'Gaussian blur (sigma, in pixels) of the luminance'), 'px');
  assert.equal(unitOf('spread', 'an angle in degrees'), 'deg');
  assert.equal(unitOf('share', 'a share in %'), '%');
});

test('out-of-range and wrong-type values give a message naming the field', () => {
  const height = fields('height');
  assert.deepEqual(check(height, {}), {});
  assert.deepEqual(check(height, { strength: 10000, invert: true, smoothing_px: 0 }), {});
  assert.match(check(height, { strength: -1 }).strength, /^Strength must be greater than 0/);
  assert.match(check(height, { strength: 0 }).strength, /Strength/);
  assert.match(check(height, { strength: 10000.5 }).strength, /^Strength must be at most 10000/);
  assert.match(check(height, { strength: 'a lot' }).strength, /Strength must be a number/);
  assert.match(check(height, { invert: 'yes' }).invert, /Invert/);
  assert.match(check(height, { strengh: 3 }).strengh, /not a parameter/);
  const inflate = fields('inflate');
  assert.match(check(inflate, { key_color: [0, 0, 2] }).key_color, /^Key color B must be at most 1/);
  assert.match(check(inflate, { key_color: [0, 0] }).key_color, /Key color needs 3 numbers/);
  assert.deepEqual(check(inflate, { key_color: null }), {});
  assert.match(check(inflate, { background: 'green' }).background, /Background must be one of alpha, key/);
  const photometric = fields('photometric');
  assert.match(check(photometric, {}).light_dirs, /Light directions is required/);
  assert.match(check(photometric, { light_dirs: [[0, 0, 1]] }).light_dirs, /at least 3/);
  const extract = fields('extract');
  const light = { kind: 'point', position: [1, 2, 3] };
  assert.deepEqual(check(extract, { light }), {});
  assert.match(check(extract, { light, material: { n: 1.5 } })['material.n'], /N must be a whole number/);
  assert.match(check(extract, { light: { ...light, color: [0, 0, 3] } })['light.point.color'], /Color B/);
  assert.match(check(extract, { light: { kind: 'spot' } }).light, /Light must be one of point, directional/);
});

/**
 * Values to try on each field: the bounds, just past them, the wrong type.
 * @param {Field} f @returns {any[]}
 */
function trials(f) {
  if (f.kind === 'number' || f.kind === 'integer') {
    /** @type {any[]} */
    const out = ['abc', 'x'.repeat(3)];
    const step = f.kind === 'integer' ? 1 : 0.001;
    if (f.min !== null) out.push(f.min, f.min - step, f.min + step);
    if (f.max !== null) out.push(f.max, f.max + step, f.max - step);
    if (f.kind === 'integer') out.push(1.5);
    return out;
  }
  if (f.kind === 'boolean') return [true, false, 'maybe'];
  if (f.kind === 'enum') return [...(f.options || []), 'nope', 3];
  if (f.kind === 'vector') {
    const inside = (f.items || []).map((c) => (c.min !== null ? c.min + (c.exclusiveMin ? 0.5 : 0) : 0.5));
    /** @type {any[]} */
    const out = [inside, inside.slice(1), [...inside, 0], inside.map(() => 'q')];
    (f.items || []).forEach((c, i) => {
      const { min, max } = c;
      if (max !== null) out.push(inside.map((v, j) => (i === j ? max + 0.25 : v)));
      if (min !== null) out.push(inside.map((v, j) => (i === j ? min - 0.25 : v)));
    });
    if (f.nullable) out.push(null);
    return out;
  }
  if (f.kind === 'list') return [[], [[0, 0, 1], [1, 0, 1]], [[0, 0, 1], [1, 0, 1], [0, 1]], Array(33).fill([0, 0, 1])];
  return [];
}

/** Put `value` at a field's place in a copy of `base` (a union member's field: only when
 *  that member is chosen). @param {any} base @param {Field[]} list @param {Field} target @param {any} value */
function withValue(base, list, target, value) {
  const copy = JSON.parse(JSON.stringify(base));
  /** @param {Field[]} fs @param {any} into @returns {boolean} */
  const place = (fs, into) => {
    for (const f of fs) {
      if (f === target) {
        into[f.key] = value;
        return true;
      }
      if (f.kind === 'group') {
        into[f.key] = into[f.key] ?? {};
        if (place(f.fields || [], into[f.key])) return true;
        if (!Object.keys(into[f.key]).length) delete into[f.key];
      }
      if (f.kind === 'choice' && into[f.key]) {
        const variant = (f.variants || []).find((v) => v.value === into[f.key][f.discriminator || '']);
        if (variant && place(variant.fields, into[f.key])) return true;
      }
    }
    return false;
  };
  return place(list, copy) ? copy : null;
}

test("check() agrees with the server's pydantic models on every field's edge values", () => {
  /** @type {{builder: string, values: any, ours: string[]}[]} */
  const cases = [];
  for (const name of Object.keys(schemas)) {
    const list = fields(name);
    const base = REQUIRED[name] || {};
    cases.push({ builder: name, values: base, ours: Object.keys(check(list, base)) });
    cases.push({ builder: name, values: { ...base, unknown_param: 1 }, ours: Object.keys(check(list, { ...base, unknown_param: 1 })) });
    for (const f of flatFields(list)) {
      for (const value of trials(f)) {
        const values = withValue(base, list, f, value);
        if (values) cases.push({ builder: name, values, ours: Object.keys(check(list, values)).sort() });
      }
    }
  }
  assert.ok(cases.length > 300, `${cases.length} cases`);
  const verdicts = python(`
import json
from pydantic import ValidationError
from server.scene.builders.mesh import MeshParams
from server.scene.builders.registry import BUILDERS
models = {name: b.params for name, b in BUILDERS.items()}
models["mesh"] = MeshParams
out = []
for case in ${pyValue(cases.map(({ builder, values }) => ({ builder, values })))}:
    try:
        models[case["builder"]].model_validate(case["values"])
        out.append([])
    except ValidationError as error:
        out.append([[".".join(str(p) for p in e["loc"]), e["type"]] for e in error.errors()])
print(json.dumps(out))
`);
  /** @type {string[]} */
  const disagreements = [];
  /** @type {string[]} */
  const acrossFields = [];
  cases.forEach((c, i) => {
    const list = fields(c.builder);
    const objects = new Set(['', ...flatFields(list).filter((f) => f.kind === 'group').map((f) => f.name)]);
    // a model's own validator (ramp_lo below ramp_hi, a key colour for background "key")
    // relates several fields: the server alone says it (a value_error on the object)
    const own = verdicts[i].filter((/** @type {[string, string]} */ [loc, type]) => !(type === 'value_error' && objects.has(loc)));
    if (own.length < verdicts[i].length) acrossFields.push(`${c.builder} ${JSON.stringify(c.values)}`);
    const theirs = Object.keys(errorsFrom({ errors: own.map((/** @type {[string, string]} */ [loc]) => ({ field: loc ? `form.params.${loc}` : 'form.params', detail: '' })) }, list)).sort();
    // ours names an unknown key by itself; the server does too (extra_forbidden at its loc)
    const ours = c.ours.map((n) => (flatFields(list).some((f) => f.name === n) ? n : ''));
    if (JSON.stringify([...new Set(ours)].sort()) !== JSON.stringify(theirs)) {
      disagreements.push(`${c.builder} ${JSON.stringify(c.values)}: ours ${JSON.stringify(c.ours)}, pydantic ${JSON.stringify(verdicts[i])}`);
    }
  });
  assert.deepEqual(disagreements, []);
  assert.ok(acrossFields.length < 20, acrossFields.join('\n')); // the rest agree field by field
});

test("the form's strings become JSON values, and the defaults go round", () => {
  const height = fields('height');
  assert.deepEqual(valuesOf(height, { strength: '24.5', invert: true, smoothing_px: '' }),
    { values: { strength: 24.5, invert: true }, errors: {} });
  assert.deepEqual(valuesOf(height, { strength: 'abc', invert: false }).errors, { strength: 'Strength must be a number' });
  assert.deepEqual(valuesOf(height, { strength: '1e2', invert: false }).values, { strength: 100, invert: false });
  assert.deepEqual(valuesOf(height, { strength: '−3' }).values, { strength: -3 }); // a typographic minus
  const inflate = fields('inflate');
  assert.deepEqual(coerce(find(inflate, 'key_color'), ['', '', '']), { value: null });
  assert.deepEqual(coerce(find(inflate, 'key_color'), ['0', '1', '0.5']), { value: [0, 1, 0.5] });
  assert.match(String(coerce(find(inflate, 'key_color'), ['0', 'x', '0.5']).error), /Key color G must be a number/);
  assert.deepEqual(coerce(find(inflate, 'background'), 'key'), { value: 'key' });
  const dirs = find(fields('photometric'), 'light_dirs');
  assert.deepEqual(coerce(dirs, '0, 0, 1\n1 0 1\n\n0,1,1'), { value: [[0, 0, 1], [1, 0, 1], [0, 1, 1]] });
  assert.match(String(coerce(dirs, '0, 0, 1\n1 0').error), /line 2: needs 3 numbers/);
  assert.match(String(coerce(dirs, '').error), /required/);
  const extract = fields('extract');
  const raw = rawOf(extract, REQUIRED.extract);
  assert.equal(raw.light, 'point');
  raw['light.point.position'] = ['1', '2', '3'];
  raw['material.s0'] = '2';
  const { values, errors } = valuesOf(extract, raw);
  assert.deepEqual(errors, {});
  assert.deepEqual(values.light.position, [1, 2, 3]);
  assert.equal(values.light.kind, 'point');
  assert.equal(values.material.s0, 2);
  assert.deepEqual(check(extract, values), {});
  raw.light = 'directional';
  assert.match(valuesOf(extract, raw).errors['light.directional.direction'], /Direction is required/);
  for (const name of Object.keys(schemas)) {
    const list = fields(name);
    const given = REQUIRED[name] || {};
    const again = valuesOf(list, rawOf(list, given));
    assert.deepEqual(again.errors, {}, name);
    assert.deepEqual(check(list, again.values), {}, name);
    for (const f of list) {
      if (f.default !== undefined && f.default !== null) assert.deepEqual(again.values[f.key], f.default, `${name}.${f.key}`);
    }
  }
});

test("a server's 422 goes to the field it names (a component to its vector)", () => {
  const extract = fields('extract');
  const error = { errors: [
    { field: 'form.params.light.point.position.2', detail: 'Field required' },
    { field: 'form.params.material.n', detail: 'Input should be a valid integer' },
    { field: 'form.params', detail: 'key_color is required' },
    { field: 'form.images.0', detail: 'not an image' },
  ] };
  assert.deepEqual(errorsFrom(error, extract), {
    'light.point.position': 'Field required',
    'material.n': 'Input should be a valid integer',
    '': 'key_color is required; not an image',
  });
});
