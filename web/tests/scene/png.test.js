// @ts-check
// decodePng against server.storage.codecs.decode_png on PNGs that Python writes: every
// colour type at 8 and 16 bits, interlaced or not, grey and palette below 8 bits, every row
// filter, palettes with tRNS and tRNS colour keys; and every refusal, with Python's message
// where the two share it.
//
// Refused here though Python reads them (REFUSED below): interlaced images below 8 bits per
// sample (fast-png 8.0.0, which decodes, gets them wrong), and what the PNG spec forbids and
// Pillow tolerates: a repeated IHDR, PLTE or tRNS chunk, PLTE or tRNS after the image data,
// IDAT chunks split by another chunk, image data that inflates to less than IHDR implies
// (Pillow leaves the missing rows zero), a tRNS key of the wrong length, palette indices or
// tRNS entries past the palette, a PLTE whose length is not a multiple of 3, and tRNS with
// an alpha channel; and, fast-png's quirk, an RGB colour key on an image of 1 or 2 pixels
// (it takes the key's 3 samples for alphas, one a pixel). No longer checked, so no longer tested: the zlib stream's Adler-32
// (fflate skips it; the IDAT CRCs cover the same bytes) and the CRCs of chunks other than
// IHDR, PLTE, tRNS, IDAT and IEND (they are not handed to fast-png).
import test from 'node:test';
import assert from 'node:assert/strict';
import { deflateSync } from 'node:zlib';
import { encode } from 'fast-png';
import { crc32 } from '../../render/scene/digest.js';
import { decodePng } from '../../render/scene/png.js';
import { python } from '../python.js';

