// @ts-check
// The start page's pure parts (web/editor/start.js): the API's canvas and title limits (read
// from Python), one entry per document from the stored tokens and GET /documents, the
// thumbnail's size, ages, titles.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  MAX_CANVAS_PX, MAX_TITLE, age, copyTitle, firstLight, imageSizeProblem, mergeDocuments,
  newestFirst, sizeProblem, summaryOf, thumbnailWidth, titleFromFile, titleOf,
} from '../../editor/start.js';
import { python } from '../python.js';

/** @param {string} id @param {number} updated @returns {import('../../editor/start.js').Summary} */
const summary = (id, updated) => ({ id, title: id.toUpperCase(), visibility: 'unlisted', version: 1,
  canvas: { width: 10, height: 10 }, layers: 0, created_at: updated, updated_at: updated });

test("the page's limits are the API's (DocumentCreate: canvas 1 to 8192 px a side, title 500)", () => {
  const limits = python(`
import json
from server.api.schemas import DocumentCreate
schema = DocumentCreate.model_json_schema()
canvas = schema["$defs"]["Canvas"]["properties"]
print(json.dumps({"min": canvas["width"]["minimum"], "max": canvas["width"]["maximum"],
                  "hmax": canvas["height"]["maximum"], "title": schema["properties"]["title"]["maxLength"]}))
`);
  assert.deepEqual(limits, { min: 1, max: MAX_CANVAS_PX, hmax: MAX_CANVAS_PX, title: MAX_TITLE });
});

test('a canvas size is whole pixels from 1 to 8192; the message names the side', () => {
  assert.equal(sizeProblem(512, 512), null);
  assert.equal(sizeProblem(1, 8192), null);
  assert.deepEqual(sizeProblem(0, 10), { field: 'width', message: 'Width: 1 to 8192 px (not 0)' });
  assert.deepEqual(sizeProblem(10, 8193), { field: 'height', message: 'Height: 1 to 8192 px (not 8193)' });
  assert.equal(sizeProblem(10.5, 10)?.field, 'width');
  assert.match(String(sizeProblem(NaN, 10)?.message), /Width: type a number/);
  assert.match(String(imageSizeProblem(9000, 300)), /9000 × 300 px; a canvas is at most 8192 px a side/);
  assert.equal(imageSizeProblem(8192, 1), null);
});

test('one entry per document: the listed ones with their summaries, then those known only by token', () => {
  const known = /** @type {[string, string][]} */ ([['a', 'own'], ['x', 'other'], ['b', 'own']]);
  const listed = [summary('b', 20), summary('a', 10), summary('c', 30), summary('a', 10)];
  const entries = mergeDocuments(known, listed, 'own');
  assert.deepEqual(entries.map((e) => [e.id, e.token, Boolean(e.summary)]),
    [['b', 'own', true], ['a', 'own', true], ['c', 'own', true], ['x', 'other', false]]);
  entries[3].summary = summary('x', 25);
  assert.deepEqual(newestFirst(entries).map((e) => e.id), ['c', 'x', 'b', 'a']);
  assert.deepEqual(mergeDocuments([], [], null), []);
  assert.deepEqual(mergeDocuments([['z', 't']], [], null).map((e) => e.token), ['t']);
});

test('a thumbnail fits a 256 px box and is never enlarged', () => {
  assert.equal(thumbnailWidth({ width: 512, height: 512 }), 256);
  assert.equal(thumbnailWidth({ width: 1280, height: 720 }), 256);
  assert.equal(thumbnailWidth({ width: 720, height: 1280 }), 144);
  assert.equal(thumbnailWidth({ width: 96, height: 64 }), 96);
  assert.equal(thumbnailWidth({ width: 1, height: 8192 }), 1);
});

test('ages, titles and the first light', () => {
  const now = Date.UTC(2026, 0, 10, 12);
  const at = (/** @type {number} */ s) => now / 1000 - s;
  assert.equal(age(at(5), now), 'just now');
  assert.equal(age(at(300), now), '5 minutes ago');
  assert.equal(age(at(7200), now), '2 hours ago');
  assert.equal(age(at(86400), now), 'yesterday');
  assert.equal(age(at(3 * 86400), now), '3 days ago');
  assert.match(age(at(40 * 86400), now), /2025/);
  assert.equal(titleOf(null), 'Untitled');
  assert.equal(titleOf(summary('a', 1)), 'A');
  assert.equal(copyTitle('Cat'), 'Cat (copy)');
  assert.equal(copyTitle('  '), 'Untitled (copy)');
  assert.equal(copyTitle('x'.repeat(500)).length, MAX_TITLE);
  assert.equal(titleFromFile('my cat.final.png'), 'my cat.final');
  assert.equal(titleFromFile('scan'), 'scan');
  assert.deepEqual(firstLight(100, 50), { kind: 'point', position: [20, 10, 60] });
  assert.deepEqual(summaryOf({ visibility: 'private', created_at: 1, updated_at: 2,
    document: { id: 'q', title: 'T', version: 3, canvas: { width: 4, height: 5 }, layers: [{}, {}] } }),
  { id: 'q', title: 'T', visibility: 'private', version: 3, canvas: { width: 4, height: 5 }, layers: 2, created_at: 1, updated_at: 2 });
});
