// @ts-check
// Quality levels and the budget choice (web/render/quality.js mirrors server/render/quality.py).

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { FULL, LEVELS, applyQuality, choose, level, quality } from '../../render/quality.js';
import { AO_LOOPS } from '../../render/frame.js';
import { aoLoopsSuffix } from '../../render/passes.js';
import { python } from '../python.js';

test('the levels are the Python ones, field for field', () => {
  const theirs = python(`
import dataclasses, json
from server.render.quality import LEVELS
print(json.dumps([dataclasses.asdict(level) for level in LEVELS]))`);
  assert.deepEqual(LEVELS.map((l) => ({ ...l })), theirs);
});

test('choose takes the best level that fits, else the cheapest', () => {
  const costs = { full: 400, half: 60, 'quarter-horizon-ao': 30, quarter: 12 };
  assert.equal(choose(1.0, 0.001, costs).name, 'full');
  assert.equal(choose(0.05, 0.001, costs).name, 'quarter-horizon-ao');
  assert.equal(choose(0.001, 0.001, costs).name, 'quarter');
  assert.equal(choose(0.05, 0.001, { half: 60 }).name, 'half');
  assert.throws(() => choose(0, 0.001, costs), /budget_s, baseline_s/);
  assert.throws(() => choose(1, 0.001, {}), /no cost/);
});

test('a level applies its AO and shadow step only where they are coarser', () => {
  /** @type {any} */
  const document = { render: { ao: 'horizon', ao_directions: 16, shadow_step_px: 0.5 } };
  const out = applyQuality(level('quarter'), document);
  assert.deepEqual(out.render, { ao: 'horizon', ao_directions: 4, shadow_step_px: 1.0 });
  assert.equal(applyQuality(FULL, document), document);
  assert.deepEqual(applyQuality(level('half'), document).render.ao_directions, 8);
});

test('bad knobs and unknown names are refused with the field named', () => {
  assert.throws(() => quality({ scale: 0 }), /scale: expected a fraction/);
  assert.throws(() => quality({ oversample: 8 }), /oversample/);
  assert.throws(() => quality({ angular: 2 }), /angular/);
  assert.throws(() => quality({ shadow_step: 9 }), /shadow_step/);
  assert.throws(() => quality({ scale: 0.25, extra_lights_scale: 0.5 }),
    /extra_lights_scale: expected a fraction in \(0, scale = 0.25\], got 0.5/);
  assert.throws(() => quality({ ao_samples: 0 }), /ao_samples/);
  assert.throws(() => level('ultra'), /unknown level "ultra"; known: full, half/);
});

test('the AO loop bounds and their choice are the Python ones', () => {
  const counts = [[1, 2], [4, 4], [5, 1], [8, 4], [4, 5], [8, 8], [9, 4], [8, 9], [64, 16]];
  const theirs = python(`
import json
from server.render.frame import AO_LOOPS
from server.render.passes import ao_loops_suffix
counts = ${JSON.stringify(counts)}
print(json.dumps([[list(l) for l in AO_LOOPS], [ao_loops_suffix(d, s) for d, s in counts]]))`);
  assert.deepEqual([AO_LOOPS, counts.map(([d, s]) => aoLoopsSuffix(d, s))], theirs);
  assert.deepEqual(counts.map(([d, s]) => aoLoopsSuffix(d, s)).slice(0, 7),
    ['_d4s4', '_d4s4', '_d8s4', '_d8s4', '_d8s8', '_d8s8', '']);
});
