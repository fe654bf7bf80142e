// @ts-check
// Pointer, wheel and keys on lights (web/viewer/interaction.js), and the viewer's pure helpers.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  anchor, angles, checkedLight, followPointer, fromAngles, keyAction, placed, raised, toCanvas,
} from '../../viewer/interaction.js';
import { bundleUrl } from '../../viewer/loader.js';
import { fittedWidth } from '../../viewer/probe.js';
import { effectsOf, withEffects } from '../../viewer/session.js';

const CANVAS = { width: 200, height: 100 };
/** @type {any} */
const POINT = { kind: 'point', position: [20, 30, 50], color: [1, 1, 1], intensity: 1, radius_px: 0, decay: 0 };
/** @type {any} */
const SUN = { kind: 'directional', direction: fromAngles(0, 45), color: [1, 1, 1], intensity: 1,
  angular_radius_deg: 0 };

test('toCanvas maps client points on the element box to document pixels', () => {
  const box = { left: 10, top: 20, width: 100, height: 50 };
  assert.deepEqual(toCanvas(60, 45, box, CANVAS), { x: 100, y: 50 });
  assert.deepEqual(toCanvas(10, 20, box, CANVAS), { x: 0, y: 0 });
});

test('a point light follows the pointer and keeps its height', () => {
  const [moved] = followPointer([POINT], [0], 150, 60, CANVAS);
  assert.deepEqual(/** @type {any} */ (moved).position, [150, 60, 50]);
  assert.deepEqual(POINT.position, [20, 30, 50]); // the input is not changed
});

test('selected lights keep their offsets from the first; others stay', () => {
  const other = { ...POINT, position: [40, 50, 10] };
  const third = { ...POINT, position: [0, 0, 5] };
  const out = /** @type {any[]} */ (followPointer([POINT, other, third], [0, 1], 100, 100, CANVAS));
  assert.deepEqual(out[0].position, [100, 100, 50]);
  assert.deepEqual(out[1].position, [120, 120, 10]);
  assert.equal(out[2], third);
});

test('a directional light placed at its own anchor keeps its direction', () => {
  const at = anchor(SUN, CANVAS);
  const again = /** @type {any} */ (placed(SUN, at.x, at.y, CANVAS));
  again.direction.forEach((/** @type {number} */ v, /** @type {number} */ i) => {
    assert.ok(Math.abs(v - SUN.direction[i]) < 1e-12);
  });
  // at the centre it stands (nearly) overhead, toward the pointer's side otherwise
  const overhead = /** @type {any} */ (placed(SUN, 100, 50, CANVAS));
  assert.ok(angles(overhead.direction).elevation > 89);
  const left = /** @type {any} */ (placed(SUN, 10, 50, CANVAS));
  assert.ok(left.direction[0] < 0 && Math.abs(left.direction[1]) < 1e-12);
});

test('raising changes heights by 10 % and elevations by 5° a step, within their limits', () => {
  const [up] = /** @type {any[]} */ (raised([POINT], [0], 2));
  assert.ok(Math.abs(up.position[2] - 50 * 1.21) < 1e-9);
  const [low] = /** @type {any[]} */ (raised([{ ...POINT, position: [0, 0, 1] }], [0], -5));
  assert.equal(low.position[2], 1);
  const [sun] = /** @type {any[]} */ (raised([SUN], [0], 1));
  assert.ok(Math.abs(angles(sun.direction).elevation - 50) < 1e-9);
  const [top] = /** @type {any[]} */ (raised([SUN], [0], 20));
  assert.ok(Math.abs(angles(top.direction).elevation - 89.5) < 1e-9);
});

test('keys: arrows move, +/- raise, digits toggle the selection, others are not ours', () => {
  const right = /** @type {any} */ (keyAction('ArrowRight', [POINT], [0], CANVAS));
  assert.deepEqual(right.lights[0].position, [24, 30, 50]);
  assert.ok(/** @type {any} */ (keyAction('+', [POINT], [0], CANVAS)).lights[0].position[2] > 50);
  assert.deepEqual(keyAction('2', [POINT, POINT], [0], CANVAS), { selected: [0, 1] });
  assert.deepEqual(keyAction('1', [POINT, POINT], [0, 1], CANVAS), { selected: [1] });
  assert.deepEqual(keyAction('1', [POINT], [0], CANVAS), { selected: [0] }); // never none
  assert.deepEqual(keyAction('a', [POINT, POINT], [0], CANVAS), { selected: [0, 1] });
  assert.equal(keyAction('3', [POINT, POINT], [0], CANVAS), null);
  assert.equal(keyAction('x', [POINT], [0], CANVAS), null);
});

test('checkedLight normalises directions and names what is wrong', () => {
  const light = /** @type {any} */ (checkedLight({ kind: 'directional', direction: [0, 0, 2] }, 'lights[0]'));
  assert.deepEqual(light.direction, [0, 0, 1]);
  assert.equal(light.intensity, 1);
  assert.throws(() => checkedLight({ kind: 'directional', direction: [0, 1, -1] }, 'lights[1]'),
    /lights\[1\]\.direction: must point toward the viewer/);
  assert.throws(() => checkedLight({ kind: 'point', position: [0, 1] }, 'lights[2]'),
    /lights\[2\]\.position: expected 3 finite numbers/);
  assert.throws(() => checkedLight({ kind: 'spot' }, 'lights[3]'), /lights\[3\]\.kind/);
});

test('fittedWidth keeps every atlas within the texture limit', () => {
  assert.equal(fittedWidth(1000, 1, 2, 1, 4096), 1000);
  assert.equal(fittedWidth(1000, 1, 8, 1, 4096), 512); // 8 layers × 512 = 4096
  assert.equal(fittedWidth(1000, 0.5, 1, 4, 4096), 1000); // 4 lights × 500 rows = 2000
  assert.equal(fittedWidth(3000, 1, 1, 4, 8192), 2048);
});

test('effect toggles turn the document settings off and back as they were', () => {
  /** @type {any} */
  const document = { render: { shadows: true, ao: 'multiscale', specular: true, reflection: false,
    refraction: true } };
  const effects = effectsOf(document);
  assert.deepEqual(effects, { shadows: true, ao: true, specular: true, reflection: false,
    refraction: true });
  const off = withEffects(document, { ...effects, ao: false, shadows: false });
  assert.equal(off.render.ao, 'off');
  assert.equal(off.render.shadows, false);
  assert.equal(withEffects(document, effects).render.ao, 'multiscale');
  // a toggle cannot turn on what the document itself turned off
  assert.equal(withEffects(document, { ...effects, reflection: true }).render.reflection, false);
});

test('a document URL loads its export; a .mock3d URL loads as it is', () => {
  assert.equal(bundleUrl('/api/v1/documents/abc', 'http://h/d/abc').href,
    'http://h/api/v1/documents/abc/export.mock3d');
  assert.equal(bundleUrl('files/x.MOCK3D', 'http://h/page/').href, 'http://h/page/files/x.MOCK3D');
});
