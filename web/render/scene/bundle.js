// @ts-check
/**
 * Reading the ``.mock3d`` file format (DESIGN.md §5): a zip of ``document.json`` and
 * ``images/<sha256>.png``; mirrors server/storage/bundle.py read_bundle.
 *
 * Reading trusts nothing: sizes are bounded before anything is inflated, member paths
 * are checked, every member read is checked against its CRC-32 and declared size, and
 * every image against its name (the SHA-256 of its bytes). Errors name the member.
 */

import { unzipSync } from 'fflate';
import { crc32 } from './digest.js';
import { repeatedKeys, utf8ErrorAt } from './jsontext.js';
import { checkDocument, SCHEMA_VERSION } from './model.js';
import { repr } from './numeric.js';
import { decodePng, MAX_PIXELS } from './png.js';

/** @typedef {import('./model.js').Document} Document */
/** @typedef {import('./validate.js').Image} Image */
/** @typedef {{name: string, size: number, originalSize: number, crc: number}} Member */

export const DOCUMENT_NAME = 'document.json';
export const MAX_BUNDLE_BYTES = 2 ** 30;
export const MAX_DOCUMENT_BYTES = 16 * 2 ** 20;
export const MAX_MEMBERS = 4096;
const IMAGE_MEMBER = /^images\/.+\.png$/;

/**
 * @param {Uint8Array} data
 * @param {number} at
 * @returns {number}
 */
function u32(data, at) {
  return (data[at] | (data[at + 1] << 8) | (data[at + 2] << 16) | (data[at + 3] << 24)) >>> 0;
}

/**
 * The CRC-32 of each central-directory entry, in directory order (the order in which
 * fflate's filter sees them; fflate itself does not check CRCs). The directory is found
 * as fflate finds it: the end record, and the zip64 end record where there is one.
 *
 * @param {Uint8Array} data
 * @returns {number[]}
 */
function directoryCrcs(data) {
  let end = data.length - 22;
  while (u32(data, end) !== 0x06054b50) end -= 1;
  let count = data[end + 8] | (data[end + 9] << 8);
  let at = u32(data, end + 16);
  if (end >= 20 && u32(data, end - 20) === 0x07064b50 && u32(data, u32(data, end - 12)) === 0x06064b50) {
    const zip64 = u32(data, end - 12);
    [count, at] = [u32(data, zip64 + 32), u32(data, zip64 + 48)];
  }
  const crcs = [];
  for (let i = 0; i < count; i++) {
    crcs.push(u32(data, at + 16));
    const u16 = (/** @type {number} */ k) => data[at + k] | (data[at + k + 1] << 8);
    at += 46 + u16(28) + u16(30) + u16(32);
  }
  return crcs;
}

/**
 * The members by name, after refusing unsafe names, repeated names and oversized bundles
 * (``_check_members``); nothing is inflated.
 *
 * @param {Uint8Array} bytes
 * @param {number} maxTotalBytes
 * @returns {Map<string, Member>}
 */
function checkMembers(bytes, maxTotalBytes) {
  /** @type {Omit<Member, 'crc'>[]} */
  const infos = [];
  /** @type {number[]} */
  let crcs;
  try {
    // a pass that inflates nothing: fflate's filter sees every entry of the directory
    unzipSync(bytes, {
      filter: (file) => {
        infos.push(file);
        return false;
      },
    });
    crcs = directoryCrcs(bytes);
  } catch (error) {
    throw new Error('not a .mock3d bundle (not a zip file)', { cause: error });
  }
  if (infos.length > MAX_MEMBERS) throw new Error(`bundle has ${infos.length} members; the limit is ${MAX_MEMBERS}`);
  /** @type {Map<string, Member>} */
  const members = new Map();
  infos.forEach((info, i) => {
    const { name } = info;
    const parts = name.split(/[/\\]/);
    if (/^[/\\]/.test(name) || /^[A-Za-z]:/.test(name) || parts.includes('..')) {
      throw new Error(`bundle member ${repr(name)} has an unsafe path (absolute or '..')`);
    }
    if (members.has(name)) throw new Error(`bundle member ${repr(name)} appears twice`);
    members.set(name, { name, size: info.size, originalSize: info.originalSize, crc: crcs[i] });
  });
  const total = infos.reduce((sum, info) => sum + info.originalSize, 0);
  if (total > maxTotalBytes) throw new Error(`bundle inflates to ${total} bytes; the limit is ${maxTotalBytes} bytes`);
  return members;
}

/**
 * Inflate the named members (one pass over the archive), each checked against its
 * declared size and CRC-32 (``_read_member``).
 *
 * @param {Uint8Array} bytes
 * @param {Member[]} wanted
 * @returns {Map<string, Uint8Array>}
 */
function readMembers(bytes, wanted) {
  const names = new Set(wanted.map((m) => m.name));
  let current = '';
  /** @type {Record<string, Uint8Array>} */
  let files;
  try {
    files = unzipSync(bytes, {
      filter: (file) => {
        if (!names.has(file.name)) return false;
        current = file.name; // the member being inflated, for the message if it fails
        return true;
      },
    });
  } catch (error) {
    const message = error instanceof Error ? error.message : String(error);
    throw new Error(`bundle member ${repr(current)} cannot be read: ${message}`, { cause: error });
  }
  const out = new Map();
  for (const member of wanted) {
    const data = files[member.name];
    if (data.length !== member.originalSize) throw new Error(`bundle member ${repr(member.name)} does not match its declared size`);
    if (crc32(data) !== member.crc) {
      throw new Error(`bundle member ${repr(member.name)} cannot be read: Bad CRC-32 for file ${repr(member.name)}`);
    }
    out.set(member.name, data);
  }
  return out;
}

