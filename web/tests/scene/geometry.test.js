// @ts-check
// placementMatrices, vectorMatrix and layerGeometry against server.scene.geometry for
// rotated, flipped, scaled and moved layers of asymmetric sizes; the inverse is the exact
// 2×2 formula, numpy's LU inverse, so matrices agree to 1e-12 relative, the rest exactly.
import test from 'node:test';
import assert from 'node:assert/strict';
import { layerGeometry, local, placementMatrices, plane, vectorMatrix } from '../../render/scene/geometry.js';
import { python, pyValue } from '../python.js';

/** @typedef {import('../../render/scene/model.js').Placement} Placement */

/** @type {Placement[]} */
const PLACEMENTS = [
  { x: 0, y: 0, scale: 1, rotation_deg: 0, flip_x: false, flip_y: false },
  { x: 3.5, y: -2.25, scale: 2.5, rotation_deg: 30, flip_x: false, flip_y: false },
  { x: -1, y: 7, scale: 0.5, rotation_deg: 90, flip_x: true, flip_y: false },
  { x: 10, y: 4, scale: 1.75, rotation_deg: -45, flip_x: false, flip_y: true },
  { x: 0.125, y: 0.5, scale: 3, rotation_deg: 180, flip_x: true, flip_y: true },
  { x: 2, y: 1, scale: 1, rotation_deg: 1000.5, flip_x: true, flip_y: false },
  { x: 0, y: 0, scale: 2, rotation_deg: 0, flip_x: true, flip_y: true },
  { x: 1, y: -1, scale: 1, rotation_deg: -0.0, flip_x: false, flip_y: true },
];
const SIZES = [[2, 3], [5, 3], [4, 4]];

const PY = python(String.raw`
import json
import numpy as np
from server.scene.geometry import layer_geometry, placement_matrices, vector_matrix
from server.scene.model import Layer, Placement
out = {'matrices': [], 'layers': {}, 'errors': {}}
for p in ${pyValue(PLACEMENTS)}:
    placement = Placement(**p)
    for rows, cols in ${pyValue(SIZES)}:
        forward, backward = placement_matrices(placement, rows, cols)
        out['matrices'].append({'forward': forward.tolist(), 'backward': backward.tolist(),
                                'vectors': vector_matrix(placement).tolist()})
shape = np.arange(24, dtype=np.uint8).reshape(2, 3, 4) * 10
images = {'s': shape, 'd_grey': np.array([[0, 65535, 1000], [7, 8, 9]], np.uint16),
          'd_rgb': np.arange(18, dtype=np.uint8).reshape(2, 3, 3) * 13, 'bad': np.zeros((2, 3, 2), np.uint8),
          'd_bad': np.full((2, 3), 2.0)}
def dump(g):
    return {'field': g.shape.field.reshape(-1).tolist(), 'depth': None if g.depth is None else g.depth.reshape(-1).tolist(),
            'to_canvas': g.to_canvas.tolist(), 'to_local': g.to_local.tolist(), 'vectors': g.vectors.tolist(),
            'size_px': g.size_px, 'z': g.z, 'tilt': list(g.tilt), 'centre': g.centre.tolist(),
            'local': [list(map(float, g.local(np.array(x), np.array(y)))) for x, y in ((0.0, 0.0), (2.5, -1.0), (7.25, 3.5))]}
layers = {
    'plain': Layer(id='a', channels={'shape': 's'}),
    'placed': Layer(id='b', channels={'shape': 's', 'depth': 'd_grey'}, z=3.0, tilt=(0.25, -0.5),
                    placement=Placement(x=4, y=-3, scale=2.5, rotation_deg=30, flip_x=True),
                    shape_import={'convention': 'normal_dx', 'blue': 'nz_signed'}),
    'rgb depth': Layer(id='c', channels={'shape': 's', 'depth': 'd_rgb'}, placement=Placement(rotation_deg=-90, flip_y=True)),
}
for name, layer in layers.items():
    out['layers'][name] = {'layer': layer.model_dump(mode='json'), 'geometry': dump(layer_geometry(layer, images))}
for name, layer in {'no shape': Layer(id='a', channels={'shape': 'missing'}),
                    'no depth': Layer(id='a', channels={'shape': 's', 'depth': 'missing'}),
                    'bad shape': Layer(id='a', channels={'shape': 'bad'}),
                    'bad depth': Layer(id='a', channels={'shape': 's', 'depth': 'd_bad'})}.items():
    try:
        layer_geometry(layer, images)
    except ValueError as e:
        out['errors'][name] = {'layer': layer.model_dump(mode='json'), 'message': str(e)}
print(json.dumps(out))
`);