const CASES = python(String.raw`
import base64, io, json, struct, zlib
import numpy as np, png
from PIL import Image
from server.storage.codecs import decode_png, encode_png

def chunk(t, b): return struct.pack('>I', len(b)) + t + b + struct.pack('>I', zlib.crc32(t + b))
def ihdr(w, h, depth, ct, interlace=0, comp=0): return chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, depth, ct, comp, 0, interlace))
def mk(w, h, depth, ct, raw, before=b'', interlace=0, after=b'', z=None):
    data = zlib.compress(raw) if z is None else z
    return b'\x89PNG\r\n\x1a\n' + ihdr(w, h, depth, ct, interlace) + before + chunk(b'IDAT', data) + after + chunk(b'IEND', b'')
def pypng(rows, **kw):
    out = io.BytesIO(); png.Writer(**kw).write(out, rows); return out.getvalue()
def pil(array, mode, **info):
    out = io.BytesIO(); image = Image.fromarray(array, mode) if mode else array
    image.save(out, format='PNG', **info); return out.getvalue()
def filtered(rows, bpp, types):
    # rows of bytes, filtered with the given filter type per row (PNG spec §9)
    out, prev = b'', bytes(len(rows[0]))
    for row, t in zip(rows, types):
        line = bytearray()
        for i, x in enumerate(row):
            a = row[i - bpp] if i >= bpp else 0; b = prev[i]; c = prev[i - bpp] if i >= bpp else 0
            if t == 0: pred = 0
            elif t == 1: pred = a
            elif t == 2: pred = b
            elif t == 3: pred = (a + b) // 2
            else:
                p = a + b - c; pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else b if pb <= pc else c
            line.append((x - pred) % 256)
        out += bytes([t]) + bytes(line); prev = row
    return out

rng = np.random.default_rng(7)
cases = {}
# canonical encodings, as the service stores them: an asymmetric 2x3 image of each kind
for ch in (1, 3, 4):
    for dtype in (np.uint8, np.uint16):
        top = np.iinfo(dtype).max
        a = rng.integers(0, top + 1, size=(2, 3, ch) if ch > 1 else (2, 3), dtype=np.int64).astype(dtype)
        cases[f'encode_png ch{ch} {dtype.__name__}'] = encode_png(a)
# Pillow's own files (adaptive filters, palettes, transparency)
img = rng.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
cases['pillow rgb'] = pil(img, 'RGB')
cases['pillow la'] = pil(rng.integers(0, 256, size=(4, 3, 2), dtype=np.uint8), 'LA')
cases['pillow p'] = pil(Image.fromarray(img).quantize(5), None)
cases['pillow p transparency'] = pil(Image.fromarray(img).quantize(5), None, transparency=2)
cases['pillow 1-bit'] = pil(Image.fromarray(img[..., 0] > 128), None)
cases['pillow rgb transparency'] = pil(img, 'RGB', transparency=tuple(int(v) for v in img[1, 2]))
cases['pillow rgba interlaced'] = pil(rng.integers(0, 256, size=(9, 10, 4), dtype=np.uint8), 'RGBA', interlace=1)
# pypng: low bit depths, keys, interlacing (Adam7 on 10x9 covers every pass)
g = lambda d, w, h: [[int(v) for v in rng.integers(0, 2 ** d, size=w)] for _ in range(h)]
for d in (1, 2, 4, 8, 16):
    for il in (False, True):
        cases[f'grey{d} interlace={il}'] = pypng(g(d, 10, 9), width=10, height=9, greyscale=True, bitdepth=d, interlace=il)
cases['grey1 key'] = pypng([[0, 1, 1], [1, 0, 1]], width=3, height=2, greyscale=True, bitdepth=1, transparent=1)
cases['grey2 key (no match: Pillow compares the raw key)'] = pypng([[0, 1, 2], [3, 0, 1]], width=3, height=2, greyscale=True, bitdepth=2, transparent=1)
cases['grey4 key 0'] = pypng([[0, 1, 15], [3, 0, 1]], width=3, height=2, greyscale=True, bitdepth=4, transparent=0)
cases['grey8 key'] = pypng([[0, 1, 15], [3, 0, 1]], width=3, height=2, greyscale=True, bitdepth=8, transparent=15)
cases['grey16 key'] = pypng([[1, 2], [5, 6]], width=2, height=2, greyscale=True, bitdepth=16, transparent=5)
cases['rgb8 key'] = pypng([[1, 2, 3, 4, 5, 6], [1, 2, 3, 1, 2, 3]], width=2, height=2, greyscale=False, bitdepth=8, transparent=(1, 2, 3))
cases['rgb16 key'] = pypng([[1, 2, 3, 4, 5, 6], [1, 2, 3, 1, 2, 3]], width=2, height=2, greyscale=False, bitdepth=16, transparent=(1, 2, 3))
cases['rgb16 key interlaced'] = pypng([[1, 2, 3, 4, 5, 6, 7, 8, 9], [1, 2, 3, 1, 2, 3, 4, 5, 6]], width=3, height=2, greyscale=False, bitdepth=16, transparent=(1, 2, 3), interlace=True)
for d in (1, 2, 4, 8):
    pal = [tuple(int(v) for v in rng.integers(0, 256, size=3)) for _ in range(2 ** d if d < 8 else 20)]
    rows = [[int(v) for v in rng.integers(0, len(pal), size=10)] for _ in range(9)]
    alpha = [p + (40 * i % 256,) for i, p in enumerate(pal[:2])] + pal[2:]
    cases[f'palette{d}'] = pypng(rows, width=10, height=9, bitdepth=d, palette=pal)
    cases[f'palette{d} alpha'] = pypng(rows, width=10, height=9, bitdepth=d, palette=alpha)
    cases[f'palette{d} interlaced'] = pypng(rows, width=10, height=9, bitdepth=d, palette=pal, interlace=True)
    cases[f'palette{d} alpha interlaced'] = pypng(rows, width=10, height=9, bitdepth=d, palette=alpha, interlace=True)
for d in (8, 16):
    for alpha in (False, True):
        for il in (False, True):
            w, h = 9, 10
            rows = [[int(v) for v in rng.integers(0, 2 ** d, size=w * (2 if alpha else 1))] for _ in range(h)]
            cases[f'grey-alpha={alpha} {d} interlace={il}'] = pypng(rows, width=w, height=h, greyscale=True, alpha=alpha, bitdepth=d, interlace=il)
            rows = [[int(v) for v in rng.integers(0, 2 ** d, size=w * (4 if alpha else 3))] for _ in range(h)]
            cases[f'rgb-alpha={alpha} {d} interlace={il}'] = pypng(rows, width=w, height=h, greyscale=False, alpha=alpha, bitdepth=d, interlace=il)
# every row filter, 8 and 16 bits
rows8 = [bytes(int(v) for v in rng.integers(0, 256, size=12)) for _ in range(5)]
cases['filters rgba8'] = mk(3, 5, 8, 6, filtered(rows8, 4, [0, 1, 2, 3, 4]))
cases['filters rgb16'] = mk(2, 5, 16, 2, filtered(rows8, 6, [4, 3, 2, 1, 0]))
cases['filters grey2'] = mk(24, 5, 2, 0, filtered([r[:6] for r in rows8], 1, [1, 4, 3, 2, 4]))
# chunks that the spec allows
cases['palette tRNS shorter than the palette'] = mk(3, 1, 8, 3, b'\0\0\1\1', chunk(b'PLTE', bytes([1, 2, 3, 4, 5, 6])) + chunk(b'tRNS', b'\x80'))
cases['palette tRNS empty'] = mk(1, 1, 8, 3, b'\0\0', chunk(b'PLTE', b'\1\2\3') + chunk(b'tRNS', b''))
cases['grey8 key 256 (low byte)'] = mk(2, 1, 8, 0, b'\0\0\1', chunk(b'tRNS', struct.pack('>H', 256)))
cases['rgb8 key 256'] = mk(3, 1, 8, 2, b'\0\0\2\3\0\2\3\1\2\3', chunk(b'tRNS', struct.pack('>HHH', 256, 2, 3)))
cases['rgb16 PLTE'] = mk(1, 1, 16, 2, b'\0' + b'\0\5' * 3, chunk(b'PLTE', b'\1\2\3'))
cases['unknown chunks'] = mk(1, 1, 8, 0, b'\0\5', chunk(b'ABCD', b'xx') + chunk(b'tEXt', b'a\0b'), after=chunk(b'zTXt', b'a\0\0' + zlib.compress(b'b')))
cases['bytes after IEND'] = mk(1, 1, 8, 0, b'\0\5') + b'garbage'
z = zlib.compress(b'\0\5\6\7' * 2)
cases['IDAT split'] = b'\x89PNG\r\n\x1a\n' + ihdr(3, 2, 8, 0) + chunk(b'IDAT', z[:3]) + chunk(b'IDAT', z[3:7]) + chunk(b'IDAT', z[7:]) + chunk(b'IEND', b'')
# refusals
good = mk(2, 2, 8, 0, b'\0\5\6\0\7\x08')
idat_crc = good.index(b'IEND') - 8  # the last byte of the IDAT chunk's CRC
cases['not a PNG'] = b'GIF89a' + good[6:]
cases['empty'] = b''
cases['truncated file'] = good[:-5]
cases['truncated before IEND'] = good[:40]
cases['truncated inside a chunk'] = good[:45]
cases['CRC mismatch in IDAT'] = good[:idat_crc] + bytes([good[idat_crc] ^ 1]) + good[idat_crc + 1:]
cases['CRC mismatch in IHDR'] = good[:32] + bytes([good[32] ^ 1]) + good[33:]
cases['no IHDR first'] = b'\x89PNG\r\n\x1a\n' + chunk(b'tEXt', b'a\0b') + good[8:]
cases['IHDR depth 3'] = mk(1, 1, 3, 0, b'\0\5')
cases['IHDR size 0'] = mk(0, 1, 8, 0, b'\0\5')
cases['IHDR interlace 2'] = mk(1, 1, 8, 0, b'\0\5', interlace=2)
cases['IHDR compression 1'] = b'\x89PNG\r\n\x1a\n' + ihdr(1, 1, 8, 0, comp=1) + chunk(b'IDAT', zlib.compress(b'\0\5')) + chunk(b'IEND', b'')
cases['no IDAT'] = b'\x89PNG\r\n\x1a\n' + ihdr(1, 1, 8, 0) + chunk(b'IEND', b'')
cases['inflates too far'] = mk(2, 1, 8, 0, b'\0\5\6\0\7\x08')
cases['bomb'] = mk(1, 1, 8, 0, bytes(50_000_000))
cases['zlib header'] = mk(2, 2, 8, 0, b'', z=b'\0\0' + zlib.compress(b'\0\5\6\0\7\x08')[2:])
cases['zlib window size'] = mk(2, 2, 8, 0, b'', z=b'\x88\x1c' + zlib.compress(b'\0\5\6\0\7\x08')[2:])
cases['deflate block type'] = mk(2, 2, 8, 0, b'', z=b'\x78\x9c\x07\0\0\0\0\0\0')
cases['zlib truncated'] = mk(2, 2, 8, 0, b'', z=zlib.compress(b'\0\5\6\0\7\x08')[:-6])
cases['bad filter 8'] = mk(2, 1, 8, 0, b'\7\5\6')
cases['bad filter 16'] = mk(1, 1, 16, 0, b'\x09\0\5')
cases['grey8 tRNS truncated'] = mk(2, 1, 8, 0, b'\0\0\1', chunk(b'tRNS', b'\1'))
cases['rgb8 tRNS truncated'] = mk(1, 1, 8, 2, b'\0\0\2\3', chunk(b'tRNS', b'\0\0\0\2\0'))
cases['palette tRNS > 256'] = mk(1, 1, 1, 3, b'\0\x80', chunk(b'PLTE', b'\1\2\3\4\5\6') + chunk(b'tRNS', bytes(range(256)) + b'\7'))
cases['grey16 tRNS length'] = mk(1, 1, 16, 0, b'\0\0\5', chunk(b'tRNS', b'\1'))
cases['rgba16 tRNS'] = mk(1, 1, 16, 6, b'\0' + b'\0\5' * 4, chunk(b'tRNS', b'\0\5'))
cases['rgb16 PLTE length'] = mk(1, 1, 16, 2, b'\0' + b'\0\5' * 3, chunk(b'PLTE', b'\1\2\3\4'))
# refused here, read by Python (see the header of this file)
cases['a second IHDR, larger'] = mk(1, 1, 8, 0, b'\0\5', ihdr(4000, 4000, 8, 0))
cases['palette index past the palette'] = mk(3, 1, 8, 3, b'\0\0\1\2', chunk(b'PLTE', bytes([1, 2, 3, 4, 5, 6])))
cases['palette tRNS past the palette'] = mk(3, 1, 8, 3, b'\0\0\1\1', chunk(b'PLTE', bytes([1, 2, 3, 4, 5, 6])) + chunk(b'tRNS', b'\x80\x10\x20'))
cases['palette none'] = mk(3, 1, 8, 3, b'\0\0\1\2')
cases['palette twice'] = mk(3, 1, 8, 3, b'\0\0\1\2', chunk(b'PLTE', bytes([1, 2, 3, 4, 5, 6])) + chunk(b'PLTE', bytes([9, 9, 9])))
cases['palette after IDAT'] = mk(1, 1, 8, 3, b'\0\0', after=chunk(b'PLTE', b'\1\2\3'))
cases['palette tRNS after IDAT'] = mk(1, 1, 8, 3, b'\0\0', chunk(b'PLTE', b'\1\2\3'), after=chunk(b'tRNS', b'\7'))
cases['palette length not 3k'] = mk(2, 1, 8, 3, b'\0\0\0', chunk(b'PLTE', bytes([1, 2, 3, 4])))
cases['rgb8 key on a 1-pixel image'] = mk(1, 1, 8, 2, b'\0\0\2\3', chunk(b'tRNS', struct.pack('>HHH', 0, 2, 3)))
cases['grey8 key long'] = mk(2, 1, 8, 0, b'\0\0\1', chunk(b'tRNS', b'\0\1\0\0'))
cases['grey8 two keys'] = mk(2, 1, 8, 0, b'\0\5\6', chunk(b'tRNS', b'\0\5') + chunk(b'tRNS', b'\0\6'))
cases['grey-alpha8 tRNS'] = mk(1, 1, 8, 4, b'\0\5\6', chunk(b'tRNS', b'\0\5'))
cases['IDAT split by another chunk'] = b'\x89PNG\r\n\x1a\n' + ihdr(3, 2, 8, 0) + chunk(b'IDAT', z[:3]) + chunk(b'tEXt', b'a\0b') + chunk(b'IDAT', z[3:]) + chunk(b'IEND', b'')
cases['grey8 stream short by a row'] = mk(3, 3, 8, 0, b'\0\5\6\7\1\1\1\1')
cases['grey8 interlaced stream short'] = mk(3, 3, 8, 0, b'\0\1\0\2\0\3\4', interlace=1)
cases['grey16 stream short'] = mk(2, 2, 16, 0, b'\0\0\5\0\6')
out = []
for name, data in cases.items():
    entry = {'name': name, 'png': base64.b64encode(data).decode()}
    try:
        a = decode_png(data)
        entry.update(dtype=str(a.dtype), shape=list(a.shape), values=a.reshape(-1).tolist())
    except Exception as e:
        entry['error'] = str(e)
    out.append(entry)
print(json.dumps(out))
`);

