// @ts-check
/**
 * The two checks of document.json that Python's readers make and JSON.parse does not:
 * strict UTF-8 with the position of the first bad byte (``bytes.decode``), and objects
 * with a repeated key (server/storage/bundle.py ``_unique_keys``).
 */

import { repr } from './numeric.js';

/**
 * The index of the first byte that does not start a well-formed UTF-8 sequence (where
 * Python's decoder reports ``exc.start``), or -1 when ``bytes`` is valid UTF-8.
 *
 * @param {Uint8Array} bytes
 * @returns {number}
 */
export function utf8ErrorAt(bytes) {
  let i = 0;
  while (i < bytes.length) {
    const b = bytes[i];
    if (b < 0x80) {
      i += 1;
      continue;
    }
    // the sequence length and the range of its second byte (Unicode Table 3-7)
    let length = 0;
    let [lo, hi] = [0x80, 0xbf];
    if (b >= 0xc2 && b <= 0xdf) length = 2;
    else if (b >= 0xe0 && b <= 0xef) {
      length = 3;
      if (b === 0xe0) lo = 0xa0;
      if (b === 0xed) hi = 0x9f;
    } else if (b >= 0xf0 && b <= 0xf4) {
      length = 4;
      if (b === 0xf0) lo = 0x90;
      if (b === 0xf4) hi = 0x8f;
    }
    if (length === 0 || i + 1 >= bytes.length || bytes[i + 1] < lo || bytes[i + 1] > hi) return i;
    for (let k = 2; k < length; k++) {
      if (i + k >= bytes.length || bytes[i + k] < 0x80 || bytes[i + k] > 0xbf) return i;
    }
    i += length;
  }
  return -1;
}

/**
 * The repeated keys of the first JSON object, in closing order, that has any, as Python's
 * message lists them (``repeated keys 'a', 'b'``, sorted); null when no object repeats a key.
 * ``text`` must already be valid JSON.
 *
 * @param {string} text
 * @returns {string | null}
 */
export function repeatedKeys(text) {
  /** @type {{keys: string[] | null, expectKey: boolean}[]} */
  const stack = [];
  for (let i = 0; i < text.length; i++) {
    const c = text[i];
    if (c === '"') {
      let end = i + 1;
      while (text[end] !== '"') end += text[end] === '\\' ? 2 : 1;
      const top = stack[stack.length - 1];
      if (top !== undefined && top.keys !== null && top.expectKey) {
        top.keys.push(JSON.parse(text.slice(i, end + 1)));
        top.expectKey = false;
      }
      i = end;
    } else if (c === '{' || c === '[') {
      stack.push({ keys: c === '{' ? [] : null, expectKey: c === '{' });
    } else if (c === ',') {
      const top = stack[stack.length - 1];
      if (top.keys !== null) top.expectKey = true;
    } else if (c === '}' || c === ']') {
      const keys = stack.pop()?.keys;
      if (keys) {
        const repeated = [...new Set(keys.filter((key, k) => keys.indexOf(key) !== k))].sort();
        if (repeated.length > 0) return `repeated keys ${repeated.map(repr).join(', ')}`;
      }
    }
  }
  return null;
}
