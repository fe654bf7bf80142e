// @ts-check
// rgbPlane, backgroundPlane, environmentPyramid, mipPyramid, bilinear and unpremultiply
// against server.scene.compose and server.scene.sampling, value for value: every channel
// count, 8/16-bit and float images, odd sizes and sides of 1 in the mip chain.
import test from 'node:test';
import assert from 'node:assert/strict';
import { backgroundPlane, environmentPyramid, rgbPlane, stretched, unpremultiply } from '../../render/scene/compose.js';
import { bilinear, mipPyramid } from '../../render/scene/sampling.js';
import { python, pyValue } from '../python.js';

/** @typedef {import('../../render/scene/validate.js').Image} Image */

/**
 * A deterministic test image of the given shape and kind.
 *
 * @param {number} rows
 * @param {number} cols
 * @param {number} channels
 * @param {'u8' | 'u16' | 'f64'} kind
 * @returns {Image}
 */
function image(rows, cols, channels, kind) {
  const n = rows * cols * channels;
  const codes = Array.from({ length: n }, (_, i) => (i * 97 + 13) % 256);
  if (kind === 'u8') return { rows, cols, channels, data: Uint8Array.from(codes) };
  if (kind === 'u16') return { rows, cols, channels, data: Uint16Array.from(codes, (c, i) => c * 257 + (i % 7)) };
  return { rows, cols, channels, data: Float64Array.from(codes, (c) => c / 255) };
}

const SPECS = [[2, 3, 1, 'u8'], [2, 3, 2, 'u16'], [3, 2, 3, 'f64'], [2, 3, 4, 'u8'], [5, 3, 4, 'u16'], [1, 4, 3, 'u8'], [7, 1, 1, 'u16']];
const IMAGES = new Map(SPECS.map(([r, c, ch, kind]) => [`${r}x${c}x${ch}${kind}`, image(+r, +c, +ch, /** @type {any} */ (kind))]));
const AS_PY = [...IMAGES].map(([key, img]) => ({ key, rows: img.rows, cols: img.cols, channels: img.channels, dtype: img.data.constructor.name, data: Array.from(img.data) }));

/**
 * @param {Partial<{width: number, height: number, background: object, environment: object}>} over
 * @returns {any} a document as model_dump gives it (the fields these functions read)
 */
function documentWith(over) {
  const { width = 5, height = 4, background = { color: [0.2, 0.4, 0.6, 0.5], image: null }, environment = { color: [0.55, 0.6, 0.7], image: null } } = over;
  return { canvas: { width, height }, background, environment };
}

const DOCS = [
  documentWith({}),
  documentWith({ width: 3, height: 2, background: { color: [1, 1, 1, 1], image: '2x3x4u8' } }),
  documentWith({ width: 7, height: 5, background: { color: [1, 1, 1, 1], image: '5x3x4u16' } }),
  documentWith({ width: 4, height: 6, background: { color: [1, 1, 1, 1], image: '2x3x1u8' }, environment: { color: [0, 0, 0], image: '5x3x4u16' } }),
  documentWith({ background: { color: [1, 1, 1, 1], image: '2x3x2u16' }, environment: { color: [0, 0, 0], image: '7x1x1u16' } }),
  documentWith({ background: { color: [1, 1, 1, 1], image: '3x2x3f64' }, environment: { color: [0, 0, 0], image: '1x4x3u8' } }),
];
const POINTS = { xs: [-1, 0, 0.5, 0.75, 1.3, 2.999, 3, 4.5], ys: [0.5, -0.25, 1, 1.5, 2.01, 0, 3, 0.7] };

