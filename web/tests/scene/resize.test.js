// @ts-check
// scaleLights, scaleDocument and resized against server.scene.resize on documents that
// pydantic dumped (every field present): the results as model_dump gives them, inputs
// untouched, the aspect ratio rounded half to even, and both refusals.
import test from 'node:test';
import assert from 'node:assert/strict';
import { resized, scaleDocument, scaleLights } from '../../render/scene/resize.js';
import { python } from '../python.js';

const PY = python(String.raw`
import json
import numpy as np
from server.scene.model import Canvas, DirectionalLight, Document, Layer, Material, Placement, PointLight
from server.scene.resize import resized, scale_document, scale_lights
lights = [PointLight(position=(3.5, -2.0, 40.0), radius_px=2.5), DirectionalLight(direction=(1.0, -2.0, 3.0), angular_radius_deg=2.0),
          PointLight(position=(0.0, 0.0, 0.0), color=(0.5, 0.25, 1.0))]
layers = [Layer(id='a', channels={'shape': 'k1'}, z=2.5, tilt=(0.1, -0.2),
                placement=Placement(x=3.25, y=-1.5, scale=1.5, rotation_deg=30, flip_x=True),
                material=Material(refraction_gap_px=4.0, env_distance_px=7.5)),
          Layer(id='b', channels={'shape': 'k2', 'depth': 'k1'})]
doc = Document(id='d', canvas=Canvas(width=40, height=25), lights=lights, layers=layers, ambient=0.25, title='t')
sizes = {'k1': (5, 3), 'k2': (2, 7)}
images = {'k1': np.zeros((5, 3, 4), np.uint8), 'k2': np.zeros((2, 7, 3), np.uint16)}
dump = lambda d: d.model_dump(mode='json')
out = {'doc': dump(doc), 'lights': [l.model_dump(mode='json') for l in lights], 'scaled': {}}
for width, height in ((80, None), (20, None), (16, None), (30, 50), (40, 25), (3, None)):
    out['scaled'][f'{width}x{height}'] = dump(scale_document(doc, width, height, sizes=sizes))
out['scaled_lights'] = [l.model_dump(mode='json') for l in scale_lights(lights, 2.5)]
scaled, new_lights = resized(doc, images, lights[:2], (100, 60))
out['resized'] = {'doc': dump(scaled), 'lights': [l.model_dump(mode='json') for l in new_lights]}
scaled, none = resized(doc, images, None, (10, 10))
out['resized_none'] = {'doc': dump(scaled), 'lights': none}
errors = {}
for name, call in {'size': lambda: scale_document(doc, 0, None, sizes=sizes),
                   'height': lambda: scale_document(doc, 10, 0, sizes=sizes),
                   'sizes': lambda: scale_document(doc, 10, None, sizes={'k1': (5, 3)}),
                   'resized': lambda: resized(doc, {'k1': images['k1']}, None, (10, 10))}.items():
    try:
        call()
    except ValueError as e:
        errors[name] = str(e)
out['errors'] = errors
print(json.dumps(out))
`);

const SIZES = new Map([['k1', /** @type {[number, number]} */ ([5, 3])], ['k2', /** @type {[number, number]} */ ([2, 7])]]);
const IMAGES = new Map([
  ['k1', { rows: 5, cols: 3, channels: 4, data: new Uint8Array(60) }],
  ['k2', { rows: 2, cols: 7, channels: 3, data: new Uint16Array(42) }],
]);

/**
 * Deep-freeze a JSON value, so that any write to an input throws.
 *
 * @template T
 * @param {T} value
 * @returns {T}
 */
function frozen(value) {
  if (typeof value === 'object' && value !== null) {
    for (const inner of Object.values(value)) frozen(inner);
    Object.freeze(value);
  }
  return value;
}

test('scaleDocument: every length scaled, slopes and angles kept, as scale_document', () => {
  const doc = frozen(structuredClone(PY.doc));
  for (const [size, expected] of Object.entries(PY.scaled)) {
    const [width, height] = size.split('x');
    const scaled = scaleDocument(doc, Number(width), height === 'None' ? null : Number(height), SIZES);
    assert.deepEqual(scaled, expected, size);
  }
  assert.deepEqual(doc, PY.doc);
  // 25 · 16/40 = 10, 25 · 20/40 = 12.5 → 12 (half to even), 25 · 3/40 = 1.875 → 2
  assert.equal(PY.scaled['20xNone'].canvas.height, 12);
});

test('scaleLights: point lights move and grow, directional lights stay', () => {
  const lights = frozen(structuredClone(PY.lights));
  const scaled = scaleLights(lights, 2.5);
  assert.deepEqual(scaled, PY.scaled_lights);
  assert.notEqual(scaled[1], lights[1]);
  assert.deepEqual(lights, PY.lights);
});

test('resized: sizes from the images, replacement lights scaled or null', () => {
  const doc = frozen(structuredClone(PY.doc));
  const lights = frozen(structuredClone(PY.lights.slice(0, 2)));
  assert.deepEqual(resized(doc, IMAGES, lights, [100, 60]), { document: PY.resized.doc, lights: PY.resized.lights });
  assert.deepEqual(resized(doc, IMAGES, null, [10, 10]), { document: PY.resized_none.doc, lights: null });
});

test('scaleDocument, resized: refusals as in Python', () => {
  const doc = PY.doc;
  assert.throws(() => scaleDocument(doc, 0, null, SIZES), { message: PY.errors.size });
  assert.throws(() => scaleDocument(doc, 10, 0, SIZES), { message: PY.errors.height });
  assert.throws(() => scaleDocument(doc, 10, null, new Map([['k1', [5, 3]]])), { message: PY.errors.sizes });
  assert.throws(() => resized(doc, new Map([['k1', /** @type {import('../../render/scene/validate.js').Image} */ (IMAGES.get('k1'))]]), null, [10, 10]), { message: PY.errors.resized });
});
