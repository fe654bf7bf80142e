// @ts-check
// The share page's lights in the URL fragment: encoded compactly, decoded back, and any
// malformed fragment ignored (null) without an exception.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  MAX_FRAGMENT_LIGHTS, decodeLights, encodeLights, formatNumber, hashWithLights, lightsFromHash,
  mergeLights,
} from '../../viewer/fragment.js';

/** @typedef {import('../../viewer/fragment.js').Light} Light */

/** @type {Light[]} */
const LIGHTS = [
  { kind: 'point', position: [12.34, -5.06, 90], color: [1, 0.9, 0.8], intensity: 2 },
  { kind: 'directional', direction: [0.6, 0, 0.8], intensity: 0.4 },
];

test('formatNumber rounds to the decimals and writes no -0 or trailing zeros', () => {
  assert.equal(formatNumber(12.34, 1), '12.3');
  assert.equal(formatNumber(90, 1), '90');
  assert.equal(formatNumber(-0.04, 1), '0');
  assert.equal(formatNumber(0.70710678, 3), '0.707');
});

test('encodeLights writes p:x,y,z and d:x,y,z joined by ;', () => {
  assert.equal(encodeLights(LIGHTS), 'p:12.3,-5.1,90;d:0.6,0,0.8');
  assert.equal(encodeLights([]), '');
});

test('encodeLights leaves out lights of an unknown kind or without a vector', () => {
  const odd = /** @type {Light[]} */ (/** @type {unknown} */ ([{ kind: 'spot', position: [1, 2, 3] },
    { kind: 'point' }, { kind: 'point', position: [1, 2, 3] }]));
  assert.equal(encodeLights(odd), 'p:1,2,3');
});

test('decodeLights reads encodeLights back (rounded; directions normalised)', () => {
  assert.deepEqual(decodeLights(encodeLights(LIGHTS)), [
    { kind: 'point', position: [12.3, -5.1, 90] },
    { kind: 'directional', direction: [0.6, 0, 0.8] },
  ]);
  const [light] = /** @type {Light[]} */ (decodeLights('d:3,0,4'));
  assert.equal(light.kind, 'directional');
  assert.deepEqual(light.direction, [0.6, 0, 0.8]);
});

test('decodeLights accepts signs, exponents and leading dots', () => {
  assert.deepEqual(decodeLights('p:+1,-.5,1e2'), [{ kind: 'point', position: [1, -0.5, 100] }]);
});

for (const bad of [
  '', 'p:1,2', 'p:1,2,3,4', 'x:1,2,3', 'p:1,2,3;', ';p:1,2,3', 'p:a,b,c', 'p:1,,3', 'p:1,2,NaN',
  'p:Infinity,0,0', 'p:1e400,0,0', 'p:0x10,0,0', 'p:1,2,3e7', 'p: 1,2,3', 'd:0,0,0', 'd:1,0,0',
  'd:0,0,-1', 'P:1,2,3', 'p:1;2;3', `p:${'9'.repeat(3000)},0,0`,
  Array(MAX_FRAGMENT_LIGHTS + 1).fill('p:1,2,3').join(';'),
]) {
  test(`decodeLights ignores ${JSON.stringify(bad.slice(0, 40))} (null, no exception)`, () => {
    assert.equal(decodeLights(bad), null);
  });
}

test('decodeLights ignores what is not a string', () => {
  for (const value of [undefined, null, 3, {}, ['p:1,2,3']]) assert.equal(decodeLights(value), null);
});

test('decodeLights takes up to MAX_FRAGMENT_LIGHTS lights', () => {
  const many = decodeLights(Array(MAX_FRAGMENT_LIGHTS).fill('p:1,2,3').join(';'));
  assert.equal(many?.length, MAX_FRAGMENT_LIGHTS);
});

test('lightsFromHash finds the lights among other parameters, percent-encoded or not', () => {
  const expected = [{ kind: 'point', position: [1, 2, 3] }];
  assert.deepEqual(lightsFromHash('#lights=p:1,2,3'), expected);
  assert.deepEqual(lightsFromHash('#a=1&lights=p:1,2,3&b'), expected);
  assert.deepEqual(lightsFromHash('#lights=p%3A1%2C2%2C3'), expected);
});

test('lightsFromHash gives null for no fragment, no lights or malformed ones', () => {
  for (const hash of ['', '#', '#other=1', '#lights=', '#lights=p:1,2', '#lights=%E0%A4%A', '#lights']) {
    assert.equal(lightsFromHash(hash), null, hash);
  }
});

test('hashWithLights sets the lights and keeps the other parameters', () => {
  assert.equal(hashWithLights('', LIGHTS), '#lights=p:12.3,-5.1,90;d:0.6,0,0.8');
  assert.equal(hashWithLights('#a=1&lights=p:0,0,0&b=2', [LIGHTS[0]]), '#a=1&b=2&lights=p:12.3,-5.1,90');
  assert.deepEqual(lightsFromHash(hashWithLights('#x', LIGHTS)), decodeLights(encodeLights(LIGHTS)));
});

test("mergeLights keeps each document light's other fields and takes the vector", () => {
  /** @type {Light[]} */
  const decoded = [
    { kind: 'point', position: [1, 2, 3] },
    { kind: 'point', position: [4, 5, 6] },
    { kind: 'directional', direction: [0, 0, 1] },
  ];
  const before = structuredClone(LIGHTS);
  assert.deepEqual(mergeLights(LIGHTS, decoded), [
    { kind: 'point', position: [1, 2, 3], color: [1, 0.9, 0.8], intensity: 2 },
    { kind: 'point', position: [4, 5, 6], intensity: 0.4 },  // another kind: shared fields only
    { kind: 'directional', direction: [0, 0, 1] },
  ]);
  assert.deepEqual(LIGHTS, before, 'the document lights are not changed');
});