/**
 * @param {string} text
 * @returns {Uint8Array}
 */
function bytesOf(text) {
  return new Uint8Array(Buffer.from(text, 'base64'));
}

// where this decoder refuses what Python reads, or refuses it in other words (fast-png's,
// fflate's), only the start of the message is pinned
const INTERLACED = /^img\.png: PNG is interlaced at [124] bits per sample, which cannot be decoded here; re-save it non-interlaced or at 8 bits per sample$/;
const CANNOT = /^img\.png: cannot decode PNG: /;
const CORRUPT = /^img\.png: PNG image data is corrupt: /;
const SHORT = /^img\.png: PNG image data is short: it inflates to \d+ bytes, its header declares \d+$/;
/** @type {Record<string, RegExp>} */
const REFUSED = {
  'grey1 interlace=True': INTERLACED,
  'grey2 interlace=True': INTERLACED,
  'grey4 interlace=True': INTERLACED,
  'palette1 interlaced': INTERLACED,
  'palette2 interlaced': INTERLACED,
  'palette4 interlaced': INTERLACED,
  'palette1 alpha interlaced': INTERLACED,
  'palette2 alpha interlaced': INTERLACED,
  'palette4 alpha interlaced': INTERLACED,
  'CRC mismatch in IDAT': /^img\.png: cannot decode PNG: CRC mismatch for chunk IDAT\./,
  'CRC mismatch in IHDR': /^img\.png: cannot decode PNG: CRC mismatch for chunk IHDR\./,
  'zlib header': CORRUPT,
  'zlib window size': CORRUPT,
  'deflate block type': CORRUPT,
  'zlib truncated': CORRUPT,
  'bad filter 8': /^img\.png: cannot decode PNG: Unsupported filter: 7$/,
  'bad filter 16': /^img\.png: cannot decode PNG: Unsupported filter: 9$/,
  'grey8 tRNS truncated': CANNOT,
  'rgb8 tRNS truncated': CANNOT,
  'palette tRNS > 256': CANNOT,
  'grey16 tRNS length': CANNOT,
  'rgba16 tRNS': CANNOT,
  'rgb16 PLTE length': CANNOT,
  'a second IHDR, larger': /^img\.png: PNG has more than one IHDR chunk$/,
  'palette index past the palette': /^img\.png: cannot decode PNG: Incorrect index of palette color$/,
  'palette tRNS past the palette': /^img\.png: cannot decode PNG: tRNS chunk contains more alpha values than there are palette colors/,
  'palette none': /^img\.png: cannot decode PNG: a palette image \(colour type 3\) needs a PLTE chunk$/,
  'palette twice': /^img\.png: PNG has more than one PLTE chunk$/,
  'palette after IDAT': /^img\.png: PNG has its PLTE chunk after its image data \(IDAT\)$/,
  'palette tRNS after IDAT': /^img\.png: PNG has its tRNS chunk after its image data \(IDAT\)$/,
  'palette length not 3k': /^img\.png: cannot decode PNG: PLTE field length must be a multiple of 3/,
  'rgb8 key on a 1-pixel image': /^img\.png: cannot decode PNG: tRNS chunk contains more alpha values than there are pixels \(3 vs 1\)$/,
  'grey8 key long': /^img\.png: PNG tRNS chunk holds 4 bytes; colour type 0 needs 2$/,
  'grey8 two keys': /^img\.png: PNG has more than one tRNS chunk$/,
  'grey-alpha8 tRNS': /^img\.png: cannot decode PNG: tRNS chunk is not supported for color type 4$/,
  'IDAT split by another chunk': /^img\.png: PNG image data is split: its IDAT chunks are not consecutive$/,
  'grey8 stream short by a row': SHORT,
  'grey8 interlaced stream short': SHORT,
  'grey16 stream short': SHORT,
};

