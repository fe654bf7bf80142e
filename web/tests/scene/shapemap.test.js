// @ts-check
// decodeShapeMap and shadingNormals against server.scene.shapemap, value for value (signed
// zeros included): 8- and 16-bit codes around the dead zone, floats, every convention and
// blue mode, RGB without alpha; and every refusal with Python's message.
import test from 'node:test';
import assert from 'node:assert/strict';
import { decodeShapeMap, shadingNormals, BLUE_MODES, CONVENTIONS } from '../../render/scene/shapemap.js';
import { python } from '../python.js';

/** @typedef {import('../../render/scene/validate.js').Image} Image */

// asymmetric 2×3 images: the codes at both ends and on both sides of the middle
const U8 = [0, 127, 128, 255, 126, 129, 1, 254, 64, 191, 200, 7, 33, 128, 127, 0, 255, 255, 90, 10, 127, 128, 255, 0];
const U16 = [0, 32767, 32768, 65535, 32766, 32769, 1, 65534, 1000, 40000, 65535, 7, 12345, 32768, 32767, 0, 65535, 2, 9000, 10, 32767, 32768, 65535, 0];
const F64 = U8.map((v) => v / 255);
const F32 = Array.from(new Float32Array(U8.map((v) => v / 256)));

/** @type {Record<string, Image>} */
const IMAGES = {
  u8: { rows: 2, cols: 3, channels: 4, data: Uint8Array.from(U8) },
  u16: { rows: 2, cols: 3, channels: 4, data: Uint16Array.from(U16) },
  f64: { rows: 2, cols: 3, channels: 4, data: Float64Array.from(F64) },
  f32: { rows: 2, cols: 3, channels: 4, data: Float32Array.from(F32) },
  rgb8: { rows: 3, cols: 2, channels: 3, data: Uint8Array.from(U8.slice(0, 18)) },
};

const PY = python(String.raw`
import json
import numpy as np
from server.scene.shapemap import decode_shape_map, shading_normals
U8 = ${JSON.stringify(U8)}; U16 = ${JSON.stringify(U16)}; F32 = ${JSON.stringify(F32)}
images = {
    'u8': np.array(U8, np.uint8).reshape(2, 3, 4),
    'u16': np.array(U16, np.uint16).reshape(2, 3, 4),
    'f64': np.array(U8, np.float64).reshape(2, 3, 4) / 255.0,
    'f32': np.array(F32, np.float32).reshape(2, 3, 4),
    'rgb8': np.array(U8[:18], np.uint8).reshape(3, 2, 3),
}
decoded = {}
for name, image in images.items():
    for convention in ('normal_gl', 'normal_dx', 'painted_lit_left'):
        for blue in ('thickness', 'nz_signed', 'nz_unsigned'):
            s = decode_shape_map(image, convention, blue)
            decoded[f'{name} {convention} {blue}'] = {
                'field': s.field.reshape(-1).tolist(), 'alpha': s.alpha.reshape(-1).tolist(),
                'thickness': s.thickness.reshape(-1).tolist()}
field = decode_shape_map(images['u8']).field.reshape(-1, 2)
big = field * 3.0
normals = {str(s): shading_normals(f, s).reshape(-1).tolist() for s in (1.0, 0.5) for f in [field]}
normals['big'] = shading_normals(big, 1.0).reshape(-1).tolist()
errors = {}
bad = {
    'convention': lambda: decode_shape_map(images['u8'], 'normal_xx'),
    'blue': lambda: decode_shape_map(images['u8'], 'normal_gl', 'depth'),
    'grey': lambda: decode_shape_map(np.zeros((2, 3), np.uint8)),
    'two channels': lambda: decode_shape_map(np.zeros((2, 3, 2), np.uint8)),
    'nan': lambda: decode_shape_map(np.full((2, 3, 4), np.nan)),
    'range': lambda: decode_shape_map(np.full((2, 3, 4), 1.5)),
    'empty': lambda: decode_shape_map(np.zeros((0, 3, 4), np.uint8)),
    'dtype': lambda: decode_shape_map(np.zeros((2, 3, 4), np.int16)),
    's': lambda: shading_normals(field, 0.0),
}
for name, call in bad.items():
    try:
        call(); errors[name] = None
    except ValueError as e:
        errors[name] = str(e)
print(json.dumps({'decoded': decoded, 'normals': normals, 'errors': errors}))
`);

