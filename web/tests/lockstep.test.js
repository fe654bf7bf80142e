// @ts-check
// The two orchestrators in lockstep (DESIGN.md §8): for documents × lights × every quality
// level, the JS renderer on a recording stand-in for WebGL must record the plan that
// server/render records (tests/lockstep.py writes those): the same programs in the same
// order, the same targets, sampler bindings and uploads, and uniforms equal within 1e-6
// relative (1e-9 absolute near 0, where float64 formulas written differently round apart).

import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { after, before, test } from 'node:test';
import { fileURLToPath } from 'node:url';

import { level } from '../render/quality.js';
import { RecordingFrame } from '../render/record.js';
import { uniformTables } from '../render/registry.js';
import { render } from '../render/relight.js';
import { decodePng } from '../render/scene/png.js';

const ROOT = fileURLToPath(new URL('../..', import.meta.url));
const RELATIVE = 1e-6;
const ABSOLUTE = 1e-9;

/** @type {string} */
let out;
/** @type {any[]} */
let cases;

before(() => {
  out = mkdtempSync(join(tmpdir(), 'mock3d-lockstep-'));
  execFileSync(join(ROOT, '.venv', 'bin', 'python'), ['-m', 'tests.lockstep', out],
    { cwd: ROOT, stdio: ['ignore', 'ignore', 'inherit'], timeout: 300_000 });
  cases = JSON.parse(readFileSync(join(out, 'cases.json'), 'utf8'));
});

after(() => {
  if (out) rmSync(out, { recursive: true, force: true });
});

/** @param {string} name */
function float32(name) {
  const bytes = readFileSync(join(out, name));
  return new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 4);
}

/** @param {any} value @returns {number[]} */
function numbers(value) {
  return [value].flat(Infinity).map(Number);
}

/**
 * @param {number[]} ours @param {number[]} theirs @param {string} where
 */
function close(ours, theirs, where) {
  assert.equal(ours.length, theirs.length, `${where}: ${ours.length} values, Python has ${theirs.length}`);
  ours.forEach((a, i) => {
    const b = theirs[i];
    const bound = Math.max(RELATIVE * Math.max(Math.abs(a), Math.abs(b)), ABSOLUTE);
    if (!(Math.abs(a - b) <= bound)) {
      assert.fail(`${where}[${i}]: ${a} in JS, ${b} in Python`);
    }
  });
}

/**
 * @param {any} op JS @param {any} expected Python @param {string} where
 * @param {RecordingFrame} recording @param {string} dir
 */
function compareOp(op, expected, where, recording, dir) {
  assert.equal(op.op, expected.op, `${where}: JS ${op.op}, Python ${expected.op}` +
    (expected.program ? ` ${expected.program}` : ''));
  if (op.op === 'draw') {
    const at = `${where} draw ${expected.program}`;
    assert.equal(op.program, expected.program, `${where}: JS draws ${op.program}`);
    assert.deepEqual([op.fbo, op.rect], [expected.fbo, expected.rect], `${at}: target`);
    assert.deepEqual(op.samplers, expected.samplers, `${at}: samplers`);
    assert.deepEqual(Object.keys(op.uniforms).sort(), Object.keys(expected.uniforms).sort(),
      `${at}: uniform names`);
    for (const [name, value] of Object.entries(expected.uniforms)) {
      close(numbers(op.uniforms[name]), numbers(value), `${at} ${name}`);
    }
  } else if (op.op === 'upload') {
    assert.deepEqual([op.texture, op.size], [expected.texture, expected.size], `${where}: upload`);
    const ours = /** @type {import('../render/frame.js').Texels} */ (recording.uploads.get(op.texture));
    close(Array.from(ours.data), Array.from(float32(join(dir, expected.data))), `${where} upload data`);
  } else if (op.op === 'clear') {
    assert.deepEqual([op.fbo, op.rect], [expected.fbo, expected.rect], `${where}: clear`);
    close(op.rgba, expected.rgba, `${where} clear rgba`);
  } else {
    const { data: _ignored, ...rest } = expected;
    assert.deepEqual(op, rest, `${where}: ${op.op}`);
  }
}

const tables = uniformTables(readFileSync(join(ROOT, 'web/shaders/programs.json'), 'utf8'));

test('the lockstep covers documents × lights × every quality level', () => {
  const names = new Set(cases.map((c) => c.name.split('-')[0]));
  const lights = new Set(cases.map((c) => c.name.split('-')[1]));
  const levels = new Set(cases.map((c) => c.quality));
  assert.deepEqual([...names].sort(), ['deep', 'demo', 'opaque']);
  assert.deepEqual([...lights].sort(), ['directional', 'off', 'over', 'two']);
  assert.deepEqual([...levels].sort(), ['full', 'half', 'quarter', 'quarter-horizon-ao']);
});

test('the JS orchestrator records the Python plan for every case', () => {
  const programs = new Set();
  for (const item of cases) {
    const plan = JSON.parse(readFileSync(join(out, item.plan), 'utf8'));
    const dir = join(item.plan, '..');
    /** @type {Map<string, any>} */
    const images = new Map();
    for (const [key, file] of Object.entries(item.images)) {
      images.set(key, decodePng(readFileSync(join(out, /** @type {string} */ (file))), key));
    }
    const recording = new RecordingFrame({ tables, maxTexture: plan.max_texture });
    render(recording, item.document, images, item.lights,
      { quality: level(item.quality), rest: item.rest });
    const theirs = plan.segments.flatMap((/** @type {any} */ s) => s.ops);
    const ours = recording.ops;
    const count = Math.min(ours.length, theirs.length);
    for (let i = 0; i < count; i += 1) {
      compareOp(ours[i], theirs[i], `${item.name} op ${i}`, recording, dir);
      if (theirs[i].op === 'draw') programs.add(theirs[i].program);
    }
    assert.equal(ours.length, theirs.length, `${item.name}: ${ours.length} ops in JS, ` +
      `${theirs.length} in Python`);
  }
  // the set exercises the scan, band, walk, compose and real-time paint variants
  for (const name of ['scan_warp', 'band_query', 'heights', 'visibility_filtered_layers2',
    'visibility_filtered_layers4',
    'ceilings', 'ceilings_top', 'compose', 'compose_opaque', 'paint_over_packed_matte',
    'paint_over_merged', 'ao_multiscale', 'ao_filtered_one', 'ao_gradient_one_d4s4',
    'ao_gradient_two_d8s4', 'upsample',
    'accumulate']) {
    assert.ok(programs.has(name), `no case draws ${name}`);
  }
});
