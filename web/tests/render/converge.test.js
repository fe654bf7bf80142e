// @ts-check
// The frames at rest (web/render/converge.js mirrors server/render/converge.py): the same
// frame counts, phase orders, whole grids and schedules as the Python.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Schedule, complete, framesNeeded, phaseOrder } from '../../render/converge.js';
import { pyValue, python } from '../python.js';

const PER_FRAME = [1, 2, 4, 8, 16, 24, 32, 64, 256];
const SIZES = [1, 3, 9, 27, 81];

/** @param {Partial<Record<string, unknown>>} render @param {object[]} lights */
function documentWith(render, lights) {
  return {
    id: 'rest',
    canvas: { width: 16, height: 16 },
    lights,
    render: { shadows: true, soft_shadows: true, ao: 'horizon', ao_directions: 8,
      soft_shadow_rays: 16, ...render },
    layers: [],
  };
}

const CASES = [
  documentWith({}, [{ kind: 'point', position: [1, 2, 3], radius_px: 2 }]),
  documentWith({ ao_directions: 3, soft_shadow_rays: 5 },
    [{ kind: 'directional', direction: [0, 0.6, 0.8], angular_radius_deg: 1.5 }]),
  documentWith({ ao: 'multiscale' }, [{ kind: 'point', position: [1, 2, 3], radius_px: 0 }]),
  documentWith({ soft_shadows: false }, [{ kind: 'point', position: [1, 2, 3], radius_px: 4 }]),
  documentWith({ shadows: false, ao: 'off' }, []),
];

test('frame counts, phase orders, whole grids and schedules are the Python ones', () => {
  const theirs = python(`
import json
from server.render.converge import Schedule, complete, frames_needed, phase_order
from server.scene.model import Document
per_frame, sizes, cases = ${pyValue(PER_FRAME)}, ${pyValue(SIZES)}, ${pyValue(CASES)}
schedules = []
for case in cases:
    document = Document.model_validate(case)
    s = Schedule.of(document, document.lights)
    schedules.append([s.ao_frames, s.ray_frames, s.frames,
                      [s.phase(s.ray_frames, step) for step in range(s.frames + 1)]])
print(json.dumps({
    "needed": [[frames_needed(n, 64), frames_needed(n, 256)] for n in per_frame],
    "orders": [phase_order(n) for n in sizes],
    "complete": [f for f in range(1, 100) if complete(f)],
    "schedules": schedules,
}))`);
  assert.deepEqual(PER_FRAME.map((n) => [framesNeeded(n, 64), framesNeeded(n, 256)]),
    theirs.needed);
  assert.deepEqual(SIZES.map(phaseOrder), theirs.orders);
  assert.deepEqual(Array.from({ length: 99 }, (_, i) => i + 1).filter(complete),
    theirs.complete);
  const ours = CASES.map((document) => {
    const s = Schedule.of(/** @type {any} */ (document), /** @type {any} */ (document.lights));
    return [s.aoFrames, s.rayFrames, s.frames,
      Array.from({ length: s.frames + 1 }, (_, step) => s.phase(s.rayFrames, step))];
  });
  assert.deepEqual(ours, theirs.schedules);
  // the cases do reach every branch: soft rays, AO only, nothing at all
  assert.deepEqual(ours.map((s) => s.slice(0, 2)), [[9, 27], [27, 81], [1, 1], [9, 1], [1, 1]]);
});

test('each whole prefix of a phase order is an evenly spaced grid', () => {
  for (const n of SIZES) {
    const order = phaseOrder(n);
    assert.deepEqual([...order].sort((a, b) => a - b), Array.from({ length: n }, (_, j) => j));
    for (let size = 1; size <= n; size *= 3) {
      const taken = order.slice(0, size).map((j) => (j + 0.5) / n).sort((a, b) => a - b);
      taken.forEach((phase, i) => assert.ok(Math.abs(phase - (i + 0.5) / size) < 1e-12));
    }
  }
});
