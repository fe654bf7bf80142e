// @ts-check
// readBundle against server.storage.bundle.read_bundle on bundles that Python writes, and
// on damaged ones (every refusal, with Python's message where the two can match); and the
// CRC-32 and text checks it relies on (the SHA-256 of image names is WebCrypto's).
import test from 'node:test';
import assert from 'node:assert/strict';
import { readBundle } from '../../render/scene/bundle.js';
import { crc32 } from '../../render/scene/digest.js';
import { repeatedKeys, utf8ErrorAt } from '../../render/scene/jsontext.js';
import { python, pyValue } from '../python.js';

const TEXTS = ['{"a": 1, "b": {"c": 2, "c": 3}}', '{"a": [{"x": 1}, {"x": 2}], "a": 0, "b": 1, "b": 2}', '{"k\\"ey": 1, "k\\u0022ey": 2}', '[{"a": {}}, {"a": 1}]', '{"a": "{\\"b\\": 1, \\"b\\": 2}"}'];
const BYTES = [[0x61, 0xff], [0xe2, 0x82], [0xe2, 0x28, 0xa1], [0xf0, 0x9f, 0x98, 0x80, 0xc3], [0xed, 0xa0, 0x80], [0xc0, 0xaf], [0x41, 0xf4, 0x90, 0x80, 0x80], [0x7a, 0xc3, 0xa9]];

const PY = python(String.raw`
import base64, io, json, struct, warnings, zipfile, zlib
import numpy as np
from server.scene.model import Background, Canvas, Document, Environment, Layer, Placement, PointLight
from server.storage.bundle import _unique_keys, read_bundle, write_bundle
warnings.simplefilter('ignore')
images = {'shape': np.arange(24, dtype=np.uint8).reshape(2, 3, 4) * 10,
          'depth': (np.arange(6, dtype=np.uint16).reshape(2, 3) * 9000),
          'bg': np.arange(27, dtype=np.uint8).reshape(3, 3, 3) * 9,
          'env': np.arange(48, dtype=np.uint16).reshape(2, 2, 4, 3)[0] * 1000}
doc = Document(id='doc', title='Bündel', canvas=Canvas(width=6, height=4), lights=[PointLight(position=(1.0, 2.0, 3.0))],
               background=Background(image='bg'), environment=Environment(image='env'),
               layers=[Layer(id='a', channels={'shape': 'shape', 'depth': 'depth'}, placement=Placement(rotation_deg=30)),
                       Layer(id='b', channels={'shape': 'shape'})])
buffer = io.BytesIO(); stored = write_bundle(buffer, doc, images); good = buffer.getvalue()
doc_json = json.dumps(stored.model_dump(mode='json'), sort_keys=True, indent=2).encode()
pngs = {}
with zipfile.ZipFile(io.BytesIO(good)) as z:
    for name in z.namelist():
        if name.startswith('images/'):
            pngs[name] = z.read(name)
def bundle(members, stored_doc=False):
    out = io.BytesIO()
    with zipfile.ZipFile(out, 'w') as z:
        for name, data in members:
            z.writestr(zipfile.ZipInfo(name, (1980, 1, 1, 0, 0, 0)), data, zipfile.ZIP_STORED if stored_doc else zipfile.ZIP_DEFLATED)
    return out.getvalue()
with_doc = lambda text, extra=(): bundle([('document.json', text), *pngs.items(), *extra])
def patched(**fields):
    value = stored.model_dump(mode='json')
    for path, v in fields.items():
        target = value
        *head, last = path.split('__')
        for part in head:
            target = target[int(part)] if part.isdigit() else target[part]
        target[last] = v
    return json.dumps(value).encode()
cases = {
    'good': good,
    'extra unreferenced image': with_doc(doc_json, [('images/' + __import__('hashlib').sha256(b'zz').hexdigest() + '.png', b'zz')]),
    'not a zip': b'hello, not a zip',
    'unsafe path': with_doc(doc_json, [('../evil', b'x')]),
    'absolute path': with_doc(doc_json, [('/abs', b'x')]),
    'drive path': with_doc(doc_json, [('C:/x', b'x')]),
    'member twice': with_doc(doc_json, [('document.json', b'{}')]),
    'too many members': with_doc(doc_json, [(f'm{i}', b'') for i in range(4100)]),
    'no document': bundle(list(pngs.items())),
    'document too large': bundle([('document.json', b' ' * (16 * 2 ** 20 + 1))]),
    'not UTF-8': with_doc(b'{"a": "\xff"}'),
    'byte-order mark': with_doc(b'\xef\xbb\xbf{}'),
    'invalid JSON': with_doc(b'{"a": }'),
    'NaN': with_doc(b'{"a": NaN}'),
    'repeated keys': with_doc(b'{"schema_version": 1, "b": {"x": 1, "x": 2}, "b": 3}'),
    'not an object': with_doc(b'[1, 2]'),
    'a string': with_doc(b'"doc"'),
    'no schema_version': with_doc(b'{"id": "x"}'),
    'schema_version 2': with_doc(b'{"schema_version": 2}'),
    'schema_version "1"': with_doc(b'{"schema_version": "1"}'),
    'schema_version true': with_doc(b'{"schema_version": true}'),
    'invalid document': with_doc(patched(layers__0__placement__scale='x')),
    'invalid channel kind': with_doc(patched(layers__1__channels={'shape': stored.layers[1].channels['shape'], 'glow': 'x'})),
    'lacks images': with_doc(patched(layers__1__channels={'shape': 'f' * 64})),
    'misnamed image': with_doc(doc_json, [('images/' + 'a' * 64 + '.png', b'abc')]),
    'undecodable image': bundle([('document.json', patched(layers__1__channels={'shape': __import__('hashlib').sha256(b'not a png').hexdigest()})),
                                 *pngs.items(), ('images/' + __import__('hashlib').sha256(b'not a png').hexdigest() + '.png', b'not a png')]),
}
crc = bytearray(bundle([('document.json', doc_json), *pngs.items()], stored_doc=True))
at = crc.index(b'"title"'); crc[at + 1] = ord('T')
cases['bad CRC'] = bytes(crc)
broken = bytearray(bundle([('document.json', doc_json), *pngs.items()]))
start = broken.index(b'PK\x03\x04') + 30 + len('document.json'); broken[start] = 0xff
cases['corrupt deflate'] = bytes(broken)
size = bytearray(bundle([('document.json', doc_json), *pngs.items()], stored_doc=True))
central = size.index(b'PK\x01\x02'); old = struct.unpack_from('<I', size, central + 24)[0]
struct.pack_into('<I', size, central + 24, old + 1)
cases['declared size'] = bytes(size)
out = []
for name, data in cases.items():
    entry = {'name': name, 'zip': base64.b64encode(data).decode()}
    try:
        d, imgs = read_bundle(data)
        entry['document'] = d.model_dump(mode='json')
        entry['images'] = {k: {'shape': list(v.shape), 'dtype': str(v.dtype), 'values': v.reshape(-1).tolist()} for k, v in imgs.items()}
    except Exception as e:
        entry['error'] = str(e)
    out.append(entry)
def key_error(text):
    try:
        json.loads(text, object_pairs_hook=_unique_keys); return None
    except ValueError as e:
        return str(e)
def utf8_error(raw):
    try:
        bytes(raw).decode('utf-8'); return -1
    except UnicodeDecodeError as e:
        return e.start
blobs = [b'', b'abc', bytes(range(256)) * 300]
print(json.dumps({'cases': out, 'keys': [key_error(t) for t in ${pyValue(TEXTS)}],
                  'utf8': [utf8_error(b) for b in ${pyValue(BYTES)}],
                  'crc': [zlib.crc32(b) for b in blobs]}))
`);

