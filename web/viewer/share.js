// @ts-check
// The share page `/d/{id}` and the offline HTML export around one <mock3d-viewer>: the light
// readout (which lights move), the effect toggles, the inspection menu, the embed snippet's
// copy button, a PNG of the current view, and the lights in the URL fragment. The page's
// markup comes from the server (server/api/templates/); this module only wires it, and
// every control works by the element's public properties and events.

import { fromBase64 } from './loader.js';
import { encodeLights, formatNumber, hashWithLights, lightsFromHash, mergeLights } from './fragment.js';

/** @typedef {import('./fragment.js').Light} Light */
/**
 * What this page uses of <mock3d-viewer> (web/viewer/element.js).
 * @typedef {HTMLElement & {
 *   lights: Light[], selected: number[], inspect: string,
 *   effects: Object<string, boolean> | null,
 *   document: {lights: Light[], canvas: {width: number, height: number}} | null,
 *   load: (data: {document: unknown, images: Map<string, Uint8Array>}) => Promise<void>,
 *   toBlob: (options?: {type?: string}) => Promise<Blob>,
 * }} Viewer
 */

/** the fragment is rewritten at most this often while a light moves (browsers throttle
 * history.replaceState: Safari throws past 100 calls in 30 s) */
const FRAGMENT_INTERVAL_MS = 250;

/**
 * A light's position as the readout shows it: canvas pixels for a point light, the unit
 * vector toward a directional one and its elevation.
 * @param {Light} light @returns {string}
 */
export function describeLight(light) {
  if (light.kind === 'point') {
    const [x, y, z] = light.position.map((v) => formatNumber(v, 1));
    return `x ${x}, y ${y}, z ${z} px`;
  }
  const [wx, wy, wz] = light.direction;
  const elevation = Math.atan2(wz, Math.hypot(wx, wy)) * 180 / Math.PI;
  return `toward ${light.direction.map((v) => formatNumber(v, 2)).join(', ')} ` +
    `(elevation ${formatNumber(elevation, 0)}°)`;
}

/**
 * A function that calls `run` at most once per `interval` ms, the last call always run.
 * @param {() => void} run @param {number} interval @returns {() => void}
 */
export function throttled(run, interval) {
  let last = -Infinity;
  /** @type {ReturnType<typeof setTimeout> | null} */
  let timer = null;
  return () => {
    if (timer !== null) return;
    const wait = Math.max(0, last + interval - Date.now());
    timer = setTimeout(() => {
      timer = null;
      last = Date.now();
      run();
    }, wait);
  };
}

/**
 * @param {Document} page @param {string} id @returns {HTMLElement | null}
 */
const byId = (page, id) => page.getElementById(id);

/**
 * The detail of one of the element's CustomEvents (its 'progress' and 'error' are typed as
 * the built-in events of those names).
 * @param {Event} event @returns {Object<string, any>}
 */
const detailOf = (event) => (event instanceof CustomEvent && event.detail) || {};

/**
 * The readout's rows: one per light, a checkbox choosing whether it moves, and where it is.
 * @param {Document} page @param {Viewer} viewer
 */
function renderReadout(page, viewer) {
  const list = byId(page, 'lights');
  if (list === null) return;
  const lights = viewer.lights;
  const selected = new Set(viewer.selected);
  if (list.querySelectorAll('li').length !== lights.length) {
    list.replaceChildren(...lights.map((light, i) => {
      const item = page.createElement('li');
      const label = page.createElement('label');
      const box = Object.assign(page.createElement('input'), { type: 'checkbox', name: 'light', value: String(i) });
      const name = Object.assign(page.createElement('span'), { className: 'light-name' });
      name.textContent = `Light ${i + 1} (${light.kind === 'point' ? 'point' : 'directional'})`;
      const where = Object.assign(page.createElement('span'), { className: 'light-where' });
      label.append(box, ' ', name, ' ', where);
      item.append(label);
      return item;
    }));
  }
  list.querySelectorAll('li').forEach((item, i) => {
    const box = /** @type {HTMLInputElement} */ (item.querySelector('input'));
    box.checked = selected.has(i);
    box.disabled = false;
    const where = /** @type {HTMLElement} */ (item.querySelector('.light-where'));
    where.textContent = describeLight(lights[i]);
  });
}

/**
 * Writes `text` to the clipboard (or selects `field` for the user to copy) and says so.
 * @param {string} text @param {HTMLElement | null} said @param {HTMLTextAreaElement | null} [field]
 */
async function copyText(text, said, field = null) {
  try {
    await navigator.clipboard.writeText(text);
    if (said) said.textContent = 'Copied.';
  } catch {
    field?.select();
    if (said) said.textContent = 'Press Ctrl+C (⌘C) to copy the selected text.';
  }
}

/**
 * The inline payload of a private page or the offline HTML (`#mock3d-payload`): the
 * document and its images as base64 PNGs; null where the page has none.
 * @param {Document} page
 * @returns {{document: unknown, images: Map<string, Uint8Array>} | null}
 */