/**
 * @param {unknown} value
 * @returns {string} Python's name for the JSON value's type
 */
function pythonType(value) {
  if (Array.isArray(value)) return 'list';
  if (value === null) return 'NoneType';
  if (typeof value === 'number') return Number.isInteger(value) ? 'int' : 'float';
  return typeof value === 'string' ? 'str' : typeof value === 'boolean' ? 'bool' : 'dict';
}

/**
 * ``document.json``'s bytes as a checked document (``_read_document``, ``_parse_json``).
 *
 * @param {Uint8Array} raw
 * @returns {Document}
 */
function parseDocument(raw) {
  const bad = utf8ErrorAt(raw);
  if (bad >= 0) throw new Error(`${DOCUMENT_NAME} is not UTF-8 (byte ${bad})`);
  // a byte-order mark is kept, so that it is refused as Python's json refuses it
  const text = new TextDecoder('utf-8', { ignoreBOM: true }).decode(raw);
  /** @type {unknown} */
  let value;
  try {
    value = JSON.parse(text);
  } catch (error) {
    const message = error instanceof Error ? error.message : String(error);
    throw new Error(`${DOCUMENT_NAME} is not valid JSON: ${message}`, { cause: error });
  }
  const repeated = repeatedKeys(text);
  if (repeated !== null) throw new Error(`${DOCUMENT_NAME} is not valid JSON: ${repeated}`);
  if (pythonType(value) !== 'dict') throw new Error(`${DOCUMENT_NAME} must hold a JSON object, not ${pythonType(value)}`);
  const object = /** @type {Record<string, unknown>} */ (value);
  if (!('schema_version' in object)) throw new Error(`${DOCUMENT_NAME} has no schema_version`);
  const version = object.schema_version;
  if (version !== SCHEMA_VERSION) {
    throw new Error(`unsupported schema_version ${repr(version)}; this version reads ${SCHEMA_VERSION}`);
  }
  try {
    return checkDocument(value);
  } catch (error) {
    const message = error instanceof Error ? error.message : String(error);
    throw new Error(`${DOCUMENT_NAME} is not a valid document: ${message}`, { cause: error });
  }
}

/**
 * Every image key the document references (``Document.image_keys``).
 *
 * @param {Document} document
 * @returns {Set<string>}
 */
export function imageKeys(document) {
  const keys = new Set(document.layers.flatMap((layer) => Object.values(layer.channels)));
  for (const ref of [document.background.image, document.environment.image]) if (ref !== null) keys.add(ref);
  return keys;
}

/**
 * Read and check a ``.mock3d`` bundle (``read_bundle``); asynchronous because the
 * images' SHA-256 comes from WebCrypto.
 *
 * @param {Uint8Array} bytes the zip file
 * @param {{maxPixels?: number, maxTotalBytes?: number}} [options] the largest rows·cols of
 *   any one image (checked before it is decoded), the largest sum of the members'
 *   uncompressed sizes (checked before any is inflated)
 * @returns {Promise<{document: Document, images: Map<string, Image>}>} one image per key
 *   the document references, as decodePng gives it
 */
export async function readBundle(bytes, { maxPixels = MAX_PIXELS, maxTotalBytes = MAX_BUNDLE_BYTES } = {}) {
  for (const [name, limit] of /** @type {const} */ ([['maxPixels', maxPixels], ['maxTotalBytes', maxTotalBytes]])) {
    if (!Number.isInteger(limit) || limit < 1) throw new Error(`${name}: must be a positive integer, got ${repr(limit)}`);
  }
  const members = checkMembers(bytes, maxTotalBytes);
  const info = members.get(DOCUMENT_NAME);
  if (info === undefined) throw new Error(`not a .mock3d bundle (no ${DOCUMENT_NAME})`);
  if (info.originalSize > MAX_DOCUMENT_BYTES) {
    throw new Error(`${DOCUMENT_NAME} is ${info.originalSize} bytes; the limit is ${MAX_DOCUMENT_BYTES}`);
  }
  const document = parseDocument(/** @type {Uint8Array} */ (readMembers(bytes, [info]).get(DOCUMENT_NAME)));
  const keys = imageKeys(document);
  const missing = [...keys].filter((key) => !members.has(`images/${key}.png`)).sort();
  if (missing.length > 0) throw new Error(`bundle lacks images for keys: ${missing.join(', ')}`);
  // every image member is verified against its name, referenced or not
  const names = new Set([...keys].map((key) => `images/${key}.png`));
  for (const name of members.keys()) if (IMAGE_MEMBER.test(name)) names.add(name);
  const sorted = [...names].sort();
  const data = readMembers(bytes, sorted.map((name) => /** @type {Member} */ (members.get(name))));
  /** @type {Map<string, Image>} */
  const images = new Map();
  for (const name of sorted) {
    const png = /** @type {Uint8Array} */ (data.get(name));
    // fflate's members are views of plain ArrayBuffers, as WebCrypto's types ask
    const hash = new Uint8Array(await crypto.subtle.digest('SHA-256', /** @type {Uint8Array<ArrayBuffer>} */ (png)));
    const digest = Array.from(hash, (byte) => byte.toString(16).padStart(2, '0')).join('');
    const key = name.slice('images/'.length, -'.png'.length);
    if (digest !== key) throw new Error(`image ${repr(name)} is corrupt or misnamed: its bytes hash to ${digest}`);
    if (!keys.has(key)) continue;
    try {
      images.set(key, decodePng(png, name, { maxPixels }));
    } catch (error) {
      const message = error instanceof Error ? error.message.slice(name.length + 2) : String(error);
      throw new Error(`image ${repr(name)} cannot be decoded: ${message}`, { cause: error });
    }
  }
  return { document, images };
}
