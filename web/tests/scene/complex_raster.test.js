// @ts-check
// rasterize, defaultCorners, faceCorners, facePatch, invert and depthCodes
// (web/render/scene/complex_raster.js) against server.scene.complex_raster, run on the same
// complexes in one Python call: docs/complex.md's one patch (z varying), curved edges with
// given corners (one with a control point on its end), the silhouette's default corners
// round an invisible face, a triangle (a quad with a collapsed edge), explicit interior
// points with z, overlapping faces, and complex_shapes' grid, polygon, toroid and a
// thickened graph; supersample 1, 3 and 5.
//
// Bounds asserted (what the port reaches here is tighter: every float32 of every case is
// equal): where both alphas agree, shape channels within 1e-6 and depth within 1e-4 px (a
// float32 ulp at z ≤ 96 is 7.6e-6; the float64 values agree to ~1e-12, so only a value on
// a float32 rounding boundary could flip); alpha identical but on at most one pixel a case,
// and there by one sample (1/supersample²) (a sample within ~1e-12 px of the 1e-5 px
// on-patch residual could go either way with another libm or BLAS; a real fault in the
// search, such as trying only the samples inside the triangles (not those the patch
// reaches past their sides) or trusting samples 100 times too close to the sides, changes
// 3 to 24 pixels here). Patch values at a (u, v) grid: 1e-12; Newton's (u, v): 1e-9;
// default corners: 1e-15.
import test from 'node:test';
import assert from 'node:assert/strict';
import {
  coons, defaultCorners, depthCodes, edgeField, faceCorners, facePatch, invert, patchField, patchPosition,
  patchThickness, rasterize,
} from '../../render/scene/complex_raster.js';
import { python, pyValue } from '../python.js';

/** @typedef {import('../../render/scene/complex_raster.js').Complex} Complex */

/** docs/complex.md "One patch". @type {Complex} */
const ONE_PATCH = {
  format: 'mock3d-complex', version: 1,
  points: [[8, 8, 0], [56, 8, 0], [56, 56, 12], [8, 56, 0], [24, 8, 0], [40, 8, 0], [56, 24, 4], [56, 40, 8],
    [40, 56, 8], [24, 56, 4], [8, 40, 0], [8, 24, 0]],
  edges: [{ points: [0, 4, 5, 1] }, { points: [1, 6, 7, 2] }, { points: [2, 8, 9, 3] }, { points: [3, 10, 11, 0] }],
  faces: [{ edges: [0, 1, 2, 3], visible: true, corners: [
    { vector: [-0.576, -0.432], thickness: 0.5 }, { vector: [0.576, -0.432], thickness: 0.5 },
    { vector: [0.576, 0.432], thickness: 0.5 }, { vector: [-0.576, 0.432], thickness: 0.5 }] }],
};

/**
 * @param {Complex} complex @param {number} dz
 * @returns {Complex} the complex with every z moved by dz
 */
const raised = (complex, dz) => ({ ...complex, points: complex.points.map(([x, y, z]) => [x, y, z + dz]) });

/** Curved edges, one bulging inward, one with a control point on its end (edge 2), edge 3 run backwards. @type {Complex} */
const CURVED = {
  format: 'mock3d-complex', version: 1,
  points: [[10, 8, 0], [58, 12, 2], [54, 56, 6], [8, 50, 0], [26, -2, 0], [42, 2, 1], [70, 26, 3], [62, 44, 5],
    [22, 40, 2], [4, 22, 0], [2, 36, 0]],
  edges: [{ points: [0, 4, 5, 1] }, { points: [1, 6, 7, 2] }, { points: [2, 2, 8, 3] }, { points: [0, 9, 10, 3] }],
  faces: [{ edges: [0, 1, 2, 3], corners: [
    { vector: [-0.6, -0.5], thickness: 0.2 }, { vector: [0.7, -0.3], thickness: 0.9 },
    { vector: [0.1, 0.8] }, { vector: [-0.8, 0.2], thickness: 0.4 }] }],
};

/** A triangle: edge 3 collapsed at the apex (point 0); default corners. @type {Complex} */
const TRIANGLE = {
  format: 'mock3d-complex', version: 1,
  points: [[40, 6, 0], [72, 58, 0], [8, 54, 3], [64, 20, 0], [76, 40, 0], [52, 66, 2], [24, 62, 3], [19, 37, 2], [29, 21, 1]],
  edges: [{ points: [0, 3, 4, 1] }, { points: [1, 5, 6, 2] }, { points: [2, 7, 8, 0] }, { points: [0, 0, 0, 0] }],
  faces: [{ edges: [0, 1, 2, 3] }],
};