/** @type {Record<string, {name: string, zip: string, error?: string, document?: object, images?: Record<string, {shape: number[], dtype: string, values: number[]}>}>} */
const CASES = Object.fromEntries(PY.cases.map((/** @type {{name: string}} */ c) => [c.name, c]));

/**
 * @param {string} name
 * @returns {Uint8Array}
 */
function zipOf(name) {
  return new Uint8Array(Buffer.from(CASES[name].zip, 'base64'));
}

test('readBundle: a bundle Python wrote reads back to the same document and arrays', async () => {
  for (const name of ['good', 'extra unreferenced image']) {
    const { document, images } = await readBundle(zipOf(name));
    const expected = CASES[name];
    assert.deepEqual(document, expected.document);
    assert.deepEqual([...images.keys()].sort(), Object.keys(expected.images ?? {}).sort());
    for (const [key, want] of Object.entries(expected.images ?? {})) {
      const image = /** @type {import('../../render/scene/validate.js').Image} */ (images.get(key));
      assert.deepEqual(image.channels === 1 ? [image.rows, image.cols] : [image.rows, image.cols, image.channels], want.shape);
      assert.equal(image.data instanceof Uint16Array ? 'uint16' : 'uint8', want.dtype);
      assert.deepEqual(Array.from(image.data), want.values);
    }
  }
});

// where the message comes from a JSON parser or from pydantic, only its start is shared
const PREFIX_ONLY = {
  'byte-order mark': 'document.json is not valid JSON: ',
  'corrupt deflate': "bundle member 'document.json' cannot be read: ",
  'invalid JSON': 'document.json is not valid JSON: ',
  NaN: 'document.json is not valid JSON: ',
  'invalid document': 'document.json is not a valid document: document.layers[0].placement.scale: ',
  'invalid channel kind': 'document.json is not a valid document: document.layers[1].channels.glow: ',
};

test('readBundle: every refusal, with the message Python gives', async () => {
  for (const [name, entry] of Object.entries(CASES)) {
    if (entry.error === undefined) continue;
    const prefix = /** @type {Record<string, string>} */ (PREFIX_ONLY)[name];
    const message = prefix === undefined ? entry.error : new RegExp(`^${prefix.replace(/[.*+?^${}()|[\]\\]/g, '\\$&')}`);
    await assert.rejects(readBundle(zipOf(name)), { message }, name);
  }
  await assert.rejects(readBundle(zipOf('good'), { maxTotalBytes: 100 }), { message: /^bundle inflates to \d+ bytes; the limit is 100 bytes$/ });
  await assert.rejects(readBundle(zipOf('good'), { maxPixels: 5 }), { message: /^image 'images\/[0-9a-f]{64}\.png' cannot be decoded: image is \dx\d = \d pixels; the limit is 5$/ });
  await assert.rejects(readBundle(zipOf('good'), { maxPixels: 0 }), { message: 'maxPixels: must be a positive integer, got 0' });
});

test('digest: CRC-32 as zlib', () => {
  const blobs = [new Uint8Array(0), new TextEncoder().encode('abc'), Uint8Array.from({ length: 256 * 300 }, (_, i) => i % 256)];
  assert.deepEqual(blobs.map(crc32), PY.crc);
});

test('jsontext: repeated keys and UTF-8 errors found where Python finds them', () => {
  assert.deepEqual(TEXTS.map(repeatedKeys), PY.keys);
  assert.deepEqual(BYTES.map((b) => utf8ErrorAt(Uint8Array.from(b))), PY.utf8);
});
