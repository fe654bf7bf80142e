// @ts-check
// The inspection views' pure parts: modes, the colour ramp, the arrow grid and strokes, and
// the pixels each pass-based view paints.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  INSPECT_MODES, arrowLayout, arrowShape, channelImage, channelPixels, frontLayers, heightRange,
  inspectionPixels, parseInspectMode, rampColor,
} from '../../viewer/inspect.js';

/** @typedef {import('../../viewer/inspect.js').Texels} Texels */

/**
 * A 1×2 RGBA float image from its texels' values.
 * @param {number[][]} texels @returns {Texels}
 */
const image = (texels) => ({ rows: 1, cols: texels.length, data: Float32Array.from(texels.flat()) });

test('parseInspectMode reads every simple mode and channel:LAYER:KIND', () => {
  for (const mode of INSPECT_MODES) assert.deepEqual(parseInspectMode(mode), { mode });
  assert.deepEqual(parseInspectMode(null), { mode: 'none' });
  assert.deepEqual(parseInspectMode('channel:dome:shape'), { mode: 'channel', layer: 'dome', kind: 'shape' });
  for (const bad of ['Field', 'channel:dome', 'channel::shape', 'channel:a:b:c', 7]) {
    assert.equal(parseInspectMode(bad), null, String(bad));
  }
});

test('rampColor runs viridis from dark purple to yellow, clamped', () => {
  assert.deepEqual(rampColor(0), [68, 1, 84]);
  assert.deepEqual(rampColor(1), [253, 231, 37]);
  assert.deepEqual(rampColor(0.5), [33, 144, 141]);
  assert.deepEqual(rampColor(0.0625), [70, 23, 103]);  // halfway between the first two stops
  assert.deepEqual(rampColor(-3), rampColor(0));
  assert.deepEqual(rampColor(7), rampColor(1));
  assert.deepEqual(rampColor(NaN), rampColor(0));
});

test('rampColor grows in lightness along the ramp (a perceptual ramp reads in grey)', () => {
  const luma = (/** @type {number} */ t) => {
    const [r, g, b] = rampColor(t);
    return 0.2126 * r + 0.7152 * g + 0.0722 * b;
  };
  for (let t = 0; t < 1; t += 0.05) assert.ok(luma(t + 0.05) > luma(t), `at ${t}`);
});

test('arrowLayout puts a centred grid spacing apart', () => {
  assert.deepEqual(arrowLayout(40, 20, 16), [{ x: 12, y: 10 }, { x: 28, y: 10 }]);
  assert.equal(arrowLayout(1280, 800).length, 80 * 50);
  assert.deepEqual(arrowLayout(10, 10, 16), []);
  assert.deepEqual(arrowLayout(100, 100, 0), []);
});

test('arrowShape centres the shaft on the point along the field (y down)', () => {
  const arrow = arrowShape(10, 10, 1, 0, 16);
  assert.ok(arrow !== null);
  assert.deepEqual(arrow.tail, [10 - 6.8, 10]);
  assert.deepEqual(arrow.tip, [10 + 6.8, 10]);
  for (const [x] of arrow.head) assert.ok(x < arrow.tip[0], 'the head points back from the tip');
  const down = arrowShape(0, 0, 0, 0.5, 16);
  assert.ok(down !== null && down.tip[1] > down.tail[1], 'a positive field y points down');
});

test('arrowShape grows with |N| up to 1 and draws nothing for a vanishing field', () => {
  const length = (/** @type {number} */ fx, /** @type {number} */ fy) => {
    const arrow = arrowShape(0, 0, fx, fy, 16);
    assert.ok(arrow !== null);
    return Math.hypot(arrow.tip[0] - arrow.tail[0], arrow.tip[1] - arrow.tail[1]);
  };
  assert.ok(Math.abs(length(0.3, 0.4) - 6.8) < 1e-9);
  assert.ok(Math.abs(length(3, 4) - 13.6) < 1e-9);
  assert.equal(arrowShape(0, 0, 0.04, 0, 16), null);
  assert.equal(arrowShape(0, 0, NaN, 0, 16), null);
});

test('frontLayers picks the last layer covering each texel', () => {
  const back = image([[0, 0, 1, 0], [0, 0, 1, 0]]);
  const front = image([[0, 0, 0.2, 0], [0, 0, 0.5, 0]]);
  assert.deepEqual([...frontLayers([back, front], 2)], [0, 1]);
  assert.deepEqual([...frontLayers([front], 2)], [-1, 0]);
  assert.deepEqual([...frontLayers([], 2)], []);
});

