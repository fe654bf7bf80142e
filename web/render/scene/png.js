// @ts-check
/**
 * PNG decoding with fast-png; mirrors server/storage/codecs.py decode_png.
 *
 * fast-png 8.0.0 decodes (chunk CRCs, inflation, row filters, Adam7, palettes). What is
 * this project's own comes before and after it:
 * - before: the signature and IHDR are read and an image over ``maxPixels`` refused before
 *   anything is inflated; then the image data is inflated once, counting bytes only, and
 *   refused unless it comes to exactly the size IHDR implies (fast-png inflates without a
 *   bound, so a decompression bomb would otherwise exhaust memory). fast-png is handed
 *   only IHDR, PLTE, tRNS, IDAT and IEND: it would inflate an iCCP profile without a bound,
 *   and this project ignores every other chunk, as decode_png's arrays do.
 * - after: the arrays Python gives numpy: palette → RGB, or RGBA with a tRNS chunk;
 *   grey+alpha → RGBA with the grey replicated; a tRNS colour key adds alpha (8 bits: the
 *   key's low byte, as Pillow compares it; 16 bits: the whole key, as pypng); grey below
 *   8 bits scaled to 0..255, as Pillow does.
 *
 * Refused here though Python reads them: interlaced images below 8 bits per sample (fast-png
 * 8.0.0 decodes them wrongly, taking each pass row as one byte per pixel); what the PNG
 * spec forbids and Pillow tolerates: a repeated IHDR, PLTE or tRNS chunk, PLTE or tRNS
 * after the image data, IDAT chunks split by other chunks, image data that inflates to less
 * than IHDR implies, a tRNS key of the wrong length; and what fast-png refuses: palette
 * indices or tRNS entries past the palette, a PLTE whose length is not a multiple of 3,
 * tRNS with an alpha channel, and an RGB key on an image of 1 or 2 pixels (it takes the
 * key's 3 samples for alphas, one a pixel). Not checked: the CRCs of the chunks fast-png
 * is not handed, and the zlib stream's Adler-32 (fflate skips it; the IDAT CRCs cover the
 * same bytes).
 */

import { convertIndexedToRgb, decode } from 'fast-png';
import { Unzlib } from 'fflate';

/** @typedef {import('./validate.js').Image} Image */
/** @typedef {{width: number, height: number, depth: number, colorType: number, interlaced: boolean}} Header */

/** Largest rows·cols accepted by default (codecs.MAX_PIXELS). */
export const MAX_PIXELS = 40_000_000;

const SIGNATURE = [137, 80, 78, 71, 13, 10, 26, 10];
/** @type {Record<number, [number, number[]]>} colour type → samples per pixel, allowed depths */
const COLOR_TYPES = { 0: [1, [1, 2, 4, 8, 16]], 2: [3, [8, 16]], 3: [1, [1, 2, 4, 8]], 4: [2, [8, 16]], 6: [4, [8, 16]] };
/** Adam7 passes as [first col, first row, col step, row step] (PNG spec §8.2). */
const ADAM7 = [[0, 0, 8, 8], [4, 0, 8, 8], [0, 4, 4, 8], [2, 0, 4, 4], [0, 2, 2, 4], [1, 0, 2, 2], [0, 1, 1, 2]];
const HANDED_ON = new Set(['IHDR', 'PLTE', 'tRNS', 'IDAT', 'IEND']);
// Input fed to the inflater at a time: one step inflates to at most ~1032 times this (66 MB),
// which bounds how far past the limit a bomb gets.
const INFLATE_STEP = 1 << 16;

/**
 * @param {unknown} error
 * @returns {string}
 */
function messageOf(error) {
  return error instanceof Error ? error.message : String(error);
}

/**
 * The signature and IHDR, checked as ``read_png_header`` checks them.
 *
 * @param {Uint8Array} bytes
 * @param {(message: string) => Error} fail
 * @returns {Header}
 */
function readHeader(bytes, fail) {
  if (bytes.length < 8 || SIGNATURE.some((b, i) => bytes[i] !== b)) {
    throw fail('data is not a PNG (missing PNG signature)');
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length < 33 || view.getUint32(8) !== 13 || String.fromCharCode(...bytes.subarray(12, 16)) !== 'IHDR') {
    throw fail('PNG does not start with a 13-byte IHDR chunk');
  }
  const [width, height] = [view.getUint32(16), view.getUint32(20)];
  const [depth, colorType, compression, filtering, interlace] = bytes.subarray(24, 29);
  if (!(width > 0 && width < 2 ** 31 && height > 0 && height < 2 ** 31)) {
    throw fail(`PNG declares an invalid size ${width}x${height}`);
  }
  if (!(colorType in COLOR_TYPES) || !COLOR_TYPES[colorType][1].includes(depth)) {
    throw fail(`PNG declares bit depth ${depth} with colour type ${colorType}`);
  }
  if (compression !== 0 || filtering !== 0 || (interlace !== 0 && interlace !== 1)) {
    throw fail('PNG declares an unknown compression, filter or interlace method');
  }
  return { width, height, depth, colorType, interlaced: interlace === 1 };
}

