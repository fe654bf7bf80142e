// @ts-check
// Handles on the canvas (an SVG over the viewer): the selected layer's outline (drag it to
// move the layer), a corner knob (scale about the centre) and a knob above it (rotate about
// the centre), and a dot per point light (drag to move it; directional lights sit on the rim
// at their azimuth). Drags relight live; the change is saved when the pointer is released.

import { faceCorners } from '../render/scene/complex.js';
import { placementMatrices, vectorMatrix } from '../render/scene/geometry.js';
import { faceLoop, movedPoints, pickAt, withCorners } from './complex_live.js';

const SVG = 'http://www.w3.org/2000/svg';

/**
 * The canvas corners of a layer's image (local → canvas: its placement).
 * @param {any} placement @param {number} rows @param {number} cols
 * @returns {[number, number][]} top-left, top-right, bottom-right, bottom-left (local order)
 */
export function corners(placement, rows, cols) {
  const { forward: [[a, b, ox], [c, d, oy]] } = placementMatrices(placement, rows, cols);
  return /** @type {[number, number][]} */ ([[0, 0], [cols, 0], [cols, rows], [0, rows]]
    .map(([u, v]) => [a * u + b * v + ox, c * u + d * v + oy]));
}

/**
 * The placement after dragging `kind` from canvas point `from` to `to`.
 * @param {any} placement @param {number} rows @param {number} cols
 * @param {'move' | 'scale' | 'rotate'} kind @param {[number, number]} from @param {[number, number]} to
 */
export function dragged(placement, rows, cols, kind, from, to) {
  const cx = placement.x + cols / 2;
  const cy = placement.y + rows / 2; // the centre stays put under scale and rotation
  if (kind === 'move') {
    return { x: placement.x + to[0] - from[0], y: placement.y + to[1] - from[1] };
  }
  if (kind === 'scale') {
    const r0 = Math.hypot(from[0] - cx, from[1] - cy);
    const r1 = Math.hypot(to[0] - cx, to[1] - cy);
    const scale = Math.min(64, Math.max(0.01, placement.scale * (r0 > 0 ? r1 / r0 : 1)));
    return { scale: Math.round(scale * 1000) / 1000 };
  }
  const a0 = Math.atan2(from[1] - cy, from[0] - cx);
  const a1 = Math.atan2(to[1] - cy, to[0] - cx);
  let deg = placement.rotation_deg + (a1 - a0) * 180 / Math.PI;
  deg = ((deg + 180) % 360 + 360) % 360 - 180;
  return { rotation_deg: Math.round(deg * 10) / 10 };
}

/** @param {string} tag @param {Object<string, string | number>} attrs */
function svg(tag, attrs) {
  const el = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  return el;
}

/**
 * Draw the handles of `editor`'s selection into `overlay` (and wire their drags).
 * @param {import('./editor.js').Editor} editor @param {SVGSVGElement} overlay
 */
