// @ts-check
// The start page's pure parts (web/editor/start.js): the API's canvas and title limits (read
// from Python), one entry per document from the stored tokens and GET /documents, the
// thumbnail's size, ages, titles; what a file is from its first bytes (as the server sniffs
// them), and the own token's retry.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ApiError } from '../../editor/api.js';
import {
  MAX_CANVAS_PX, MAX_TITLE, SNIFF_BYTES, age, asThisBrowser, byteSize, copyTitle, firstLight,
  imageSizeProblem, mergeDocuments, newestFirst, routeOf, sizeProblem, sniffFile, summaryOf,
  thumbnailWidth, titleFromFile, titleOf, unknownFileProblem,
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

test('a file is sniffed from its first bytes as the server does (pictures, PSD, OpenRaster, zip)', () => {
  const made = python(`
import base64, io, json, zipfile
import numpy as np
from PIL import Image
from server.scene.model import Canvas, Document
from server.storage.bundle import write_bundle
from server.storage.layered import sniff_layered
from tests.layered_files import ora_bytes, paintings, psd_bytes

def picture(fmt):
    buffer = io.BytesIO()
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(buffer, fmt)
    return buffer.getvalue()

bundle = io.BytesIO()
write_bundle(bundle, Document(id="d", canvas=Canvas(width=4, height=4)), {})
files = {"png": picture("PNG"), "jpeg": picture("JPEG"), "gif": picture("GIF"),
         "webp": picture("WEBP"), "psd": psd_bytes(paintings()[:1]), "ora": ora_bytes(paintings()),
         "zip": bundle.getvalue(), "late-mimetype": ora_bytes(paintings(), mimetype_first=False),
         "text": b"not a picture, only words"}
print(json.dumps({name: {"head": base64.b64encode(data[:${SNIFF_BYTES}]).decode(),
                         "server": sniff_layered(data)} for name, data in files.items()}))
`);
  /** @type {Object<string, string | null>} */
  const kinds = {};
  for (const [name, { head, server }] of Object.entries(made)) {
    const kind = sniffFile(new Uint8Array(Buffer.from(head, 'base64')));
    kinds[name] = kind;
    // a layered file for the server is one for the page, and the reverse
    assert.equal(kind === 'psd' || kind === 'ora', server !== null, name);
  }
  assert.deepEqual(kinds, { png: 'png', jpeg: 'jpeg', gif: 'gif', webp: 'webp', psd: 'psd', ora: 'ora',
    zip: 'zip', 'late-mimetype': 'zip', text: null });
  assert.deepEqual(['png', 'jpeg', 'gif', 'webp'].map((k) => routeOf(/** @type {any} */ (k))), Array(4).fill('picture'));
  assert.deepEqual([routeOf('psd'), routeOf('ora'), routeOf('zip'), routeOf(null)], ['import', 'import', 'import', null]);
  assert.equal(sniffFile(new Uint8Array([0x50, 0x4b, 0x03])), null); // too short for a zip
  assert.equal(sniffFile(new Uint8Array([])), null);
  assert.match(unknownFileProblem('x.psd'), /^“x\.psd” was not opened: it is not a \.mock3d bundle, a Photoshop/);
  assert.deepEqual([byteSize(900), byteSize(340_400), byteSize(1_250_000), byteSize(256e6)],
    ['900 B', '340 KB', '1.3 MB', '256 MB']);
});

test("the own token's 401 is retried once without a token; other failures are not", async () => {
  /** @type {(string | null)[]} */
  const seen = [];
  const refuse = (/** @type {number} */ status) => async (/** @type {import('../../editor/api.js').Client} */ client) => {
    seen.push(client.token);
    if (client.token || status !== 401) throw new ApiError(status, { detail: `HTTP ${status}` });
    return 'made';
  };
  assert.equal(await asThisBrowser('own', refuse(401)), 'made');
  assert.deepEqual(seen, ['own', null]);
  seen.length = 0;
  await assert.rejects(asThisBrowser('own', refuse(422)), /HTTP 422/);
  await assert.rejects(asThisBrowser(null, refuse(500)), /HTTP 500/);
  assert.deepEqual(seen, ['own', null]);
  seen.length = 0;
  assert.equal(await asThisBrowser('own', async (client) => client.token), 'own');
});
