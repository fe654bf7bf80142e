// @ts-check
// Modeling mode's page-side edits of a 2-complex (web/editor/complex_live.js): a drag's
// edits applied as the server applies them (checked against routes/complexes.py's own
// functions), the channels rasterised as the server stores them, and picking.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { movedPoints, pickAt, rasterisedChannels, withCorners } from '../../editor/complex_live.js';
import { pyValue, python } from '../python.js';

/** Two unit-ish quads side by side: x 10..30 and 30..50, y 10..30 (straight edges).
 *  @returns {{format: string, version: number, points: number[][], edges: {points: number[]}[], faces: {edges: number[], visible: boolean, corners?: any}[]}} */
function strip() {
  /** @type {number[][]} */
  const points = [];
  /** @type {{points: number[]}[]} */
  const edges = [];
  const vertex = (/** @type {number} */ x, /** @type {number} */ y) => points.push([x, y, 0]) - 1;
  const corners = [[10, 10], [30, 10], [50, 10], [50, 30], [30, 30], [10, 30]].map(([x, y]) => vertex(x, y));
  const edge = (/** @type {number} */ a, /** @type {number} */ b) => {
    const [pa, pb] = [points[a], points[b]];
    const inner = [1, 2].map((k) => vertex(pa[0] + (pb[0] - pa[0]) * k / 3, pa[1] + (pb[1] - pa[1]) * k / 3));
    return edges.push({ points: [a, inner[0], inner[1], b] }) - 1;
  };
  const [a, b, c, d, e, f] = corners;
  const e0 = edge(a, b); const e1 = edge(b, e); const e2 = edge(e, f); const e3 = edge(f, a);
  const e4 = edge(b, c); const e5 = edge(c, d); const e6 = edge(d, e);
  return {
    format: 'mock3d-complex', version: 1, points, edges,
    faces: [{ edges: [e0, e1, e2, e3], visible: true }, { edges: [e4, e5, e6, e1], visible: true }],
  };
}

test('a drag\'s edits are the server\'s: move_points, then the corners (defaults first)', () => {
  const complex = strip();
  const moved = movedPoints(complex, { 3: [55, null, 4], 0: [null, 12, null] });
  assert.deepEqual(moved.points[3], [55, 30, 4]);
  assert.deepEqual(moved.points[0], [10, 12, 0]);
  assert.deepEqual(complex.points[3], [50, 30, 0], 'the original is left alone');
  assert.throws(() => movedPoints(complex, { 99: [0, 0, 0] }), /point 99 does not exist/);
  const edit = { face: 1, corner: 2, vector: [0.3, -0.4], thickness: 0.5 };
  const cornered = withCorners(moved, [edit]);
  assert.equal(complex.faces[1].corners, undefined);
  assert.throws(() => withCorners(moved, [{ ...edit, face: 7 }]), /face 7 does not exist/);
  const server = python(`
import json
from server.scene.complex import from_json, to_json
from server.scene import complex_ops as ops
from server.api.routes.complexes import CornerEdit, _with_corners
c = from_json(${pyValue(complex)})
c = ops.move_points(c, {3: (55, None, 4), 0: (None, 12, None)})
c = _with_corners(c, [CornerEdit(**${pyValue(edit)})])
print(to_json(c))`);
  assert.ok(!server.faces[0].corners, 'a face not edited keeps its defaults');
  for (const [k, corner] of server.faces[1].corners.entries()) {
    const ours = cornered.faces[1].corners[k];
    assert.ok(Math.abs(ours.thickness - corner.thickness) < 1e-12);
    ours.vector.forEach((/** @type {number} */ v, /** @type {number} */ i) => assert.ok(Math.abs(v - corner.vector[i]) < 1e-9, `corner ${k}`));
  }
  assert.deepEqual(cornered.points, server.points);
});

test('the channels are 16-bit images of the layer\'s size, as the server stores them', () => {
  const complex = strip();
  // every point up by 6 px and one corner by 10 (one corner alone would take the Coons
  // interior below 0, which the server refuses too)
  const raised = movedPoints(complex, Object.fromEntries(complex.points.map((_, i) => [i, [null, null, i === 3 ? 10 : 6]])));
  const { shape, depth } = rasterisedChannels(raised, 60, 40, 3);
  assert.equal(shape.data.constructor, Uint16Array);
  assert.deepEqual([shape.rows, shape.cols, shape.channels, depth.channels], [40, 60, 4, 1]);
  const at = (/** @type {number} */ row, /** @type {number} */ col) => (row * 60 + col) * 4;
  assert.equal(shape.data[at(20, 20) + 3], 65535, 'inside: covered');
  assert.equal(shape.data[at(2, 2) + 3], 0, 'outside: nothing');
  const z = (/** @type {number} */ row, /** @type {number} */ col) => depth.data[row * 60 + col] / 65535 * 60;
  assert.ok(Math.abs(z(12, 12) - 6) < 0.1, `z ${z(12, 12)}`);
  assert.ok(z(28, 48) > z(12, 12) + 2, 'the raised corner is higher');
  assert.throws(() => rasterisedChannels(movedPoints(strip(), { 0: [null, null, -5] }), 60, 40, 1), /below 0/);
});

test('a click picks the last face holding it and the nearest edge within reach', () => {
  const complex = strip();
  assert.deepEqual(pickAt(complex, [20, 20], 2), { face: 0, edge: null });
  assert.deepEqual(pickAt(complex, [40, 11], 2), { face: 1, edge: 4 });
  assert.deepEqual(pickAt(complex, [30.5, 20], 2), { face: 1, edge: 1 });
  assert.deepEqual(pickAt(complex, [5, 5], 2), { face: null, edge: null });
  complex.faces[1].visible = false;
  assert.deepEqual(pickAt(complex, [40, 20], 1), { face: null, edge: null });
});