export function layerHandles(editor, overlay) {
  if (overlay.dataset.dragging) return; // redrawn when the drag ends (the dragged shape keeps its capture)
  const d = editor.document;
  const viewer = editor.viewer;
  const box = viewer.getBoundingClientRect();
  const shown = /** @type {HTMLElement} */ (viewer.shadowRoot?.querySelector('canvas.frame'));
  const frame = shown && !shown.hasAttribute('data-waiting') ? shown.getBoundingClientRect() : box;
  const width = frame.width || box.width;
  const k = width / d.canvas.width; // display px per canvas px
  overlay.setAttribute('width', String(width));
  overlay.setAttribute('height', String(d.canvas.height * k));
  overlay.setAttribute('viewBox', `0 0 ${d.canvas.width} ${d.canvas.height}`);
  overlay.replaceChildren();
  const images = viewer.images;
  const layer = d.layers.find((/** @type {any} */ l) => l.id === editor.layer);
  /** @typedef {[[number, number], [number, number]]} Span from where the drag started to where it is
   *  @param {SVGElement} el @param {(span: Span) => void} live @param {(span: Span) => void} save
   *  @param {(at: [number, number], shift: boolean) => void} [click] a press and release
   *    without a move (whether Shift was held) */
  const drag = (el, live, save, click) => {
    el.addEventListener('pointerdown', (event) => {
      const e = /** @type {PointerEvent} */ (event);
      e.preventDefault();
      el.setPointerCapture(e.pointerId);
      overlay.dataset.dragging = 'yes';
      const origin = overlay.getBoundingClientRect();
      const at = (/** @type {PointerEvent} */ p) => /** @type {[number, number]} */ ([(p.clientX - origin.left) / k, (p.clientY - origin.top) / k]);
      const start = at(e);
      const shift = e.shiftKey;
      let last = start;
      const move = (/** @type {Event} */ m) => { last = at(/** @type {PointerEvent} */ (m)); live([start, last]); };
      const up = () => {
        el.removeEventListener('pointermove', move);
        el.removeEventListener('pointerup', up);
        el.removeEventListener('pointercancel', up);
        delete overlay.dataset.dragging;
        if (last[0] !== start[0] || last[1] !== start[1]) save([start, last]);
        else if (click) click(start, shift);
        else layerHandles(editor, overlay);
      };
      el.addEventListener('pointermove', move);
      el.addEventListener('pointerup', up);
      el.addEventListener('pointercancel', up);
    });
  };
  const shape = layer && images ? images.get(layer.channels.shape) : null;
  if (layer && shape) {
    const { rows, cols } = shape;
    const quad = corners(layer.placement, rows, cols);
    const points = quad.map(([x, y]) => `${x},${y}`).join(' ');
    const body = svg('polygon', { points, class: 'outline', 'data-handle': 'move' });
    const [tl, tr] = quad;
    const topMid = [(tl[0] + tr[0]) / 2, (tl[1] + tr[1]) / 2];
    const cx = layer.placement.x + cols / 2;
    const cy = layer.placement.y + rows / 2;
    const len = Math.hypot(topMid[0] - cx, topMid[1] - cy) || 1;
    const reach = 24 / k;
    const knob = [topMid[0] + (topMid[0] - cx) / len * reach, topMid[1] + (topMid[1] - cy) / len * reach];
    const r = 7 / k;
    const rotate = svg('circle', { cx: knob[0], cy: knob[1], r, class: 'knob rotate', 'data-handle': 'rotate' });
    const stem = svg('line', { x1: topMid[0], y1: topMid[1], x2: knob[0], y2: knob[1], class: 'stem' });
    const scale = svg('rect', { x: quad[2][0] - r, y: quad[2][1] - r, width: 2 * r, height: 2 * r, class: 'knob scale', 'data-handle': 'scale' });
    overlay.append(body, stem, rotate, scale);

    // a click (no move) on a 2-complex layer picks the face and the edge under it
    const { backward: [[ia, ib, iox], [ic, id, ioy]] } = placementMatrices(layer.placement, rows, cols);
    // (Shift: the face joins the picked group, or leaves it)
    const pick = layer.complex ? (/** @type {[number, number]} */ at, /** @type {boolean} */ shift) => {
      const local = [ia * at[0] + ib * at[1] + iox, ic * at[0] + id * at[1] + ioy];
      const picked = pickAt(layer.complex, local, 8 / k / Math.max(layer.placement.scale, 1e-6));
      if (picked.face !== null) editor.pickFace(picked.face, shift);
      if (picked.edge !== null) editor.modelEdge = picked.edge;
      editor.render();
    } : undefined;
    for (const [el, kind] of /** @type {[SVGElement, 'move' | 'scale' | 'rotate'][]} */ ([[body, 'move'], [rotate, 'rotate'], [scale, 'scale']])) {
      const label = { move: 'Move', scale: 'Scale', rotate: 'Rotate' }[kind];
      drag(el, ([from, to]) => {
        const patch = { placement: dragged(layer.placement, rows, cols, kind, from, to) };
        editor._preview(editor._withLayer(layer.id, patch));
      }, ([from, to]) => { editor._edit(`${label} ${layer.name || layer.id}`,
        { kind: 'patchLayer', layer: layer.id, patch: { placement: dragged(layer.placement, rows, cols, kind, from, to) } }, 'placement'); },
      kind === 'move' ? pick : undefined);
    }
  }
  d.lights.forEach((/** @type {any} */ light, /** @type {number} */ i) => {
    const selected = i === editor.light;
    let at;
    if (light.kind === 'point') {
      at = [light.position[0], light.position[1]];
    } else {
      const [dx, dy] = light.direction;
      const n = Math.hypot(dx, dy) || 1;
      at = [d.canvas.width / 2 + dx / n * d.canvas.width * 0.45, d.canvas.height / 2 + dy / n * d.canvas.height * 0.45];
    }
    const dot = svg('circle', { cx: at[0], cy: at[1], r: (selected ? 9 : 7) / k, class: `light ${light.kind}${selected ? ' selected' : ''}`, 'data-handle': `light-${i}` });
    overlay.append(dot);
    /** @param {[number, number]} to */
    const placed = (to) => {
      if (light.kind === 'point') return { ...light, position: [to[0], to[1], light.position[2]] };
      const az = Math.atan2(to[1] - d.canvas.height / 2, to[0] - d.canvas.width / 2);
      const e = Math.asin(Math.min(1, light.direction[2]));
      return { ...light, direction: [Math.cos(e) * Math.cos(az), Math.cos(e) * Math.sin(az), Math.sin(e)] };
    };
    drag(dot, ([, to]) => {
      const document = structuredClone(d);
      document.lights[i] = placed(to);
      editor._preview(document);
    }, ([, to]) => {
      const lights = structuredClone(d.lights);
      lights[i] = placed(to);
      editor.light = i;
      editor._edit(`Move light ${i + 1}`, { kind: 'lights', lights }, 'lights');
    });
  });
  // a 2-complex layer's points and corner vectors on top (they sit inside its outline)
  const resolved = editor.resolved;
  if (layer && shape && resolved && resolved.layer === layer.id) {
    complexHandles(editor, overlay, layer, resolved.complex, shape.rows, shape.cols, k, drag);
  }
}

