// @ts-check
// The light orbit's path (web/editor/orbit.js): once around the canvas centre, from the
// left over the top, at a constant radius and height; the moved light keeps its colour.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { WEBM_TYPES, orbitLights, orbitPositions, webmType } from '../../editor/orbit.js';

/** @param {number} a @param {number} b */
const near = (a, b) => Math.abs(a - b) < 1e-9;

test('the orbit goes once around the centre at its radius and height, from the left over the top', () => {
  const canvas = { width: 200, height: 100 };
  const path = orbitPositions(canvas, { frames: 8, radius: 40, height: 75 });
  assert.equal(path.length, 8);
  for (const [x, y, z] of path) {
    assert.ok(near(Math.hypot(x - 100, y - 50), 40), `${x}, ${y}`);
    assert.equal(z, 75);
  }
  assert.ok(near(path[0][0], 60) && near(path[0][1], 50)); // left
  assert.ok(near(path[2][0], 100) && near(path[2][1], 10)); // top (y points down)
  assert.ok(near(path[4][0], 140) && near(path[4][1], 50)); // right
  assert.ok(near(path[6][0], 100) && near(path[6][1], 90)); // bottom
  // equal steps, and the last one leads back to the first without repeating it
  const step = (/** @type {number[]} */ a, /** @type {number[]} */ b) => Math.hypot(a[0] - b[0], a[1] - b[1]);
  const steps = path.map((p, k) => step(p, path[(k + 1) % path.length]));
  for (const s of steps) assert.ok(near(s, steps[0]));
  assert.ok(step(path[7], path[0]) > 1);
});

test('the default orbit fits the canvas: 0.45 × the shorter side, half the longer side high', () => {
  const path = orbitPositions({ width: 64, height: 48 }, { frames: 60 });
  for (const [x, y, z] of path) {
    assert.ok(near(Math.hypot(x - 32, y - 24), 0.45 * 48));
    assert.ok(x > 0 && x < 64 && y > 0 && y < 48);
    assert.equal(z, 32);
  }
  assert.deepEqual(orbitPositions({ width: 10, height: 10 }, { frames: 1, radius: 0, height: 5 }), [[5, 5, 5]]);
  assert.throws(() => orbitPositions({ width: 10, height: 10 }, { frames: 0 }), /frames/);
  assert.throws(() => orbitPositions({ width: 10, height: 10 }, { frames: 3, radius: -1 }), /radius/);
});

test('the first light becomes the moving point light; the others stay', () => {
  /** @type {any[]} */
  const lights = [
    { kind: 'directional', direction: [0, 0, 1], color: [1, 0.5, 0.25], intensity: 2, angular_radius_deg: 3 },
    { kind: 'point', position: [1, 2, 3] },
  ];
  const moved = orbitLights(lights, [10, 20, 30]);
  assert.deepEqual(moved, [
    { kind: 'point', position: [10, 20, 30], color: [1, 0.5, 0.25], intensity: 2 },
    { kind: 'point', position: [1, 2, 3] },
  ]);
  assert.notEqual(moved[1], lights[1]); // copies: the caller's lights are left alone
  /** @type {any[]} */
  const soft = [{ kind: 'point', position: [0, 0, 9], radius_px: 4, decay: 0.5 }];
  assert.deepEqual(orbitLights(soft, [1, 1, 9]), [{ kind: 'point', position: [1, 1, 9], radius_px: 4, decay: 0.5 }]);
  assert.deepEqual(orbitLights([], [1, 2, 3]), [{ kind: 'point', position: [1, 2, 3] }]);
});

test('the recorder type is the first WebM the browser takes: vp9, vp8, plain', () => {
  assert.equal(webmType(() => true), 'video/webm;codecs=vp9');
  assert.equal(webmType((t) => t !== WEBM_TYPES[0]), 'video/webm;codecs=vp8');
  assert.equal(webmType((t) => t === 'video/webm'), 'video/webm');
  assert.equal(webmType(() => false), null);
});