/** Straight edges with the four inner control points given, moved in x, y and z. @type {Complex} */
const INTERIOR = {
  format: 'mock3d-complex', version: 1,
  points: [...ONE_PATCH.points.map(([x, y]) => [x, y, 2]), [26, 22, 10], [44, 28, 14], [20, 40, 8], [38, 44, 20]],
  edges: ONE_PATCH.edges,
  faces: [{ edges: [0, 1, 2, 3], interior: [12, 13, 14, 15], corners: ONE_PATCH.faces[0].corners }],
};

/** Two squares that overlap: the later one covers the earlier; default corners. @type {Complex} */
const OVERLAP = {
  format: 'mock3d-complex', version: 1,
  points: [[6, 6, 0], [46, 6, 0], [46, 46, 0], [6, 46, 0], [26, 30, 5], [66, 30, 5], [66, 66, 5], [26, 66, 5]],
  edges: [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]].map(([a, b]) => ({ points: [a, a, b, b] })),
  faces: [{ edges: [0, 1, 2, 3] }, { edges: [4, 5, 6, 7], corners: [
    { vector: [0.3, 0.3], thickness: 0.7 }, { vector: [0.3, -0.3], thickness: 0.7 },
    { vector: [-0.3, -0.3], thickness: 0.7 }, { vector: [-0.3, 0.3], thickness: 0.7 }] }],
};

/** @type {[name: string, python: string, width: number, height: number, supersample: number][]} */
const CASES = [
  ['one patch', `from_json(${pyValue(ONE_PATCH)})`, 64, 64, 5],
  ['one patch, s = 1', `from_json(${pyValue(ONE_PATCH)})`, 64, 64, 1],
  ['one patch below z = 0', `from_json(${pyValue(raised(ONE_PATCH, -5))})`, 64, 64, 3],
  ['curved, given corners', `from_json(${pyValue(CURVED)})`, 72, 64, 3],
  ['triangle', `from_json(${pyValue(TRIANGLE)})`, 80, 70, 5],
  ['interior points, z', `from_json(${pyValue(INTERIOR)})`, 64, 64, 3],
  ['overlap', `from_json(${pyValue(OVERLAP)})`, 72, 72, 3],
  ['grid, an invisible face', 'invisible(grid(6, 6, 66, 44, 3, 2), 4)', 80, 56, 5],
  ['grid, s = 1', 'grid(4, 4, 40, 40, 2, 2)', 48, 48, 1],
  ['polygon', 'polygon(40, 40, 32, 7)', 80, 80, 3],
  ['toroid', 'toroid(48, 48, 44, 20, 8)', 96, 96, 3],
  ['toroid, s = 1', 'toroid(48, 48, 44, 20, 8)', 96, 96, 1],
  ['thickened graph', 'thicken([[12, 12], [40, 44], [76, 20], [36, 84]], [[0, 1], [1, 2], [1, 3]], 14)', 88, 88, 3],
];
const UV = [0, 0.1, 0.25, 0.5, 0.9, 1];