const PY = python(String.raw`
import json
import numpy as np
from server.scene.compose import background_plane, environment_pyramid, rgb_plane, stretched, unpremultiply
from server.scene.model import Background, Canvas, Document, Environment
from server.scene.sampling import bilinear, mip_pyramid
dtypes = {'Uint8Array': np.uint8, 'Uint16Array': np.uint16, 'Float64Array': np.float64}
images = {}
for e in ${pyValue(AS_PY)}:
    shape = (e['rows'], e['cols']) if e['channels'] == 1 else (e['rows'], e['cols'], e['channels'])
    images[e['key']] = np.array(e['data'], dtypes[e['dtype']]).reshape(shape)
flat = lambda a: a.reshape(-1).tolist()
out = {'rgb': {k: flat(rgb_plane(v, k)) for k, v in images.items()}, 'background': [], 'environment': []}
for d in ${pyValue(DOCS)}:
    doc = Document(id='d', canvas=Canvas(**d['canvas']), background=Background(**d['background']), environment=Environment(**d['environment']))
    out['background'].append(flat(background_plane(doc, images)))
    out['environment'].append([[lv.shape[0], lv.shape[1], flat(lv)] for lv in environment_pyramid(doc, images)])
unit = rgb_plane(images['5x3x4u16'], 'x')
p = ${pyValue(POINTS)}
out['bilinear'] = flat(bilinear(unit, np.array(p['xs']), np.array(p['ys'])))
out['bilinear0'] = flat(bilinear(unit, np.array(p['xs']), np.array(p['ys']), zero_outside=True))
out['stretched'] = flat(stretched(unit, 4, 9))
pre = np.array([[0.2, 0.1, 0.05, 0.5], [0.3, 0.0, 0.0, 0.0], [0.9, 0.9, 0.9, 0.6], [1e-9, 0, 0, 1e-9]])
out['unpremultiply'] = flat(unpremultiply(pre.reshape(2, 2, 4)))
errors = {}
for name, d in {'background': {'canvas': {'width': 2, 'height': 2}, 'background': {'image': 'missing'}},
                'environment': {'canvas': {'width': 2, 'height': 2}, 'environment': {'image': 'missing'}}}.items():
    doc = Document(id='d', **d)
    try:
        (background_plane if name == 'background' else environment_pyramid)(doc, images)
    except ValueError as e:
        errors[name] = {'doc': doc.model_dump(mode='json'), 'message': str(e)}
out['errors'] = errors
print(json.dumps(out))
`);

test('rgbPlane: grey, grey+alpha, RGB and RGBA of every kind', () => {
  for (const [key, img] of IMAGES) {
    const rgb = rgbPlane(img, key);
    assert.equal(rgb.channels, 3);
    assert.deepEqual(Array.from(rgb.data), PY.rgb[key], key);
  }
  assert.throws(() => rgbPlane({ rows: 1, cols: 1, channels: 5, data: new Uint8Array(5) }, 'painting'),
    { message: 'painting: expected 1 or 2 or 3 or 4 channels, got 5' });
});

test('backgroundPlane: colour, and images stretched over the canvas, premultiplied', () => {
  DOCS.forEach((doc, i) => {
    const plane = backgroundPlane(doc, IMAGES);
    assert.deepEqual([plane.rows, plane.cols, plane.channels], [doc.canvas.height, doc.canvas.width, 4]);
    assert.deepEqual(Array.from(plane.data), PY.background[i], `document ${i}`);
  });
});

test('environmentPyramid and mipPyramid: the 2×2 box chain down to 1×1, odd sizes and sides of 1', () => {
  DOCS.forEach((doc, i) => {
    const levels = environmentPyramid(doc, IMAGES);
    assert.deepEqual(levels.map((lv) => [lv.rows, lv.cols, Array.from(lv.data)]), PY.environment[i], `document ${i}`);
  });
  const chain = mipPyramid(rgbPlane(/** @type {Image} */ (IMAGES.get('5x3x4u16')), 'x'));
  assert.deepEqual(chain.map((lv) => [lv.rows, lv.cols]), [[5, 3], [3, 2], [2, 1], [1, 1]]);
});

test('bilinear and stretched: clamped edges, a ring of zeros, resampling', () => {
  const unit = rgbPlane(/** @type {Image} */ (IMAGES.get('5x3x4u16')), 'x');
  assert.deepEqual(Array.from(bilinear(unit, POINTS.xs, POINTS.ys)), PY.bilinear);
  assert.deepEqual(Array.from(bilinear(unit, POINTS.xs, POINTS.ys, { zeroOutside: true })), PY.bilinear0);
  assert.deepEqual(Array.from(stretched(unit, 4, 9).data), PY.stretched);
});

test('unpremultiply: straight colour, 0 where alpha is 0', () => {
  const pre = { rows: 2, cols: 2, channels: 4, data: Float64Array.from([0.2, 0.1, 0.05, 0.5, 0.3, 0, 0, 0, 0.9, 0.9, 0.9, 0.6, 1e-9, 0, 0, 1e-9]) };
  assert.deepEqual(Array.from(unpremultiply(pre).data), PY.unpremultiply);
});

test('backgroundPlane, environmentPyramid: a missing image is named', () => {
  assert.throws(() => backgroundPlane(PY.errors.background.doc, IMAGES), { message: PY.errors.background.message });
  assert.throws(() => environmentPyramid(PY.errors.environment.doc, IMAGES), { message: PY.errors.environment.message });
});