test('heightRange spans F0 over the covered texels only', () => {
  const heights = image([[5, 0, 1, 1], [-2, 0, 1, 1]]);
  assert.deepEqual(heightRange([heights], Int32Array.from([0, 0])), { min: -2, max: 5 });
  assert.deepEqual(heightRange([heights], Int32Array.from([-1, 0])), { min: -2, max: -2 });
  assert.equal(heightRange([heights], Int32Array.from([-1, -1])), null);
});

/** passes of one layer at 1×2: the second texel outside the domain */
const PASSES = {
  prepared: [image([[1, -1, 1, 0], [0, 0, 0, 0]])],
  heights: [[image([[3, 0, 1, 1], [9, 0, 1, 0]])]],
  visibility: [image([[0.25, 1, 1, 1], [1, 1, 1, 1]])],
  ao: [image([[0.5, 0, 0, 0], [1, 0, 0, 0]])],
};

test('the field view maps N0 to red and N1 (up) to green, transparent outside', () => {
  const view = inspectionPixels('field', PASSES, 0);
  assert.ok(view !== null);
  // prepared holds the scene-frame field (y down): (1, -1) is N = (1, 1) up and right
  assert.deepEqual([...view.pixels.rgba], [255, 255, 0, 255, 0, 0, 0, 0]);
});

test("the shadow and AO views are grey, the selected light's channel", () => {
  assert.deepEqual([...(inspectionPixels('shadows', PASSES, 0)?.pixels.rgba ?? [])].slice(0, 4), [64, 64, 64, 255]);
  assert.deepEqual([...(inspectionPixels('shadows', PASSES, 1)?.pixels.rgba ?? [])].slice(0, 4), [255, 255, 255, 255]);
  assert.deepEqual([...(inspectionPixels('ao', PASSES, 0)?.pixels.rgba ?? [])], [128, 128, 128, 255, 0, 0, 0, 0]);
});

test('the heights view ramps F0 over its domain and says the range', () => {
  const view = inspectionPixels('heights', PASSES, 0);
  assert.ok(view !== null);
  assert.deepEqual([...view.pixels.rgba], [...rampColor(0.5), 255, 0, 0, 0, 0]);  // one value: mid
  assert.match(view.caption, /light 1: F0 3\.0 to 3\.0 px/);
});

test('views without passes or of a missing light give null', () => {
  assert.equal(inspectionPixels('field', null, 0), null);
  assert.equal(inspectionPixels('heights', PASSES, 1), null);
  assert.equal(inspectionPixels('shadows', PASSES, 4), null);
});

test('channelPixels shows grey, grey+alpha, RGB and RGBA at any depth', () => {
  const one = (/** @type {number} */ channels, /** @type {Uint8Array | Uint16Array | Float32Array} */ data) =>
    [...channelPixels({ rows: 1, cols: 1, channels, data }).rgba];
  assert.deepEqual(one(1, Uint8Array.of(51)), [51, 51, 51, 255]);
  assert.deepEqual(one(2, Uint16Array.of(65535, 0)), [255, 255, 255, 0]);
  assert.deepEqual(one(3, Float32Array.of(1, 0.5, 0)), [255, 128, 0, 255]);
  assert.deepEqual(one(4, Uint8Array.of(1, 2, 3, 4)), [1, 2, 3, 4]);
});

test("channelImage finds a channel in decoded layers and in the renderer's texels alike", () => {
  const png = { rows: 1, cols: 2, channels: 4, data: Uint8Array.of(255, 0, 128, 255, 0, 0, 0, 0) };
  assert.equal(channelImage([{ id: 'a', channels: { shape: png } }], 'a', 'shape'), png);
  // decoded: alpha 1 and N = (1, 1) up-right (scene y down: -1); alpha 0 outside
  const texels = image([[1, -1, 1, 0.5], [0, 0, 0, 0]]);
  const shape = channelImage([{ layer: { id: 'a' }, images: { shape: texels } }], 'a', 'shape');
  assert.ok(shape !== undefined);
  assert.deepEqual([...channelPixels(shape).rgba], [255, 255, 128, 255, 0, 0, 0, 0]);
  const dark = channelImage([{ layer: { id: 'a' }, images: { dark: texels } }], 'a', 'dark');
  assert.equal(dark?.data, texels.data);
  assert.equal(channelImage([{ id: 'a', channels: {} }], 'a', 'shape'), undefined);
  assert.equal(channelImage([{ id: 'a', channels: { shape: png } }], 'b', 'shape'), undefined);
});