const PY = python(String.raw`
import base64, json
import numpy as np
from server.scene.complex import Complex, Edge, Face, face_corners, from_json, to_json
from server.scene.complex_raster import default_corners, depth_png, face_patch, rasterize
from server.scene.complex_shapes import grid, polygon, thicken, toroid

def invisible(c, f):
    data = json.loads(to_json(c))
    data['faces'][f]['visible'] = False
    return from_json(data)

def b64(a):
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode()

def error(call):
    try:
        call()
    except ValueError as e:
        return str(e)

uv = np.array(${JSON.stringify(UV)})
uu, vv = (a.ravel() for a in np.meshgrid(uv, uv, indexing='ij'))
out = {}
for name, make, width, height, s in ${pyValue(CASES)}:
    c = eval(make)
    shape, depth = rasterize(c, width, height, supersample=s)
    case = {'complex': json.loads(to_json(c)), 'shape': b64(shape), 'depth': b64(depth),
            'corners': [[list(k.vector) + [k.thickness] for k in f] for f in default_corners(c)],
            'face_corners': [face_corners(c, f) for f in range(len(c.faces))], 'patches': []}
    try:
        codes, offset = depth_png(depth, shape[..., 3])
        case['codes'], case['offset'] = b64(codes), offset
    except ValueError as e:
        case['codes'], case['offset'] = None, str(e)
    for f in range(len(c.faces)):
        p = face_patch(c, f)
        xy = p.position(uu, vv)[:, :2]
        points = np.concatenate([xy + 0.3, xy - [2.0, 0.5]])
        u, v, on = p.invert(points, np.full(len(points), 0.5), np.full(len(points), 0.5))
        case['patches'].append({'field': p.field(uu, vv).tolist(), 'thickness': p.thickness(uu, vv).tolist(),
            'position': p.position(uu, vv).tolist(), 'points': points.tolist(),
            'invert': [u.tolist(), v.tolist(), on.tolist()]})
    out[name] = case
tall = from_json(${pyValue({ ...ONE_PATCH, points: ONE_PATCH.points.map(([x, y, z], i) => [x, y, i === 2 ? 500 : z]) })})
shape, depth = rasterize(tall, 64, 64, supersample=1)
bad = Complex.model_construct(points=[(0.0, 0.0, 0.0)] * 4,
    edges=[Edge(points=p) for p in ((0, 0, 1, 1), (1, 1, 2, 2), (3, 3, 2, 2), (3, 3, 0, 0), (3, 3, 1, 1))],
    faces=[Face(edges=(0, 1, 3, 2)), Face(edges=(0, 2, 1, 3)), Face(edges=(0, 1, 2, 1)), Face(edges=(0, 1, 2, 4))])
out['errors'] = {
    'depth range': error(lambda: depth_png(depth, shape[..., 3])),
    'width': error(lambda: rasterize(tall, 0, 8)), 'height': error(lambda: rasterize(tall, 8, 16385)),
    'supersample': error(lambda: rasterize(tall, 8, 8, supersample=2)),
    'faces': [error(lambda f=f: face_corners(bad, f)) for f in range(4)],
    'bad': json.loads(bad.model_dump_json()),
}
print(json.dumps(out))
`);

/** @param {string} text base64 @returns {Float32Array} */
function float32(text) {
  const bytes = Buffer.from(text, 'base64');
  return new Float32Array(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.length));
}

/** @param {number[]} actual @param {number[]} expected @param {number} tol @param {string} what */
function close(actual, expected, tol, what) {
  assert.equal(actual.length, expected.length, `${what}: length`);
  actual.forEach((a, i) => assert.ok(Math.abs(a - expected[i]) <= tol, `${what}[${i}]: ${a} vs ${expected[i]}`));
}

for (const [name, , width, height, s] of CASES) {
  test(`rasterize: ${name} (${width}×${height}, supersample ${s}) as the server rasterises it`, () => {
    const py = PY[name];
    const js = rasterize(py.complex, width, height, { supersample: s });
    const [shape, depth] = [float32(py.shape), float32(py.depth)];
    assert.equal(js.shape.length, shape.length);
    let [same, covered, channel, z] = [0, 0, 0, 0];
    for (let p = 0; p < width * height; p++) {
      const [a, b] = [js.shape[4 * p + 3], shape[4 * p + 3]];
      covered += b > 0 ? 1 : 0;
      if (a !== b) {
        assert.ok(Math.abs(a - b) <= 1 / (s * s) + 1e-7, `alpha at pixel ${p}: ${a} vs ${b}`);
        continue;
      }
      same += 1;
      for (let c = 0; c < 3; c++) channel = Math.max(channel, Math.abs(js.shape[4 * p + c] - shape[4 * p + c]));
      z = Math.max(z, Math.abs(js.depth[p] - depth[p]));
    }
    assert.ok(covered > 0.05 * width * height, `the case covers ${covered} pixels`);
    assert.ok(same >= width * height - 1, `alpha identical on ${same} of ${width * height} pixels`);
    assert.ok(channel <= 1e-6, `shape channels within ${channel}`);
    assert.ok(z <= 1e-4, `depth within ${z} px`);
  });
}

test('defaultCorners and faceCorners: as default_corners and face_corners, every case', () => {
  for (const [name] of CASES) {
    const { complex, corners, face_corners: faces } = PY[name];
    defaultCorners(complex).forEach((face, f) => {
      close(face.flatMap((c) => [...c.vector, c.thickness]), corners[f].flat(), 1e-15, `${name} face ${f}`);
    });
    faces.forEach((/** @type {any} */ expected, /** @type {number} */ f) => {
      const { corners: vertices, reversed } = faceCorners(complex, f);
      assert.deepEqual([vertices, reversed], expected, `${name} face ${f}`);
    });
  }
});

