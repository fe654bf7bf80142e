// @ts-check
// Handles on the canvas (an SVG over the viewer): the selected layer's outline (drag it to
// move the layer), a corner knob (scale about the centre) and a knob above it (rotate about
// the centre), and a dot per point light (drag to move it; directional lights sit on the rim
// at their azimuth). Drags relight live; the change is saved when the pointer is released.

import { placementMatrices } from '../render/scene/geometry.js';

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
   *  @param {SVGElement} el @param {(span: Span) => void} live @param {(span: Span) => void} save */
  const drag = (el, live, save) => {
    el.addEventListener('pointerdown', (event) => {
      const e = /** @type {PointerEvent} */ (event);
      e.preventDefault();
      el.setPointerCapture(e.pointerId);
      overlay.dataset.dragging = 'yes';
      const origin = overlay.getBoundingClientRect();
      const at = (/** @type {PointerEvent} */ p) => /** @type {[number, number]} */ ([(p.clientX - origin.left) / k, (p.clientY - origin.top) / k]);
      const start = at(e);
      let last = start;
      const move = (/** @type {Event} */ m) => { last = at(/** @type {PointerEvent} */ (m)); live([start, last]); };
      const up = () => {
        el.removeEventListener('pointermove', move);
        el.removeEventListener('pointerup', up);
        el.removeEventListener('pointercancel', up);
        delete overlay.dataset.dragging;
        if (last[0] !== start[0] || last[1] !== start[1]) save([start, last]);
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
    for (const [el, kind] of /** @type {[SVGElement, 'move' | 'scale' | 'rotate'][]} */ ([[body, 'move'], [rotate, 'rotate'], [scale, 'scale']])) {
      const label = { move: 'Move', scale: 'Scale', rotate: 'Rotate' }[kind];
      drag(el, ([from, to]) => {
        const patch = { placement: dragged(layer.placement, rows, cols, kind, from, to) };
        editor._preview(editor._withLayer(layer.id, patch));
      }, ([from, to]) => { editor._edit(`${label} ${layer.name || layer.id}`,
        { kind: 'patchLayer', layer: layer.id, patch: { placement: dragged(layer.placement, rows, cols, kind, from, to) } }, 'placement'); });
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
}
