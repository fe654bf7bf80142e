// @ts-check
// Edits as data (web/editor/ops.js) and their history (web/editor/history.js): each op's
// inverse puts back exactly what it changed, and the stacks survive a reload.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { History, LIMIT } from '../../editor/history.js';
import { applyOp, inverseOf, merged, priorOf, unchanged } from '../../editor/ops.js';

const layer = (/** @type {string} */ id) => ({
  id, name: id, visible: true, z: 0, tilt: [0, 0],
  placement: { x: 0, y: 0, scale: 1, rotation_deg: 0, flip_x: false, flip_y: false },
  material: { s2: 0.5, color: [0.8, 0.8, 0.8], specular: 0 },
  channels: { shape: `${id}-shape`, albedo: `${id}-albedo` },
});
const doc = () => ({
  title: 'T', ambient: 0.1, render: { ao: 'horizon', shadows: true },
  lights: [{ kind: 'point', position: [1, 2, 3], color: [1, 1, 1], intensity: 1, radius_px: 0, decay: 0 }],
  layers: [layer('a'), layer('b')],
  background: { color: [1, 1, 1, 1], image: null }, environment: { color: [0.5, 0.5, 0.5], image: null },
});
const noImages = async () => { throw new Error('no image should be read'); };

test('a patch undone by the prior values of exactly its fields, nested field by field', async () => {
  const before = doc();
  const op = /** @type {const} */ ({ kind: 'patchLayer', layer: 'b', patch: { placement: { x: 12, flip_x: true }, material: { s2: 0.9 } } });
  const undo = await inverseOf(op, before, noImages);
  assert.deepEqual(undo, { kind: 'patchLayer', layer: 'b', patch: { placement: { x: 0, flip_x: false }, material: { s2: 0.5 } } });
  const after = merged(before.layers[1], op.patch);
  assert.equal(after.placement.x, 12);
  assert.equal(after.placement.scale, 1); // untouched fields stay
  assert.deepEqual(merged(after, /** @type {any} */ (undo).patch), before.layers[1]);
});

test('a document patch, the lights and the order are undone by what they replaced', async () => {
  const before = doc();
  assert.deepEqual(await inverseOf({ kind: 'patchDocument', patch: { title: 'U', render: { ao: 'off' } } }, before, noImages),
    { kind: 'patchDocument', patch: { title: 'T', render: { ao: 'horizon' } } });
  const lights = await inverseOf({ kind: 'lights', lights: [] }, before, noImages);
  assert.deepEqual(lights, { kind: 'lights', lights: before.lights });
  assert.notEqual(/** @type {any} */ (lights).lights, before.lights); // a copy, not the live array
  assert.deepEqual(await inverseOf({ kind: 'order', order: ['b', 'a'] }, before, noImages), { kind: 'order', order: ['a', 'b'] });
});

test('deleting a layer is undone by re-adding it with its images, fields and place', async () => {
  const before = doc();
  /** @type {string[]} */
  const read = [];
  const images = async (/** @type {string | null} */ id, /** @type {string} */ kind) => { read.push(`${id}/${kind}`); return new Blob([kind]); };
  const undo = /** @type {any} */ (await inverseOf({ kind: 'deleteLayer', layer: 'a' }, before, images));
  assert.equal(undo.kind, 'addLayer');
  assert.equal(undo.index, 0);
  assert.deepEqual(undo.layer, before.layers[0]);
  assert.deepEqual(Object.keys(undo.files).sort(), ['albedo', 'shape']);
  assert.deepEqual(read.sort(), ['a/albedo', 'a/shape']);
  assert.deepEqual(await inverseOf(undo, before, noImages), { kind: 'deleteLayer', layer: 'a' });
});

test('a channel replaced is undone by the old image; one added by removing it', async () => {
  const before = doc();
  const images = async (/** @type {string | null} */ _id, /** @type {string} */ kind) => new Blob([`old ${kind}`]);
  const undo = /** @type {any} */ (await inverseOf({ kind: 'channels', layer: 'a', files: { shape: new Blob(['new']), depth: new Blob(['d']) }, remove: [] }, before, images));
  assert.deepEqual(Object.keys(undo.files), ['shape']);
  assert.equal(await undo.files.shape.text(), 'old shape');
  assert.deepEqual(undo.remove, ['depth']);
});

