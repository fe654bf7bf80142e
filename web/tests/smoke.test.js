// @ts-check
// The viewer's import map names only installed npm packages, each at a file that exists,
// and the packages it maps work under Node as they are installed.
import assert from "node:assert/strict";
import { existsSync, readFileSync } from "node:fs";
import { test } from "node:test";

import { decode, encode } from "fast-png";

const ROOT = new URL("../../", import.meta.url);
const VENDOR = "/static/vendor/";

/** @param {string} path */
function readJson(path) {
  return JSON.parse(readFileSync(new URL(path, ROOT), "utf8"));
}

/** The runtime npm packages: package.json dependencies and, recursively, theirs. */
function runtimePackages() {
  /** @type {Set<string>} */
  const found = new Set();
  const pending = Object.keys(readJson("package.json").dependencies ?? {});
  while (pending.length > 0) {
    const name = /** @type {string} */ (pending.pop());
    if (found.has(name)) continue;
    found.add(name);
    pending.push(...Object.keys(readJson(`node_modules/${name}/package.json`).dependencies ?? {}));
  }
  return found;
}

test("importmap maps every runtime package to an installed file under /static/vendor", () => {
  const imports = readJson("web/importmap.json").imports;
  assert.deepEqual(Object.keys(imports).sort(), [...runtimePackages()].sort());
  for (const [name, url] of Object.entries(imports)) {
    assert.ok(url.startsWith(`${VENDOR}${name}/`), `${name}: ${url}`);
    const file = `node_modules/${url.slice(VENDOR.length)}`;
    assert.ok(existsSync(new URL(file, ROOT)), `${name}: ${file} is not installed`);
  }
});

test("fast-png round-trips an asymmetric 3x2 RGBA image", () => {
  const data = new Uint8Array(3 * 2 * 4).map((_, i) => (i * 37) % 256);
  const png = encode({ width: 3, height: 2, data, channels: 4, depth: 8 });
  const back = decode(png);
  assert.equal(back.width, 3);
  assert.equal(back.height, 2);
  assert.deepEqual(Array.from(back.data), Array.from(data));
});
