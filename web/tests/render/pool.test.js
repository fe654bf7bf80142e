// @ts-check
// The Frame's pool of render targets (web/render/frame.js; tests/render/test_pool.py holds
// server/render/frame.py to the same rules), on a stand-in for WebGL2 that counts textures.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Frame, POOL_BYTES } from '../../render/frame.js';
import { python } from '../python.js';

/** A WebGL2 stand-in: constants are numbers, calls do nothing; textures made are counted. */
function standIn() {
  const made = { textures: 0 };
  /** @type {Map<string, number>} */
  const constants = new Map();
  /** @type {any} */
  const gl = new Proxy({}, {
    get(_, name) {
      if (typeof name !== 'string') return undefined;
      if (/^[A-Z0-9_]+$/.test(name)) {
        if (!constants.has(name)) constants.set(name, 0x1000 * (constants.size + 1));
        return constants.get(name);
      }
      if (name === 'getParameter') return () => 16384;
      if (name === 'checkFramebufferStatus') return () => gl.FRAMEBUFFER_COMPLETE;
      if (name === 'isContextLost') return () => false;
      if (name === 'createTexture') {
        return () => {
          made.textures += 1;
          return {};
        };
      }
      return () => ({});
    },
  });
  return { frame: new Frame(/** @type {WebGL2RenderingContext} */ (gl), {}), made };
}

/** @param {Frame} frame @param {import('../../render/frame.js').Target[]} targets */
function release(frame, ...targets) {
  for (const [textures, fbo] of targets) frame.release(...textures, fbo);
}

test('a grid takes the smallest free grid target that fits', () => {
  const { frame, made } = standIn();
  const grid = { roundTo: 128, cleared: false };
  const small = frame.target(300, 200, 1, grid);
  const large = frame.target(600, 400, 1, grid);
  assert.deepEqual([small[1].size, large[1].size], [[384, 256], [640, 512]]);
  release(frame, large, small);
  const before = made.textures;
  const taken = frame.target(100, 100, 1, { roundTo: 128 }); // cleared where it lies
  const wider = frame.target(500, 100, 1, grid);
  assert.equal(taken[0][0], small[0][0]);
  assert.equal(wider[0][0], large[0][0]);
  assert.equal(made.textures, before);
  const again = frame.target(100, 100, 1, grid);
  assert.deepEqual([made.textures - before, again[1].size], [1, [128, 128]]);
});

test('a target of its own size takes no other, nor a grid one of another kind', () => {
  const { frame, made } = standIn();
  const grid = frame.target(300, 200, 1, { roundTo: 128, cleared: false });
  release(frame, grid);
  const before = made.textures;
  frame.target(300, 200);
  frame.target(100, 100, 1, { roundTo: 128, linear: true, cleared: false });
  frame.target(100, 100, 2, { roundTo: 128, cleared: false });
  assert.equal(made.textures - before, 4);
  assert.equal(frame.target(384, 256)[0][0], grid[0][0]);
});

test('past the budget the target handed back first goes', () => {
  const { frame } = standIn();
  // three targets of a third of the budget and a bit: two fit
  const side = Math.ceil(Math.sqrt(POOL_BYTES / 3 / 16)) + 1;
  const [first, second, third] = [0, 1, 2].map(() => frame.target(side, side));
  release(frame, second, first, third);
  assert.deepEqual(frame._pool.map((kept) => kept.textures[0]), [first[0][0], third[0][0]]);
});

test('the budget is the Python one', () => {
  assert.equal(POOL_BYTES, python(`
from server.render.frame import POOL_BYTES
print(POOL_BYTES)`));
});
