// @ts-check
// How pointer, wheel and keys move lights: pure functions on the document's JSON lights
// (canvas pixels; directional lights as unit vectors toward the light), so that they are
// tested under Node and the element only wires events to them.

/**
 * @typedef {import('../render/scene/model.js').Light} Light
 * @typedef {{width: number, height: number}} Size
 */

const MIN_ELEVATION_DEG = 5;
const MAX_ELEVATION_DEG = 89.5;
const DEG = Math.PI / 180;

/** @param {number} v @param {number} lo @param {number} hi */
const clamp = (v, lo, hi) => Math.min(Math.max(v, lo), hi);

/**
 * A directional light's azimuth (scene frame: atan2(ωy, ωx)) and elevation, in degrees.
 * @param {number[]} direction
 */
export function angles(direction) {
  const [wx, wy, wz] = direction;
  const horizontal = Math.hypot(wx, wy);
  return { azimuth: Math.atan2(wy, wx) / DEG, elevation: Math.atan2(wz, horizontal) / DEG };
}

/**
 * The unit vector of an azimuth and elevation (degrees; elevation kept within 5°–89.5°).
 * @param {number} azimuth @param {number} elevation @returns {[number, number, number]}
 */
export function fromAngles(azimuth, elevation) {
  const e = clamp(elevation, MIN_ELEVATION_DEG, MAX_ELEVATION_DEG) * DEG;
  const a = azimuth * DEG;
  return [Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)];
}

/**
 * A client point (CSS px) on an element's box → canvas pixels of the document.
 * @param {number} clientX @param {number} clientY
 * @param {{left: number, top: number, width: number, height: number}} box
 * @param {Size} canvas
 */
export function toCanvas(clientX, clientY, box, canvas) {
  return {
    x: ((clientX - box.left) / Math.max(box.width, 1)) * canvas.width,
    y: ((clientY - box.top) / Math.max(box.height, 1)) * canvas.height,
  };
}

/**
 * Where a light "is" on the canvas: a point light's foot; for a directional light the
 * point toward which it shines from the centre, at a distance growing as it lowers.
 * @param {Light} light @param {Size} canvas
 */
export function anchor(light, canvas) {
  if (light.kind === 'point') return { x: light.position[0], y: light.position[1] };
  const { azimuth, elevation } = angles(light.direction);
  const reach = 0.5 * Math.max(canvas.width, canvas.height) * (1 - elevation / 90);
  return {
    x: canvas.width / 2 + reach * Math.cos(azimuth * DEG),
    y: canvas.height / 2 + reach * Math.sin(azimuth * DEG),
  };
}

/**
 * A light moved so that its anchor is at (x, y) (its height or elevation kept, except that
 * a directional light's elevation follows the anchor's distance from the centre).
 * @param {Light} light @param {number} x @param {number} y @param {Size} canvas @returns {Light}
 */
export function placed(light, x, y, canvas) {
  if (light.kind === 'point') return { ...light, position: [x, y, light.position[2]] };
  const dx = x - canvas.width / 2;
  const dy = y - canvas.height / 2;
  const half = 0.5 * Math.max(canvas.width, canvas.height);
  const elevation = 90 * (1 - Math.min(Math.hypot(dx, dy) / half, 1));
  const azimuth = dx === 0 && dy === 0 ? angles(light.direction).azimuth : Math.atan2(dy, dx) / DEG;
  return { ...light, direction: fromAngles(azimuth, elevation) };
}

/**
 * The lights with the selected ones following the pointer: the first selected light's
 * anchor goes to (x, y) and the other selected lights keep their offsets from it.
 * @param {Light[]} lights @param {number[]} selected @param {number} x @param {number} y
 * @param {Size} canvas @returns {Light[]}
 */
export function followPointer(lights, selected, x, y, canvas) {
  const chosen = selected.filter((i) => i >= 0 && i < lights.length);
  if (!chosen.length) return lights;
  const lead = anchor(lights[chosen[0]], canvas);
  return lights.map((light, i) => {
    if (!chosen.includes(i)) return light;
    const own = anchor(light, canvas);
    return placed(light, x + own.x - lead.x, y + own.y - lead.y, canvas);
  });
}