/**
 * The chunks up to IEND as [type, start, end] (end after the CRC), refusing truncation
 * and the chunk orders the PNG spec forbids.
 *
 * @param {Uint8Array} bytes
 * @param {(message: string) => Error} fail
 * @returns {[string, number, number][]}
 */
function chunksOf(bytes, fail) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  /** @type {[string, number, number][]} */
  const chunks = [];
  for (let at = SIGNATURE.length; ; ) {
    if (at + 12 > bytes.length) throw fail('PNG is truncated (it ends before its IEND chunk)');
    const type = String.fromCharCode(...bytes.subarray(at + 4, at + 8));
    const end = at + 12 + view.getUint32(at);
    if (end > bytes.length) throw fail(`PNG is truncated inside its b'${type}' chunk`);
    chunks.push([type, at, end]);
    if (type === 'IEND') break;
    at = end;
  }
  const types = chunks.map(([type]) => type);
  const [first, last] = [types.indexOf('IDAT'), types.lastIndexOf('IDAT')];
  for (const type of ['IHDR', 'PLTE', 'tRNS']) {
    if (types.indexOf(type) !== types.lastIndexOf(type)) throw fail(`PNG has more than one ${type} chunk`);
    if (first >= 0 && types.indexOf(type) > first) throw fail(`PNG has its ${type} chunk after its image data (IDAT)`);
  }
  if (types.slice(first, last + 1).some((type) => type !== 'IDAT')) {
    throw fail('PNG image data is split: its IDAT chunks are not consecutive');
  }
  return chunks;
}

/**
 * Bytes of filtered scanlines the header implies (``png_raw_size``).
 *
 * @param {Header} header
 * @returns {number}
 */
function rawSize({ width, height, depth, colorType, interlaced }) {
  const samples = COLOR_TYPES[colorType][0];
  return (interlaced ? ADAM7 : [[0, 0, 1, 1]]).reduce((total, [c0, r0, cs, rs]) => {
    const [cols, rows] = [Math.ceil((width - c0) / cs), Math.ceil((height - r0) / rs)];
    return cols > 0 && rows > 0 ? total + rows * (1 + Math.ceil((cols * samples * depth) / 8)) : total;
  }, 0);
}

/**
 * Refuse image data that does not inflate to exactly ``size`` bytes, inflating no further
 * than just past it (the decompression-bomb check of ``check_png_body``).
 *
 * @param {Uint8Array} stream the IDAT chunks' data, joined
 * @param {number} size
 * @param {(message: string) => Error} fail
 */
function checkInflatedSize(stream, size, fail) {
  let total = 0;
  const inflater = new Unzlib((chunk) => {
    total += chunk.length;
  });
  try {
    for (let at = 0; at < stream.length && total <= size; at += INFLATE_STEP) {
      const end = Math.min(stream.length, at + INFLATE_STEP);
      inflater.push(stream.subarray(at, end), end === stream.length);
    }
  } catch (error) {
    throw fail(`PNG image data is corrupt: ${messageOf(error)}`);
  }
  if (total > size) throw fail('PNG image data inflates to more than its header declares');
  if (total < size) throw fail(`PNG image data is short: it inflates to ${total} bytes, its header declares ${size}`);
}

/**
 * @param {Uint8Array[]} parts
 * @returns {Uint8Array}
 */
function concat(parts) {
  const out = new Uint8Array(parts.reduce((sum, part) => sum + part.length, 0));
  let at = 0;
  for (const part of parts) {
    out.set(part, at);
    at += part.length;
  }
  return out;
}

/**
 * Grey → 2-D, grey+alpha → RGBA, a colour key → RGBA with alpha 0 where it matches.
 *
 * @param {Header} header
 * @param {Uint8Array | Uint16Array} samples
 * @param {number} spp samples per pixel
 * @param {number[] | null} key
 * @returns {Image}
 */