for (const entry of CASES) {
  test(`decodePng: ${entry.name}`, () => {
    const bytes = bytesOf(entry.png);
    if (entry.name in REFUSED) {
      assert.throws(() => decodePng(bytes, 'img.png'), { message: REFUSED[entry.name] });
      return;
    }
    if ('error' in entry) {
      // the same message as Python's, after the name of what was decoded
      assert.throws(() => decodePng(bytes, 'img.png'), { message: `img.png: ${entry.error}` });
      return;
    }
    const image = decodePng(bytes, 'img.png');
    const shape = image.channels === 1 ? [image.rows, image.cols] : [image.rows, image.cols, image.channels];
    assert.deepEqual(shape, entry.shape);
    assert.equal(image.data instanceof Uint16Array ? 'uint16' : 'uint8', entry.dtype);
    assert.deepEqual(Array.from(image.data), entry.values);
  });
}

test('decodePng: every case the refusal table names exists', () => {
  const names = new Set(CASES.map((/** @type {{name: string}} */ e) => e.name));
  assert.deepEqual(Object.keys(REFUSED).filter((name) => !names.has(name)), []);
});

test('decodePng: the pixel limit is checked before anything is inflated', () => {
  const grey = CASES.find((/** @type {{name: string}} */ e) => e.name === 'encode_png ch1 uint8');
  const bytes = bytesOf(grey.png);
  assert.equal(decodePng(bytes, 'a', { maxPixels: 6 }).rows, 2);
  assert.throws(() => decodePng(bytes, 'a', { maxPixels: 5 }), { message: 'a: image is 3x2 = 6 pixels; the limit is 5' });
  assert.throws(() => decodePng(bytes, 'a', { maxPixels: 0 }), /maxPixels: must be a positive integer/);
  // a second IHDR cannot raise the size past the limit: it is refused before fast-png sees it
  const twice = bytesOf(CASES.find((/** @type {{name: string}} */ e) => e.name === 'a second IHDR, larger').png);
  assert.throws(() => decodePng(twice, 'a', { maxPixels: 1 }), { message: 'a: PNG has more than one IHDR chunk' });
});