/**
 * The selected lights moved by (dx, dy) canvas pixels (arrow keys).
 * @param {Light[]} lights @param {number[]} selected @param {number} dx @param {number} dy
 * @param {Size} canvas @returns {Light[]}
 */
export function nudged(lights, selected, dx, dy, canvas) {
  return lights.map((light, i) => {
    if (!selected.includes(i)) return light;
    const at = anchor(light, canvas);
    return placed(light, at.x + dx, at.y + dy, canvas);
  });
}

/**
 * The selected lights raised by `steps` (wheel, +/− keys; negative lowers): point lights'
 * heights by 10 % a step (at least 1 px), directional lights' elevations by 5° a step.
 * @param {Light[]} lights @param {number[]} selected @param {number} steps @returns {Light[]}
 */
export function raised(lights, selected, steps) {
  return lights.map((light, i) => {
    if (!selected.includes(i)) return light;
    if (light.kind === 'point') {
      const [x, y, z] = light.position;
      return { ...light, position: [x, y, Math.max(1, z * 1.1 ** steps)] };
    }
    const { azimuth, elevation } = angles(light.direction);
    return { ...light, direction: fromAngles(azimuth, elevation + 5 * steps) };
  });
}

/**
 * What a key does: a change of the lights or of the selection, or null (not ours).
 * @param {string} key @param {Light[]} lights @param {number[]} selected @param {Size} canvas
 * @returns {{lights?: Light[], selected?: number[]} | null}
 */
export function keyAction(key, lights, selected, canvas) {
  const step = 0.02 * Math.max(canvas.width, canvas.height);
  const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
  if (key in moves) {
    const [dx, dy] = moves[/** @type {keyof moves} */ (key)];
    return { lights: nudged(lights, selected, dx, dy, canvas) };
  }
  if (key === '+' || key === '=') return { lights: raised(lights, selected, 1) };
  if (key === '-' || key === '_') return { lights: raised(lights, selected, -1) };
  if (key === 'a') return { selected: lights.map((_, i) => i) };
  const digit = Number(key);
  if (Number.isInteger(digit) && digit >= 1 && digit <= lights.length) {
    const i = digit - 1;
    const next = selected.includes(i) ? selected.filter((s) => s !== i) : [...selected, i].sort();
    return { selected: next.length ? next : [i] };
  }
  return null;
}

/**
 * A light as the document's JSON requires it (directional lights as unit vectors with z > 0;
 * model.py normalises on validation), refusing what is not a light with an Error naming it.
 * @param {any} light @param {string} where @returns {Light}
 */
export function checkedLight(light, where) {
  const vector = (/** @type {any} */ value, /** @type {string} */ name) => {
    if (!Array.isArray(value) || value.length !== 3 || !value.every(Number.isFinite)) {
      throw new TypeError(`${where}.${name}: expected 3 finite numbers`);
    }
    return /** @type {[number, number, number]} */ (value.map(Number));
  };
  const common = {
    color: light && Array.isArray(light.color) ? light.color.map(Number) : [1, 1, 1],
    intensity: light && Number.isFinite(light.intensity) ? light.intensity : 1,
  };
  if (light && light.kind === 'point') {
    return { radius_px: 0, decay: 0, ...light, ...common, kind: 'point',
      position: vector(light.position, 'position') };
  }
  if (light && light.kind === 'directional') {
    const [x, y, z] = vector(light.direction, 'direction');
    const norm = Math.hypot(x, y, z);
    if (!(z > 0) || !(norm > 1e-12)) throw new RangeError(`${where}.direction: must point toward the viewer (z > 0)`);
    /** @type {[number, number, number]} */
    const unit = Math.abs(norm - 1) < 1e-12 ? [x, y, z] : [x / norm, y / norm, z / norm];
    return { angular_radius_deg: 0, ...light, ...common, kind: 'directional', direction: unit };
  }
  throw new TypeError(`${where}.kind: expected "point" or "directional"`);
}
