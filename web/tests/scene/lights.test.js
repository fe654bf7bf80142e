// @ts-check
// defaultDirection, parallelDirection, lightVectors, OVERHEAD (server.scene.lights) and
// fresnelKnots (server.scene.shading), value for value; and hypot as CPython's math.hypot.
import test from 'node:test';
import assert from 'node:assert/strict';
import { defaultDirection, lightVectors, OVERHEAD, parallelDirection } from '../../render/scene/lights.js';
import { fresnelKnots } from '../../render/scene/shading.js';
import { floatRepr, hypot, roundHalfEven } from '../../render/scene/numeric.js';
import { python, pyValue } from '../python.js';

/** @typedef {import('../../render/scene/model.js').DirectionalLight} DirectionalLight */

const ANGLES = [0, 90, -90, 45, 30, 180, 270, 1e3, 12.345, -720.5];
const DIRECTIONS = [[1, 0, 1], [0.3, -0.4, 0.866], [-1, 2, 3], [0, 0, 1], [1e-7, 0, 1], [1e-6, 1e-6, 1], [5e-7, -5e-7, 1], [-0.6, -0.8, 1e-3]];
const POINTS = [[0, 0, 0], [3.5, -2, 0.25], [10, 10, 20], [1, 2, 3]];
const MATERIALS = [
  { fresnel: 'mock3d', refraction_a: 0.25, fresnel_beta: 0.3, fresnel_gamma: 0.6 },
  { fresnel: 'mock3d', refraction_a: -1, fresnel_beta: 0, fresnel_gamma: 1 },
  { fresnel: 'mock3d', refraction_a: 0.7, fresnel_beta: 0.45, fresnel_gamma: 0.45 },
  { fresnel: 'shapemap', refraction_a: 0.25, fresnel_beta: 0.3, fresnel_gamma: 0.6 },
  { fresnel: 'shapemap', refraction_a: 1, fresnel_beta: 0.3, fresnel_gamma: 0.6 },
  { fresnel: 'shapemap', refraction_a: -0.33, fresnel_beta: 0.3, fresnel_gamma: 0.6 },
];
// pairs for hypot: ordinary, tiny, huge and subnormal magnitudes
const PAIRS = Array.from({ length: 400 }, (_, i) => {
  const scale = [1, 1e-3, 1e5, 1e-300, 1e300, 5e-320][i % 6];
  return [Math.sin(i * 1.7) * scale, Math.cos(i * 0.37) * scale * ((i % 7) / 7)];
});

const PY = python(String.raw`
import json, math
from server.scene.lights import OVERHEAD, default_direction, light_vectors, parallel_direction
from server.scene.model import DirectionalLight, Material, PointLight
from server.scene.shading import fresnel_knots
out = {'default': [list(default_direction(a)) for a in ${pyValue(ANGLES)}]}
lights = [DirectionalLight(direction=d) for d in ${pyValue(DIRECTIONS)}]
out['lights'] = [l.model_dump(mode='json') for l in lights]
out['parallel'] = [[list(parallel_direction(l, a)) for a in (90.0, 12.5)] for l in lights]
points = ${pyValue(POINTS)}
sources = [PointLight(position=(1.0, 2.0, 3.0)), PointLight(position=(-5.0, 0.5, 0.0)), lights[1]]
out['sources'] = [l.model_dump(mode='json') for l in sources]
vec = []
for l in sources:
    for x, y, z in points:
        toward, distance = light_vectors(l, x, y, z)
        vec.append({'toward': toward.tolist(), 'distance': None if math.isinf(distance) else float(distance)})
out['vectors'] = vec
out['overhead'] = OVERHEAD.model_dump(mode='json')
out['knots'] = [[k.tolist() for k in fresnel_knots(Material(**m))] for m in ${pyValue(MATERIALS)}]
try:
    fresnel_knots(Material(fresnel='schlick'))
except ValueError as e:
    out['schlick'] = str(e)
out['hypot'] = [math.hypot(a, b) for a, b in ${pyValue(PAIRS)}]
out['round'] = [round(v) for v in (0.5, 1.5, 2.5, -0.5, -1.5, 2.4999, 2.5001, 3.0, -2.5)]
out['repr'] = [repr(v) for v in (0.0, 1.0, 0.5, 1e-07, 1.5e-05, 0.0001, 123.25, 1e16, 1.25e+22, -3.0)]
print(json.dumps(out))
`);

test('defaultDirection: the default ray angle as a unit direction', () => {
  assert.deepEqual(ANGLES.map(defaultDirection), PY.default);
});

test('parallelDirection: −ω_xy/|ω_xy|, the default angle straight overhead', () => {
  PY.lights.forEach((/** @type {DirectionalLight} */ light, /** @type {number} */ i) => {
    assert.deepEqual([parallelDirection(light, 90.0), parallelDirection(light, 12.5)], PY.parallel[i], `light ${i}`);
  });
});

test('lightVectors: toward point and directional lights, (0, 0, 1) at the light', () => {
  let k = 0;
  for (const light of PY.sources) {
    for (const [x, y, z] of POINTS) {
      const { toward, distance } = lightVectors(light, x, y, z);
      const expected = PY.vectors[k++];
      assert.deepEqual(toward, expected.toward);
      assert.equal(distance, expected.distance ?? Infinity);
    }
  }
});

test('OVERHEAD: the directional light straight up, frozen', () => {
  assert.deepEqual({ ...OVERHEAD, direction: [...OVERHEAD.direction], color: [...OVERHEAD.color] }, PY.overhead);
  assert.ok(Object.isFrozen(OVERHEAD) && Object.isFrozen(OVERHEAD.direction));
});

test('fresnelKnots: the mock3d and shapemap presets; schlick has none', () => {
  MATERIALS.forEach((m, i) => {
    const { positions, values } = fresnelKnots(/** @type {any} */ (m));
    assert.deepEqual([positions, values], PY.knots[i], m.fresnel);
  });
  assert.throws(() => fresnelKnots(/** @type {any} */ ({ fresnel: 'schlick' })), { message: PY.schlick });
});

test('numeric: hypot is math.hypot bit for bit; round and repr as Python', () => {
  assert.deepEqual(PAIRS.map(([a, b]) => hypot(a, b)), PY.hypot);
  assert.deepEqual([0.5, 1.5, 2.5, -0.5, -1.5, 2.4999, 2.5001, 3.0, -2.5].map((v) => roundHalfEven(v) + 0), PY.round);
  assert.deepEqual([0.0, 1.0, 0.5, 1e-7, 1.5e-5, 0.0001, 123.25, 1e16, 1.25e22, -3.0].map(floatRepr), PY.repr);
});