function convert({ width, height, colorType }, samples, spp, key) {
  const pixels = width * height;
  if (colorType !== 4 && key === null) return { rows: height, cols: width, channels: spp, data: samples };
  const rgba = samples instanceof Uint16Array ? new Uint16Array(pixels * 4) : new Uint8Array(pixels * 4);
  const opaque = samples instanceof Uint16Array ? 65535 : 255;
  for (let p = 0; p < pixels; p++) {
    const s = p * spp;
    if (colorType === 4) {
      rgba.fill(samples[s], 4 * p, 4 * p + 3);
      rgba[4 * p + 3] = samples[s + 1];
      continue;
    }
    let match = true;
    for (let k = 0; k < spp; k++) {
      rgba[4 * p + k] = samples[s + k];
      if (samples[s + k] !== /** @type {number[]} */ (key)[k]) match = false;
    }
    if (spp === 1) rgba.fill(samples[s], 4 * p + 1, 4 * p + 3);
    rgba[4 * p + 3] = match ? 0 : opaque;
  }
  return { rows: height, cols: width, channels: 4, data: rgba };
}

/**
 * Decode PNG bytes as ``server.storage.codecs.decode_png`` does.
 *
 * @param {Uint8Array} bytes the PNG file
 * @param {string} name what the bytes are, for messages (every error starts with it)
 * @param {{maxPixels?: number}} [options] largest rows·cols accepted, checked before decoding
 * @returns {Image} Uint16Array data for 16-bit PNGs, else Uint8Array; channels 1, 3 or 4
 */
export function decodePng(bytes, name, { maxPixels = MAX_PIXELS } = {}) {
  /** @param {string} message */
  const fail = (message) => new Error(`${name}: ${message}`);
  if (!Number.isInteger(maxPixels) || maxPixels < 1) {
    throw new Error(`maxPixels: must be a positive integer, got ${maxPixels}`);
  }
  const header = readHeader(bytes, fail);
  const { width, height, depth, colorType } = header;
  if (width * height > maxPixels) {
    throw fail(`image is ${width}x${height} = ${width * height} pixels; the limit is ${maxPixels}`);
  }
  if (header.interlaced && depth < 8) {
    throw fail(`PNG is interlaced at ${depth} bits per sample, which cannot be decoded here; re-save it non-interlaced or at 8 bits per sample`);
  }
  const chunks = chunksOf(bytes, fail).filter(([type]) => HANDED_ON.has(type));
  const stream = concat(chunks.filter(([type]) => type === 'IDAT').map(([, start, end]) => bytes.subarray(start + 8, end - 4)));
  if (stream.length === 0) throw fail('PNG has no image data (no IDAT chunk)');
  checkInflatedSize(stream, rawSize(header), fail);

  /** @type {import('fast-png').DecodedPng} */
  let png;
  /** @type {Uint8Array | Uint16Array} */
  let samples;
  const handed = concat([Uint8Array.from(SIGNATURE), ...chunks.map(([, start, end]) => bytes.subarray(start, end))]);
  try {
    png = decode(handed, { checkCrc: true });
    if (colorType === 3) {
      const channels = png.palette?.[0]?.length;
      if (channels === undefined) throw new Error('a palette image (colour type 3) needs a PLTE chunk');
      return { rows: height, cols: width, channels, data: convertIndexedToRgb(png) };
    }
    samples = /** @type {Uint8Array | Uint16Array} */ (png.data);
  } catch (error) {
    throw fail(`cannot decode PNG: ${messageOf(error)}`);
  }
  const spp = COLOR_TYPES[colorType][0];
  if (depth < 8) {
    // grey, one packed row after another (fast-png leaves them packed): scale as Pillow does
    const [packed, rowBytes, mask] = [samples, Math.ceil((width * depth) / 8), (1 << depth) - 1];
    samples = new Uint8Array(width * height);
    for (let r = 0; r < height; r++) {
      for (let c = 0, bit = 0; c < width; c++, bit += depth) {
        samples[r * width + c] = ((packed[r * rowBytes + (bit >> 3)] >> (8 - depth - (bit & 7))) & mask) * (255 / mask);
      }
    }
  }
  const trns = png.transparency;
  if (trns === undefined) return convert(header, samples, spp, null);
  if (trns.length !== spp) throw fail(`PNG tRNS chunk holds ${2 * trns.length} bytes; colour type ${colorType} needs ${2 * spp}`);
  // Pillow compares 8-bit pixels with the key's low bytes, and reads a 1-bit key as white
  /** @type {number[]} */
  let key = depth === 16 ? [...trns] : [...trns].map((k) => k & 0xff);
  if (depth === 1) key = [trns[0] !== 0 ? 255 : 0];
  return convert(header, samples, spp, key);
}
