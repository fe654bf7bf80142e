// @ts-check
// checkDocument on documents that pydantic dumped: it accepts them, and it names the path
// of every field when that field is missing (so its field names are server.scene.model's,
// all of them) or of the wrong type.
import test from 'node:test';
import assert from 'node:assert/strict';
import { checkDocument, SCHEMA_VERSION } from '../../render/scene/model.js';
import { python } from '../python.js';

const PY = python(String.raw`
import json
from server.scene.model import Canvas, DirectionalLight, Document, Layer, PointLight
doc = Document(id='d', canvas=Canvas(width=8, height=6),
               lights=[PointLight(position=(1.0, 2.0, 3.0)), DirectionalLight(direction=(1.0, 0.0, 1.0))],
               layers=[Layer(id='a', channels={'shape': 'k', 'depth': 'z'}), Layer(id='b', channels={'shape': 'k', 'dark': 'd', 'light': 'l'})])
print(json.dumps({'doc': doc.model_dump(mode='json'), 'schema_version': doc.schema_version}))
`);

/**
 * Every path to an object field of ``value``, as checkDocument writes paths.
 *
 * @param {unknown} value
 * @param {string} path
 * @returns {string[][]} paths as lists of keys (numbers for array items)
 */
function fieldPaths(value, path = 'document') {
  if (Array.isArray(value)) return value.flatMap((item, i) => (typeof item === 'object' ? fieldPaths(item, `${path}[${i}]`) : []));
  if (typeof value !== 'object' || value === null) return [];
  return Object.entries(value).flatMap(([key, inner]) => [[`${path}.${key}`], ...fieldPaths(inner, `${path}.${key}`)]);
}

/**
 * A copy of ``doc`` with ``change`` applied at ``path`` (``document.layers[0].z``).
 *
 * @param {any} doc
 * @param {string} path
 * @param {(parent: any, key: string | number) => void} change
 * @returns {any}
 */
function edited(doc, path, change) {
  const copy = structuredClone(doc);
  const keys = path.replace(/^document\.?/, '').match(/[^.[\]]+/g) ?? [];
  let parent = copy;
  for (const key of keys.slice(0, -1)) parent = parent[/^\d+$/.test(key) ? Number(key) : key];
  const last = /** @type {string} */ (keys[keys.length - 1]);
  change(parent, /^\d+$/.test(last) ? Number(last) : last);
  return copy;
}

test('checkDocument: a dumped document passes and is returned as it is', () => {
  assert.equal(SCHEMA_VERSION, PY.schema_version);
  const doc = structuredClone(PY.doc);
  assert.equal(checkDocument(doc), doc);
});

test('checkDocument: every field of the model is required by name', () => {
  const optional = /\.channels\.(depth|dark|light)$/;
  for (const [path] of fieldPaths(PY.doc)) {
    const doc = edited(PY.doc, path, (parent, key) => delete parent[key]);
    if (optional.test(path)) {
      // optional channels, but dark and light come together
      if (path.endsWith('depth')) assert.doesNotThrow(() => checkDocument(doc), path);
      else assert.throws(() => checkDocument(doc), { message: /channels 'dark' and 'light' come together/ }, path);
      continue;
    }
    const expected = path === 'document.schema_version' ? /^document\.schema_version: unsupported schema_version missing/ : `${path}: missing`;
    assert.throws(() => checkDocument(doc), { message: expected }, path);
  }
});

test('checkDocument: wrong types and values name the first bad field', () => {
  /** @type {[string, unknown, RegExp | string][]} */
  const cases = [
    ['document.layers[0].placement.scale', 'x', 'document.layers[0].placement.scale: expected a number > 0, got "x"'],
    ['document.layers[0].placement.scale', 0, 'document.layers[0].placement.scale: expected a number > 0, got 0'],
    ['document.layers[1].placement.flip_x', 1, 'document.layers[1].placement.flip_x: expected true or false, got 1'],
    ['document.layers[0].material.fresnel', 'glass', /^document\.layers\[0\]\.material\.fresnel: expected one of 'mock3d', 'shapemap', 'schlick', got "glass"$/],
    ['document.layers[0].material.n', 1.5, 'document.layers[0].material.n: expected an integer, got 1.5'],
    ['document.layers[0].material.color', [1, 1], 'document.layers[0].material.color: expected 3 finite numbers, got [1,1]'],
    ['document.layers[0].tilt', [0, null], 'document.layers[0].tilt: expected 2 finite numbers, got [0,null]'],
    ['document.layers[0].shape_import.blue', 'depth', /^document\.layers\[0\]\.shape_import\.blue: expected one of/],
    ['document.layers[0].channels.glow', 'k', /^document\.layers\[0\]\.channels\.glow: not a channel kind/],
    ['document.layers[0].channels.depth', 3, 'document.layers[0].channels.depth: expected an image key, got 3'],
    ['document.layers[0].channels', [], 'document.layers[0].channels: expected an object, got []'],
    ['document.layers[1].channels.albedo', 'a', "document.layers[1].channels: give either 'albedo' or 'dark' and 'light', not both"],
    ['document.layers[1].id', 'a', 'document.layers: layer ids must be unique; repeated: a'],
    ['document.lights[0].kind', 'spot', 'document.lights[0].kind: expected \'point\' or \'directional\', got "spot"'],
    ['document.lights[0].position', [1, 2, Infinity], 'document.lights[0].position: expected 3 finite numbers, got [1,2,null]'],
    ['document.lights[1].direction', 'up', 'document.lights[1].direction: expected 3 finite numbers, got "up"'],
    ['document.lights[1]', 7, 'document.lights[1]: expected an object, got 7'],
    ['document.canvas.width', 0, 'document.canvas.width: expected an integer ≥ 1, got 0'],
    ['document.background.image', 5, 'document.background.image: expected an image key or null, got 5'],
    ['document.background.color', [1, 1, 1], 'document.background.color: expected 4 finite numbers, got [1,1,1]'],
    ['document.render.ao', 'ssao', /^document\.render\.ao: expected one of 'off', 'horizon', 'divergence', 'multiscale'/],
    ['document.render.step_px', -1, 'document.render.step_px: expected a number > 0, got -1'],
    ['document.layers', {}, 'document.layers: expected an array, got {}'],
    ['document.default_ray_angle_deg', NaN, 'document.default_ray_angle_deg: expected a finite number, got null'],
    ['document.schema_version', 2, 'document.schema_version: unsupported schema_version 2; this version reads 1'],
  ];
  for (const [path, value, message] of cases) {
    const doc = edited(PY.doc, path, (parent, key) => { parent[key] = value; });
    assert.throws(() => checkDocument(doc), { message }, path);
  }
  assert.throws(() => checkDocument([]), { message: 'document: expected an object, got []' });
  assert.throws(() => checkDocument(null), { message: 'document: expected an object, got null' });
});