test('facePatch: field, thickness and position as FacePatch at a (u, v) grid, every face', () => {
  for (const [name] of CASES) {
    const { complex, patches } = PY[name];
    patches.forEach((/** @type {any} */ expected, /** @type {number} */ f) => {
      const patch = facePatch(complex, f);
      const grid = UV.flatMap((u) => UV.map((v) => [u, v]));
      close(grid.flatMap(([u, v]) => patchField(patch, u, v)), expected.field.flat(), 1e-12, `${name} ${f} field`);
      close(grid.map(([u, v]) => patchThickness(patch, u, v)), expected.thickness, 1e-12, `${name} ${f} thickness`);
      close(grid.flatMap(([u, v]) => patchPosition(patch, u, v)), expected.position.flat(), 1e-12, `${name} ${f} position`);
    });
  }
});

test('invert: Newton from (½, ½) ends where FacePatch.invert does, on and off the patch', () => {
  for (const [name] of CASES) {
    const { complex, patches } = PY[name];
    patches.forEach((/** @type {any} */ expected, /** @type {number} */ f) => {
      const patch = facePatch(complex, f);
      expected.points.forEach((/** @type {number[]} */ [x, y], /** @type {number} */ i) => {
        const { u, v, on } = invert(patch, x, y, 0.5, 0.5);
        assert.equal(on, expected.invert[2][i], `${name} face ${f} point ${i} on`);
        close([u, v], [expected.invert[0][i], expected.invert[1][i]], 1e-9, `${name} face ${f} point ${i}`);
      });
    });
  }
});

test('depthCodes: the codes and offset of depth_png (an offset below z = 0); its range error', () => {
  for (const [name, , width, height, s] of CASES) {
    const { complex, codes, offset } = PY[name];
    const raster = rasterize(complex, width, height, { supersample: s });
    if (codes === null) {
      assert.throws(() => depthCodes(raster), { message: offset }, name);
      continue;
    }
    const got = depthCodes(raster);
    const bytes = Buffer.from(codes, 'base64');
    assert.deepEqual(Array.from(got.codes), Array.from(new Uint16Array(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.length))), name);
    assert.equal(got.offset, offset, name);
  }
  assert.notEqual(PY['one patch below z = 0'].offset, 0);
  const tall = { ...ONE_PATCH, points: ONE_PATCH.points.map(([x, y, z], i) => [x, y, i === 2 ? 500 : z]) };
  assert.throws(() => depthCodes(rasterize(tall, 64, 64, { supersample: 1 })), { message: PY.errors['depth range'] });
});

test('rasterize: a bad size or supersample is refused with the server\'s message', () => {
  assert.throws(() => rasterize(ONE_PATCH, 0, 8), { message: PY.errors.width });
  assert.throws(() => rasterize(ONE_PATCH, 8, 16385), { message: PY.errors.height });
  assert.throws(() => rasterize(ONE_PATCH, 8, 8, { supersample: 2 }), { message: PY.errors.supersample });
});

test('faceCorners: edges that do not close are refused with face_corners\' message', () => {
  PY.errors.faces.forEach((/** @type {string} */ message, /** @type {number} */ f) => {
    assert.throws(() => faceCorners(PY.errors.bad, f), { message }, `face ${f}`);
  });
});

test('rasterize: what it cannot read is refused, naming the face', () => {
  const missing = { ...ONE_PATCH, faces: [{ edges: [0, 1, 2, 9] }] };
  assert.throws(() => rasterize(missing, 8, 8), { message: 'faces[0].edges[3]: edge 9 does not exist or is not four points' });
  const three = { ...ONE_PATCH, faces: [ONE_PATCH.faces[0], { edges: [0, 1, 2] }] };
  assert.throws(() => rasterize(three, 8, 8), { message: 'faces[1]: expected four edges' });
  const nan = { ...ONE_PATCH, points: ONE_PATCH.points.map((p, i) => (i === 5 ? [p[0], NaN, 0] : p)) };
  assert.throws(() => rasterize(nan, 8, 8), { message: 'faces[0]: point 5 is not three finite numbers' });
});