test('decodePng: an iCCP profile is never inflated (fast-png would inflate it without a bound)', () => {
  // IHDR, then a 1x1 grey image whose iCCP chunk inflates to 50 MB: not handed to fast-png
  const profile = deflateSync(new Uint8Array(50_000_000));
  const iccp = new Uint8Array([...new TextEncoder().encode('icc'), 0, 0, ...profile]);
  const png = encode({ width: 1, height: 1, data: new Uint8Array([7]), depth: 8, channels: 1 });
  const at = 33; // after the signature and IHDR
  const withIccp = new Uint8Array([...png.subarray(0, at), ...pngChunk('iCCP', iccp), ...png.subarray(at)]);
  const image = decodePng(withIccp, 'icc.png');
  assert.deepEqual([image.rows, image.cols, image.channels, [...image.data]], [1, 1, 1, [7]]);
});

/**
 * @param {string} type
 * @param {Uint8Array} body
 * @returns {Uint8Array} the chunk, length and CRC included
 */
function pngChunk(type, body) {
  const out = new Uint8Array(12 + body.length);
  const view = new DataView(out.buffer);
  view.setUint32(0, body.length);
  out.set(new TextEncoder().encode(type), 4);
  out.set(body, 8);
  view.setUint32(8 + body.length, crc32(out.subarray(4, 8 + body.length)));
  return out;
}