function inlinePayload(page) {
  const script = byId(page, 'mock3d-payload');
  if (script === null) return null;
  const payload = JSON.parse(script.textContent || '{}');
  const images = new Map(Object.entries(payload.images || {})
    .map(([key, text]) => [key, fromBase64(String(text))]));
  return { document: payload.document, images };
}

/**
 * Wires the page's controls to its viewer (`#viewer`) and, where the page carries the
 * document inline, loads it.
 * @param {Document} page
 */
export function startSharePage(page) {
  const viewer = /** @type {Viewer | null} */ (byId(page, 'viewer'));
  if (viewer === null) return;
  const status = byId(page, 'status');
  const say = (/** @type {string} */ text) => { if (status) status.textContent = text; };
  const controls = [...page.querySelectorAll('[data-needs-viewer]')];
  /** @type {string} */
  let documentLights = '';

  const writeFragment = throttled(() => {
    const encoded = encodeLights(viewer.lights);
    if (encoded === documentLights && lightsFromHash(location.hash) === null) return;
    history.replaceState(history.state, '', hashWithLights(location.hash, viewer.lights));
  }, FRAGMENT_INTERVAL_MS);
  const applyFragment = () => {
    const decoded = lightsFromHash(location.hash);
    if (decoded !== null && viewer.document !== null) {
      viewer.lights = mergeLights(viewer.document.lights, decoded);
    }
  };

  viewer.addEventListener('progress', (event) => {
    const fraction = Number(detailOf(event).totalProgress ?? 0);
    if (fraction < 1) say(`Loading the viewer… ${Math.round(fraction * 100)} %`);
  });
  viewer.addEventListener('load', () => {
    documentLights = encodeLights(viewer.document?.lights ?? []);
    for (const control of controls) control.removeAttribute('disabled');
    const effects = viewer.effects ?? {};
    page.querySelectorAll('input[name="effect"]').forEach((node) => {
      const box = /** @type {HTMLInputElement} */ (node);
      box.checked = Boolean(effects[box.value]);
    });
    try {
      applyFragment();
    } catch (error) {
      say(`The link's lights were not used: ${error instanceof Error ? error.message : error}`);
    }
    renderReadout(page, viewer);
    say('');
  });
  viewer.addEventListener('error', (event) => {
    const detail = detailOf(event);
    if (detail.type === 'webglcontextlost') {
      say('The graphics context was lost; the picture comes back when the browser restores it.');
      return;
    }
    // the element says why under the picture (its poster, the server's render)
    for (const control of controls) control.setAttribute('disabled', '');
    const hint = byId(page, 'hint');
    if (hint) hint.hidden = true;  // nothing follows the pointer
    say('');
  });
  viewer.addEventListener('lightchange', () => {
    renderReadout(page, viewer);
    writeFragment();
  });
  viewer.addEventListener('render', () => {
    if (status?.textContent?.startsWith('The graphics context')) say('');
  });
  addEventListener('hashchange', applyFragment);

  byId(page, 'lights')?.addEventListener('change', () => {
    const boxes = /** @type {HTMLInputElement[]} */ ([...page.querySelectorAll('input[name="light"]')]);
    viewer.selected = boxes.flatMap((box, i) => (box.checked ? [i] : []));
    renderReadout(page, viewer);  // the element keeps at least one light selected
  });
  page.querySelectorAll('input[name="effect"]').forEach((node) => node.addEventListener('change', () => {
    const box = /** @type {HTMLInputElement} */ (node);
    viewer.effects = { [box.value]: box.checked };
  }));
  const inspect = /** @type {HTMLSelectElement | null} */ (byId(page, 'inspect'));
  inspect?.addEventListener('change', () => { viewer.inspect = inspect.value; });
  // the view's legend (e.g. the range of the heights shown)
  viewer.addEventListener('inspect', (event) => {
    const note = byId(page, 'inspect-caption');
    if (note) note.textContent = /** @type {CustomEvent} */ (event).detail.caption || '';
  });

  const embed = /** @type {HTMLTextAreaElement | null} */ (byId(page, 'embed-code'));
  byId(page, 'copy-embed')?.addEventListener('click', () => {
    if (embed) copyText(embed.value, byId(page, 'embed-said'), embed);
  });
  byId(page, 'copy-link')?.addEventListener('click', () => {
    copyText(location.href, byId(page, 'link-said'));
  });
  byId(page, 'save-png')?.addEventListener('click', async () => {
    try {
      const url = URL.createObjectURL(await viewer.toBlob({ type: 'image/png' }));
      const link = Object.assign(page.createElement('a'), { href: url, download: `${viewer.dataset.name || 'mock3d'}.png` });
      link.click();
      setTimeout(() => URL.revokeObjectURL(url), 10_000);
    } catch (error) {
      say(`Could not make the PNG: ${error instanceof Error ? error.message : error}`);
    }
  });

  const payload = inlinePayload(page);
  if (payload !== null) viewer.load(payload);
}