/**
 * The handles of a 2-complex layer: its points (drag: move; Shift-drag: up and down in
 * depth) and each face corner's field vector as an arrow (drag its tip: turn it, |N| ≤ 1).
 * @param {import('./editor.js').Editor} editor @param {SVGSVGElement} overlay @param {any} layer
 * @param {any} complex the corners resolved @param {number} rows @param {number} cols
 * @param {number} k display px per canvas px
 * @param {(el: SVGElement, live: (span: any) => void, save: (span: any) => void) => void} drag
 */
function complexHandles(editor, overlay, layer, complex, rows, cols, k, drag) {
  const { forward: [[a, b, ox], [c, d, oy]], backward: [[ia, ib, iox], [ic, id, ioy]] } = placementMatrices(layer.placement, rows, cols);
  const toCanvas = (/** @type {number[]} */ p) => [a * p[0] + b * p[1] + ox, c * p[0] + d * p[1] + oy];
  const toLocal = (/** @type {number[]} */ p) => [ia * p[0] + ib * p[1] + iox, ic * p[0] + id * p[1] + ioy];
  const m = vectorMatrix(layer.placement);
  const det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
  const reach = 18 / k; // an arrow of |N| = 1, in canvas px
  const used = new Set(complex.edges.flatMap((/** @type {any} */ e) => [e.points[0], e.points[3]]));
  // the patches' edges, drawn over the artwork (cubic Béziers as they are)
  const path = complex.edges.map((/** @type {any} */ e) => {
    const [p0, p1, p2, p3] = e.points.map((/** @type {number} */ i) => toCanvas(complex.points[i]));
    return `M${p0[0]},${p0[1]}C${p1[0]},${p1[1]} ${p2[0]},${p2[1]} ${p3[0]},${p3[1]}`;
  }).join('');
  overlay.append(svg('path', { d: path, class: 'edges' }));
  // the picked face and edge (what the Model section's operations act on)
  const outline = (/** @type {number[][]} */ loop) => `M${loop.map((p) => toCanvas(p).join(',')).join('L')}Z`;
  for (const f of editor.pickedFaces(complex.faces.length)) {
    overlay.append(svg('path', { d: outline(faceLoop(complex, f)), class: 'face picked', 'data-picked': `face-${f}` }));
  }
  const picked = complex.edges[editor.modelEdge];
  if (picked) {
    const [p0, p1, p2, p3] = picked.points.map((/** @type {number} */ i) => toCanvas(complex.points[i]));
    overlay.append(svg('path', { d: `M${p0[0]},${p0[1]}C${p1[0]},${p1[1]} ${p2[0]},${p2[1]} ${p3[0]},${p3[1]}`, class: 'edge picked', 'data-picked': `edge-${editor.modelEdge}` }));
  }
  complex.faces.forEach((/** @type {any} */ face, /** @type {number} */ f) => {
    if (!face.corners) return;
    const { corners } = faceCorners(complex, f);
    corners.forEach((vertex, corner) => {
      const [x, y] = toCanvas(complex.points[vertex]);
      // the corner's arrow starts a little inside its face (corners of several faces meet)
      const inner = toCanvas(complex.points[corners[(corner + 2) % 4]]);
      const sx = x + (inner[0] - x) * 0.18;
      const sy = y + (inner[1] - y) * 0.18;
      const [n0, n1] = face.corners[corner].vector;
      const vx = m[0][0] * n0 + m[0][1] * n1;
      const vy = m[1][0] * n0 + m[1][1] * n1;
      overlay.append(svg('line', { x1: sx, y1: sy, x2: sx + vx * reach, y2: sy + vy * reach, class: 'vector' }));
      const tip = svg('circle', { cx: sx + vx * reach, cy: sy + vy * reach, r: 4.5 / k, class: 'vector-tip', 'data-handle': `corner-${f}-${corner}` });
      overlay.append(tip);
      const turned = (/** @type {number[]} */ to) => {
        let [wx, wy] = [(to[0] - sx) / reach, (to[1] - sy) / reach];
        const len = Math.hypot(wx, wy);
        if (len > 1) [wx, wy] = [wx / len, wy / len];
        // back to the layer's frame (the field turns with the layer)
        const u = (m[1][1] * wx - m[0][1] * wy) / det;
        const v = (-m[1][0] * wx + m[0][0] * wy) / det;
        return [Math.round(u * 1e4) / 1e4, Math.round(v * 1e4) / 1e4];
      };
      drag(tip, ([, to]) => {
        tip.setAttribute('cx', String(to[0]));
        tip.setAttribute('cy', String(to[1]));
        editor._previewComplex(layer.id, withCorners(layer.complex,
          [{ face: f, corner, vector: turned(to), thickness: face.corners[corner].thickness }]));
      }, ([, to]) => {
        editor._edit(`Turn corner ${corner} of face ${f}`, { kind: 'complexPatch', layer: layer.id,
          patch: { corners: [{ face: f, corner, vector: turned(to), thickness: face.corners[corner].thickness }] } }, 'model');
      });
    });
  });
  complex.points.forEach((/** @type {number[]} */ point, /** @type {number} */ i) => {
    if (!used.has(i)) return; // inner control points: edited through their edges' ends
    const [x, y] = toCanvas(point);
    const dot = svg('rect', { x: x - 3 / k, y: y - 3 / k, width: 6 / k, height: 6 / k, class: 'point', 'data-handle': `point-${i}` });
    overlay.append(dot);
    let depth = false;
    dot.addEventListener('pointerdown', (event) => { depth = /** @type {PointerEvent} */ (event).shiftKey; });
    const movedTo = (/** @type {number[]} */ from, /** @type {number[]} */ to) => (depth
      ? [null, null, Math.max(0, point[2] + (from[1] - to[1]))] : [...toLocal(to), null])
      .map((v) => (v === null ? null : Math.round(v * 100) / 100));
    drag(dot, ([from, to]) => {
      if (!depth) {
        dot.setAttribute('x', String(to[0] - 3 / k));
        dot.setAttribute('y', String(to[1] - 3 / k));
      }
      editor._previewComplex(layer.id, movedPoints(layer.complex, { [i]: movedTo(from, to) }));
    }, ([from, to]) => {
      const moved = movedTo(from, to);
      editor._edit(depth ? `Raise point ${i}` : `Move point ${i}`, { kind: 'complexPatch', layer: layer.id,
        patch: { points: { [i]: moved } } }, 'model');
    });
  });
}
