// @ts-check
// The share page's pure helpers: the light readout's text, and the throttle of the fragment.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { describeLight, throttled } from '../../viewer/share.js';

test('describeLight writes a point in canvas pixels and a direction with its elevation', () => {
  assert.equal(describeLight({ kind: 'point', position: [30.71, 25.6, 179.24] }), 'x 30.7, y 25.6, z 179.2 px');
  assert.equal(describeLight({ kind: 'directional', direction: [0.6, 0, 0.8] }),
    'toward 0.6, 0, 0.8 (elevation 53°)');
});

test('throttled runs once per interval, and the last call always runs', async () => {
  let runs = 0;
  const call = throttled(() => { runs += 1; }, 40);
  call();
  call();
  call();
  await new Promise((resolve) => setTimeout(resolve, 10));
  assert.equal(runs, 1, 'the first call runs at once (on the next turn), the rest wait');
  call();
  call();
  assert.equal(runs, 1);
  await new Promise((resolve) => setTimeout(resolve, 80));
  assert.equal(runs, 2, 'the calls within the interval ran once, after it');
});