test('coons: the four boundary functions on the sides (v = 0, 1 exactly), bilinear data exactly', () => {
  // boundary functions that meet at the corners, far from linear
  const bottom = (/** @type {number} */ u) => [u * u, Math.sin(3 * u)];
  const top = (/** @type {number} */ u) => [1 + u * u * u, Math.sin(3 * u) + 2 * u];
  const left = (/** @type {number} */ v) => [Math.sin(Math.PI * v / 2), v * v - v];
  const right = (/** @type {number} */ v) => [1 + v * Math.exp(v - 1), Math.sin(3) + v * v * 2];
  for (const t of [0, 0.1, 1 / 3, 0.5, 0.7, 0.95, 1]) {
    assert.deepEqual(coons(bottom, top, left, right, t, 0), bottom(t));
    assert.deepEqual(coons(bottom, top, left, right, t, 1), top(t));
    // on u = 0 and u = 1 the corner terms cancel only to rounding
    close(coons(bottom, top, left, right, 0, t), left(t), 4 * Number.EPSILON * 4, `left ${t}`);
    close(coons(bottom, top, left, right, 1, t), right(t), 4 * Number.EPSILON * 4, `right ${t}`);
  }
  const [p00, p10, p01, p11] = [[1, -2], [5, 3], [-4, 7], [2, 0.5]];
  /** @param {number[]} a @param {number[]} b @returns {(t: number) => number[]} */
  const line = (a, b) => (t) => a.map((x, c) => (1 - t) * x + t * b[c]);
  for (const [u, v] of [[0.25, 0.75], [0.5, 0.125], [0.375, 1], [0.8, 0.3], [0.123, 0.987]]) {
    const bilinear = p00.map((_, c) => (1 - u) * (1 - v) * p00[c] + u * (1 - v) * p10[c] + (1 - u) * v * p01[c] + u * v * p11[c]);
    const got = coons(line(p00, p10), line(p01, p11), line(p00, p01), line(p10, p11), u, v);
    if ([u, v].every((t) => Number.isInteger(t * 8))) assert.deepEqual(got, bilinear, `dyadic ${u}, ${v}`);
    else close(got, bilinear, 1e-14, `${u}, ${v}`);
  }
});

test('edgeField: two faces that run a curved edge opposite ways give it one vector function', () => {
  // a second face on CURVED's edge 1 (run from point 2 to point 1 there); default corners,
  // which are per vertex
  const points = [...CURVED.points, [92, 8, 0], [88, 62, 0]];
  const edges = [...CURVED.edges, { points: [1, 1, 11, 11] }, { points: [11, 11, 12, 12] }, { points: [12, 12, 2, 2] }];
  const faces = [{ edges: CURVED.faces[0].edges }, { edges: [1, 4, 5, 6] }];
  const complex = { ...CURVED, points, edges, faces };
  assert.deepEqual(faceCorners(complex, 1), { corners: [2, 1, 11, 12], reversed: [true, false, false, false] });
  const [a, b] = [edgeField(facePatch(complex, 0), 1), edgeField(facePatch(complex, 1), 0)];
  for (const t of [0, 0.05, 0.3, 0.5, 0.8, 1]) close(a(t), b(1 - t), 1e-12, `at ${t}`);
});

test('edgeField: a straight edge interpolates its corner vectors linearly, either way it is run', () => {
  const patch = facePatch(ONE_PATCH, 0);
  const vectors = ONE_PATCH.faces[0].corners?.map((c) => c.vector) ?? [];
  for (let k = 0; k < 4; k++) {
    const along = edgeField(patch, k);
    for (const t of [0, 0.2, 0.5, 0.9, 1]) {
      const expected = [0, 1].map((c) => (1 - t) * vectors[k][c] + t * vectors[(k + 1) % 4][c]);
      close(along(t), expected, 1e-15, `edge ${k} at ${t}`);
    }
  }
  // edge 3 is listed from point 3 to point 0 and run backwards by the face: as its own
  // reverse, with the corners swapped, the function is the same curve
  const flipped = { ...ONE_PATCH, edges: ONE_PATCH.edges.map((e, k) => (k === 3 ? { points: [...e.points].reverse() } : e)) };
  const other = facePatch(flipped, 0, patch.corners);
  for (const t of [0.1, 0.6]) close(edgeField(other, 3)(t), edgeField(patch, 3)(t), 0, `reversed edge at ${t}`);
});