const IMAGES = new Map([
  ['s', { rows: 2, cols: 3, channels: 4, data: Uint8Array.from({ length: 24 }, (_, i) => i * 10) }],
  ['d_grey', { rows: 2, cols: 3, channels: 1, data: Uint16Array.from([0, 65535, 1000, 7, 8, 9]) }],
  ['d_rgb', { rows: 2, cols: 3, channels: 3, data: Uint8Array.from({ length: 18 }, (_, i) => i * 13) }],
  ['bad', { rows: 2, cols: 3, channels: 2, data: new Uint8Array(12) }],
  ['d_bad', { rows: 2, cols: 3, channels: 1, data: new Float64Array(6).fill(2.0) }],
]);

/**
 * Nested arrays equal to 1e-12 relative (of the largest entry's size).
 *
 * @param {unknown} actual
 * @param {unknown} expected
 * @param {string} what
 */
function close(actual, expected, what) {
  const a = /** @type {number[]} */ ([actual].flat(3));
  const e = /** @type {number[]} */ ([expected].flat(3));
  assert.equal(a.length, e.length, what);
  const scale = Math.max(1, ...e.map(Math.abs));
  a.forEach((v, i) => assert.ok(Math.abs(v - e[i]) <= 1e-12 * scale, `${what}[${i}]: ${v} vs ${e[i]}`));
}

test('placementMatrices and vectorMatrix: every placement and size', () => {
  let k = 0;
  let exact = 0;
  for (const placement of PLACEMENTS) {
    for (const [rows, cols] of SIZES) {
      const expected = PY.matrices[k++];
      const { forward, backward } = placementMatrices(placement, rows, cols);
      // the rotation and its flips are exact (no inverse, no BLAS sums)
      assert.deepEqual(vectorMatrix(placement), expected.vectors);
      close(forward, expected.forward, 'forward');
      close(backward, expected.backward, 'backward');
      if (JSON.stringify(backward) === JSON.stringify(expected.backward)) exact += 1;
    }
  }
  assert.ok(exact > 0);
});

test('placementMatrices: the identity placement maps pixel (row, col) onto itself', () => {
  const { forward, backward } = placementMatrices(PLACEMENTS[0], 2, 3);
  assert.deepEqual(forward, [[1, 0, 0], [0, 1, 0]]);
  // the inverse's zeros may be −0 where numpy's LU gives +0 (and the other way round)
  assert.deepEqual(backward.map((row) => row.map((v) => v + 0)), [[1, 0, 0], [0, 1, 0]]);
});

test('layerGeometry: shape, depth plane and placement as layer_geometry gives them', () => {
  for (const [name, { layer, geometry: expected }] of Object.entries(PY.layers)) {
    const g = layerGeometry(layer, IMAGES);
    assert.deepEqual(Array.from(g.shape.field), expected.field, name);
    assert.deepEqual(g.depth === null ? null : Array.from(g.depth.data), expected.depth, name);
    close(g.toCanvas, expected.to_canvas, `${name} toCanvas`);
    close(g.toLocal, expected.to_local, `${name} toLocal`);
    assert.deepEqual(g.vectors, expected.vectors, name);
    assert.equal(g.sizePx, expected.size_px);
    assert.equal(g.z, expected.z);
    assert.deepEqual(g.tilt, expected.tilt);
    close(g.centre, expected.centre, `${name} centre`);
    close([local(g, 0, 0), local(g, 2.5, -1), local(g, 7.25, 3.5)], expected.local, `${name} local`);
  }
});

test('layerGeometry: missing and malformed channels are named, as in Python', () => {
  for (const [name, { layer, message }] of Object.entries(PY.errors)) {
    assert.throws(() => layerGeometry(layer, IMAGES), { message }, name);
  }
  assert.throws(() => plane({ rows: 2, cols: 3, channels: 5, data: new Uint8Array(30) }, 'depth'),
    { message: 'depth: expected 1 or 2 or 3 or 4 channels, got 5' });
});