test('decodeShapeMap: every image, convention and blue mode, value for value', () => {
  for (const [name, image] of Object.entries(IMAGES)) {
    for (const convention of CONVENTIONS) {
      for (const blue of BLUE_MODES) {
        const expected = PY.decoded[`${name} ${convention} ${blue}`];
        const shape = decodeShapeMap(image, convention, blue);
        assert.equal(shape.rows, image.rows);
        assert.equal(shape.cols, image.cols);
        assert.deepEqual(Array.from(shape.field), expected.field, `${name} ${convention} ${blue} field`);
        assert.deepEqual(Array.from(shape.alpha), expected.alpha, `${name} alpha`);
        assert.deepEqual(Array.from(shape.thickness), expected.thickness, `${name} ${blue} thickness`);
      }
    }
  }
});

test('decodeShapeMap: the dead zone decodes to exactly 0, without alpha the domain is full', () => {
  const shape = decodeShapeMap(IMAGES.u8);
  // pixel 0: r = 0, g = 127 (dead zone); scene y = −N1 is −0
  assert.equal(shape.field[0], -1);
  assert.ok(Object.is(shape.field[1], -0));
  const wide = decodeShapeMap(IMAGES.u16);
  assert.ok(Object.is(wide.field[1], -0));
  assert.deepEqual(Array.from(decodeShapeMap(IMAGES.rgb8).alpha), [1, 1, 1, 1, 1, 1]);
});

test('shadingNormals: as shading_normals, including the clamp for |sN| > 1', () => {
  const field = decodeShapeMap(IMAGES.u8).field;
  assert.deepEqual(Array.from(shadingNormals(field, 1.0)), PY.normals['1.0']);
  assert.deepEqual(Array.from(shadingNormals(field, 0.5)), PY.normals['0.5']);
  assert.deepEqual(Array.from(shadingNormals(field.map((v) => v * 3.0))), PY.normals.big);
  assert.throws(() => shadingNormals(field, 0.0), { message: PY.errors.s });
});

test('decodeShapeMap: refusals name the argument, with Python messages', () => {
  const u8 = IMAGES.u8;
  /** @type {[string, () => unknown][]} */
  const cases = [
    ['convention', () => decodeShapeMap(u8, /** @type {any} */ ('normal_xx'))],
    ['blue', () => decodeShapeMap(u8, 'normal_gl', /** @type {any} */ ('depth'))],
    ['grey', () => decodeShapeMap({ rows: 2, cols: 3, channels: 1, data: new Uint8Array(6) })],
    ['two channels', () => decodeShapeMap({ rows: 2, cols: 3, channels: 2, data: new Uint8Array(12) })],
    ['nan', () => decodeShapeMap({ rows: 2, cols: 3, channels: 4, data: new Float64Array(24).fill(NaN) })],
    ['range', () => decodeShapeMap({ rows: 2, cols: 3, channels: 4, data: new Float64Array(24).fill(1.5) })],
    ['empty', () => decodeShapeMap({ rows: 0, cols: 3, channels: 4, data: new Uint8Array(0) })],
  ];
  for (const [name, call] of cases) assert.throws(call, { message: PY.errors[name] }, name);
  // numpy's int16 has no typed-array twin here: the message names the array type instead
  assert.throws(() => decodeShapeMap(/** @type {any} */ ({ rows: 2, cols: 3, channels: 4, data: new Int16Array(24) })),
    { message: 'rgba: dtype Int16Array not supported (Uint8Array, Uint16Array, Float32Array, Float64Array)' });
  assert.match(PY.errors.dtype, /^rgba: dtype int16 not supported/);
  assert.throws(() => decodeShapeMap({ rows: 2, cols: 3, channels: 4, data: new Uint8Array(23) }),
    { message: 'rgba: data holds 23 values; shape (2, 3, 4) needs 24' });
  assert.throws(() => decodeShapeMap(/** @type {any} */ (null)), { message: /^rgba: expected an image/ });
  assert.throws(() => decodeShapeMap({ rows: 2.5, cols: 3, channels: 4, data: new Uint8Array(24) }),
    { message: 'rgba: rows must be a non-negative integer, got 2.5' });
  assert.throws(() => decodeShapeMap({ rows: 2, cols: 3, channels: 0, data: new Uint8Array(0) }),
    { message: 'rgba: expected at least one channel, got shape (2, 3, 0)' });
});