test('a backdrop image set is undone by the one it replaced, or by removing it', async () => {
  const before = doc();
  const op = /** @type {const} */ ({ kind: 'backdrop', which: 'background', image: new Blob(['new']) });
  assert.deepEqual(await inverseOf(op, before, noImages), { kind: 'backdrop', which: 'background', image: null });
  before.environment.image = /** @type {any} */ ('sky');
  const undo = /** @type {any} */ (await inverseOf({ kind: 'backdrop', which: 'environment', image: null }, before,
    async (/** @type {string | null} */ layer, /** @type {string} */ which) => new Blob([`${layer}:${which}`])));
  assert.equal(await undo.image.text(), 'null:environment');
});

test('an edit of a missing layer says which layer', async () => {
  await assert.rejects(inverseOf({ kind: 'patchLayer', layer: 'zz', patch: { z: 1 } }, doc(), noImages), /no layer "zz"/);
});

test('a patch that changes nothing is recognised (the page then sends nothing)', () => {
  const d = doc();
  assert.equal(unchanged(d.layers[0], { placement: { x: 0 } }), true);
  assert.equal(unchanged(d.layers[0], { placement: { x: 1 } }), false);
  assert.deepEqual(priorOf({ a: 1 }, { b: 2 }), { b: null });
});

test('applyOp sends each write with the ETag it was given and returns the new one', async () => {
  /** @type {any[]} */
  const calls = [];
  const client = /** @type {any} */ ({
    patchLayer: async (/** @type {any[]} */ ...args) => { calls.push(['patchLayer', ...args]); return { etag: '"2"' }; },
    putChannels: async (/** @type {any[]} */ ...args) => { calls.push(['putChannels', ...args.slice(0, 2), args[3]]); return { etag: '"3"' }; },
    deleteChannel: async (/** @type {any[]} */ ...args) => { calls.push(['deleteChannel', ...args]); return { etag: '"4"' }; },
  });
  assert.equal(await applyOp(client, 'D', { kind: 'patchLayer', layer: 'a', patch: { z: 3 } }, '"1"'), '"2"');
  assert.deepEqual(calls[0], ['patchLayer', 'D', 'a', { z: 3 }, '"1"']);
  assert.equal(await applyOp(client, 'D', { kind: 'channels', layer: 'a', files: { shape: new Blob([]) }, remove: ['depth'] }, '"1"'), '"4"');
  assert.deepEqual(calls.slice(1), [['putChannels', 'D', 'a', '"1"'], ['deleteChannel', 'D', 'a', 'depth', '"3"']]);
});

test('history: undo moves a change to redo, a new change clears redo, and a reload keeps both', async () => {
  /** @type {Map<string, any>} */
  const kept = new Map();
  const keeper = { load: async (/** @type {string} */ id) => structuredClone(kept.get(id) ?? null), save: async (/** @type {string} */ id, /** @type {any} */ s) => { kept.set(id, structuredClone(s)); } };
  const history = await new History('D', keeper).restore();
  const change = (/** @type {string} */ label) => ({ label, redo: /** @type {any} */ ({ kind: 'order', order: [label] }), undo: /** @type {any} */ ({ kind: 'order', order: [] }) });
  await history.push(change('one'));
  await history.push(change('two'));
  await history.undone();
  assert.equal(history.nextUndo?.label, 'one');
  assert.equal(history.nextRedo?.label, 'two');
  const reloaded = await new History('D', keeper).restore();
  assert.equal(reloaded.nextUndo?.label, 'one');
  assert.equal(reloaded.nextRedo?.label, 'two');
  await reloaded.push(change('three'));
  assert.equal(reloaded.nextRedo, null);
  for (let i = 0; i < LIMIT + 5; i += 1) await reloaded.push(change(`n${i}`));
  assert.equal(reloaded.undoStack.length, LIMIT);
});
