// @ts-check
// polarLayout, parallelLayout (server.scene.scan) and rayFamily (server.scene.shadow_scan)
// against Python for feet on, beside and far from rotated, flipped and scaled layers and
// canvases, directional lights (near overhead too), oversample and angular variants.
// Counts agree exactly; angles and distances to 1e-12 relative (numpy sums 2-vectors in
// BLAS, and the two sides' libm sin/cos/atan2 may differ in the last bit).
import test from 'node:test';
import assert from 'node:assert/strict';
import { layerGeometry } from '../../render/scene/geometry.js';
import { parallelDirection } from '../../render/scene/lights.js';
import { DEPTH_SPREAD_PX, parallelLayout, polarLayout, START_SPREAD_PX } from '../../render/scene/scan.js';
import { rayFamily } from '../../render/scene/shadow_scan.js';
import { python, pyValue } from '../python.js';

const PLACEMENTS = [
  { x: 0, y: 0, scale: 1, rotation_deg: 0, flip_x: false, flip_y: false },
  { x: 12.5, y: -3, scale: 2.5, rotation_deg: 30, flip_x: true, flip_y: false },
  { x: -4, y: 6, scale: 0.75, rotation_deg: -100, flip_x: false, flip_y: true },
];
const SHAPES = [[12, 20], [9, 5]];
const FEET = [[5, 6], [10, 4.5], [-1, -1], [21, 13], [-30, 5], [200, -150], [10, 40], [0, 0], [1e4, 3]];
const DIRS = [[1, 0, 1], [0.3, -0.4, 0.866], [-1, 2, 0.5], [0, 0, 1], [1e-7, 0, 1], [-0.6, -0.8, 1e-3]];
const QUALITY = [[2, 1], [1, 1], [2, 2], [0.5, 0.25]];
const CANVASES = [[64, 48], [7, 13]];

const PY = python(String.raw`
import json, math
import numpy as np
from server.scene.geometry import layer_geometry
from server.scene.lights import parallel_direction
from server.scene.model import DirectionalLight, Layer, Placement, PointLight
from server.scene.scan import DEPTH_SPREAD_PX, START_SPREAD_PX, parallel_layout, polar_layout
from server.scene.shadow_scan import ray_family
from dataclasses import asdict
out = {'polar': [], 'parallel': [], 'family': [], 'constants': [START_SPREAD_PX, DEPTH_SPREAD_PX]}
lights = [DirectionalLight(direction=d) for d in ${pyValue(DIRS)}]
out['lights'] = [l.model_dump(mode='json') for l in lights]
for p in ${pyValue(PLACEMENTS)}:
    for rows, cols in ${pyValue(SHAPES)}:
        g = layer_geometry(Layer(id='a', channels={'shape': 'k'}, placement=Placement(**p)), {'k': np.zeros((rows, cols, 4), np.uint8)})
        for oversample, angular in ${pyValue(QUALITY)}:
            for foot in ${pyValue(FEET)}:
                out['polar'].append(asdict(polar_layout(g, np.array(foot, dtype=np.float64), oversample, angular)))
            for light in lights:
                d = np.array(parallel_direction(light, 90.0))
                lay = parallel_layout(g, d, oversample)
                out['parallel'].append({**asdict(lay), 'normal': list(lay.normal)})
fields = ('kind', 'h', 'samples', 's0', 'u0', 'v0', 'tan', 'z', 'dtheta', 'theta0', 'wrap')
for width, height in ${pyValue(CANVASES)}:
    for oversample, angular in ${pyValue(QUALITY)}:
        sources = [PointLight(position=(f[0], f[1], 30.0)) for f in ${pyValue(FEET)}] + lights
        for light in sources:
            try:
                f = ray_family(light, width, height, oversample, angular)
            except ZeroDivisionError as e:
                out['family'].append({'light': light.model_dump(mode='json'), 'error': str(e)})
                continue
            entry = {k: getattr(f, k) for k in fields}
            entry.update(rays=int(f.origins.shape[0]), normal=f.normal.tolist(), d=f.d.tolist(), foot=f.foot.tolist(),
                         z=None if math.isinf(f.z) else f.z, light=light.model_dump(mode='json'))
            out['family'].append(entry)
print(json.dumps(out))
`);

/**
 * Two numbers, or two records of numbers, equal to 1e-12 relative; integers and flags exact.
 *
 * @param {Record<string, unknown>} actual
 * @param {Record<string, unknown>} expected
 * @param {string} what
 */
function sameLayout(actual, expected, what) {
  assert.deepEqual(Object.keys(actual).sort(), Object.keys(expected).sort(), what);
  for (const [key, e] of Object.entries(expected)) {
    const a = actual[key];
    if (typeof e === 'number' && !Number.isInteger(e)) {
      assert.ok(typeof a === 'number' && Math.abs(a - e) <= 1e-12 * Math.max(1, Math.abs(e)), `${what}.${key}: ${a} vs ${e}`);
    } else if (Array.isArray(e)) {
      e.forEach((v, i) => assert.ok(Math.abs(/** @type {number[]} */ (a)[i] - v) <= 1e-12 * Math.max(1, Math.abs(v)), `${what}.${key}`));
    } else {
      assert.deepEqual(a, e, `${what}.${key}`);
    }
  }
}

test('polarLayout and parallelLayout: every layer, foot, direction and quality', () => {
  assert.deepEqual([START_SPREAD_PX, DEPTH_SPREAD_PX], PY.constants);
  let [p, q] = [0, 0];
  for (const placement of PLACEMENTS) {
    for (const [rows, cols] of SHAPES) {
      const layer = /** @type {any} */ ({ id: 'a', placement, z: 0, tilt: [0, 0], channels: { shape: 'k' }, shape_import: { convention: 'normal_gl', blue: 'thickness' } });
      const g = layerGeometry(layer, new Map([['k', { rows, cols, channels: 4, data: new Uint8Array(rows * cols * 4) }]]));
      for (const [oversample, angular] of QUALITY) {
        for (const foot of FEET) {
          sameLayout(/** @type {any} */ (polarLayout(g, /** @type {[number, number]} */ (foot), oversample, angular)), PY.polar[p++], `polar ${foot}`);
        }
        for (const light of PY.lights) {
          const d = parallelDirection(light, 90.0);
          sameLayout(/** @type {any} */ (parallelLayout(g, d, oversample)), PY.parallel[q++], `parallel ${light.direction}`);
        }
      }
    }
  }
  // feet on the layer get every angle, feet beside it a sector
  assert.ok(PY.polar.some((/** @type {{full: boolean}} */ l) => l.full) && PY.polar.some((/** @type {{full: boolean}} */ l) => !l.full));
});

test('rayFamily: point lights on and off the canvas, directional lights', () => {
  let k = 0;
  for (const [width, height] of CANVASES) {
    for (const [oversample, angular] of QUALITY) {
      for (let i = 0; i < FEET.length + PY.lights.length; i++) {
        const { light, error, ...expected } = PY.family[k++];
        if (error !== undefined) {
          // Python divides by |ω_xy| = 0 (ZeroDivisionError); here a named Error
          assert.throws(() => rayFamily(light, width, height, oversample, angular), { message: /^light: straight overhead/ });
          continue;
        }
        const family = rayFamily(light, width, height, oversample, angular);
        sameLayout(/** @type {any} */ ({ ...family, z: Number.isFinite(family.z) ? family.z : null }), expected, `family ${JSON.stringify(light)}`);
      }
    }
  }
  assert.ok(PY.family.some((/** @type {{wrap?: boolean, kind?: string}} */ f) => f.kind === 'polar' && !f.wrap));
});
