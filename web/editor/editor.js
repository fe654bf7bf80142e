// @ts-check
// The editor of one document (/edit/{id}): the viewer's renderer shows it, panels change it,
// and every change is one write to the REST API with If-Match (ops.js), undoable across
// reloads (history.js). Controls relight live while dragged (the viewer's real-time level,
// nothing sent) and are saved when released. When another tab or client wrote first (412),
// the page says so, shows the newer version and keeps the pending change to re-apply.

import { readBundle } from '../render/scene/bundle.js';
import { decodePng } from '../render/scene/png.js';
import { ApiError, Client } from './api.js';
import { rasterisedChannels } from './complex_live.js';
import { layerHandles } from './handles.js';
import { History, indexedDbKeeper } from './history.js';
import { MATERIAL, RENDER, hexOf, rgbOf } from './labels.js';
import { applyOp, inverseOf, layerOf, merged, unchanged } from './ops.js';
import { errorsFrom, fieldsOf, renderForm } from './schema_form.js';
import { rememberToken, tokenFor } from './tokens.js';

/**
 * @typedef {import('./ops.js').Op} Op
 * @typedef {import('./ops.js').Change} Change
 * @typedef {import('../viewer/element.js').Mock3dViewer} Viewer
 */

const PRESETS_KEY = 'mock3d.presets.v1';
/** the server's samples per pixel, along and across, when it rasterises a 2-complex */
const LIVE_SAMPLES = 5;
/** how long a drag rests before a lighter preview is drawn again with all the samples */
const LIVE_REST_MS = 150;
const CHANNELS = ['shape', 'albedo', 'dark', 'light', 'specular', 'transparency', 'depth'];
const IMAGE_TYPES = 'image/png,image/jpeg,image/webp,image/gif';

/**
 * Make an element. @param {Document} doc @param {string} tag
 * @param {Object<string, any>} [props] @param {(Node | string | null | false)[]} [children]
 * @returns {HTMLElement}
 */
function h(doc, tag, props = {}, children = []) {
  const el = doc.createElement(tag);
  for (const [key, value] of Object.entries(props)) {
    if (value === undefined || value === null || value === false) continue;
    if (key === 'class') el.className = value;
    else if (key === 'text') el.textContent = value;
    else if (key.startsWith('on')) el.addEventListener(key.slice(2), value);
    else if (key === 'dataset') Object.assign(el.dataset, value);
    else if (key in el && typeof value !== 'string') /** @type {any} */ (el)[key] = value;
    else el.setAttribute(key, value === true ? '' : String(value));
  }
  for (const child of children) if (child !== null && child !== false) el.append(child);
  return el;
}

/** The message of an error for a person. @param {unknown} error */
function said(error) {
  return error instanceof Error ? error.message : String(error);
}

/** @param {Blob} blob @returns {Promise<{width: number, height: number}>} the PNG's size */
async function pngSize(blob) {
  const head = new Uint8Array(await blob.slice(0, 24).arrayBuffer());
  const view = new DataView(head.buffer);
  if (head[0] !== 0x89 || head[1] !== 0x50) throw new Error('not a PNG');
  return { width: view.getUint32(16), height: view.getUint32(20) };
}

/**
 * An image file as a PNG (the API sniffs PNG; other types the browser decodes are drawn
 * into a canvas first). The file is checked for being an image at all here.
 * @param {Document} doc @param {Blob} file @returns {Promise<Blob>}
 */
export async function asPng(doc, file) {
  const head = new Uint8Array(await file.slice(0, 8).arrayBuffer());
  if (head[0] === 0x89 && head[1] === 0x50 && head[2] === 0x4e && head[3] === 0x47) return file;
  let bitmap;
  try {
    bitmap = await createImageBitmap(file);
  } catch {
    const name = /** @type {any} */ (file).name || 'the file';
    throw new Error(`${name} is not an image this browser can read (PNG, JPEG, WebP or GIF)`);
  }
  const canvas = doc.createElement('canvas');
  canvas.width = bitmap.width;
  canvas.height = bitmap.height;
  /** @type {CanvasRenderingContext2D} */ (canvas.getContext('2d')).drawImage(bitmap, 0, 0);
  return new Promise((resolve, reject) => canvas.toBlob(
    (blob) => (blob ? resolve(blob) : reject(new Error('could not convert the image to PNG'))), 'image/png'));
}

/** @param {Document} doc @param {Blob} blob @param {string} name */
function download(doc, blob, name) {
  const url = URL.createObjectURL(blob);
  const a = /** @type {HTMLAnchorElement} */ (h(doc, 'a', { href: url, download: name }));
  doc.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/**
 * The HTML another page pastes to show this document (as the share page's embed snippet:
 * the viewer's import map with absolute URLs, the element's module, the element).
 * @param {Document} doc the editor's page (its import map is the viewer's)
 * @param {string} origin @param {string} id @param {string} title
 */
export function embedSnippet(doc, origin, id, title) {
  const map = JSON.parse(doc.querySelector('script[type="importmap"]')?.textContent || '{"imports": {}}');
  /** @type {Object<string, string>} */
  const imports = {};
  for (const [name, url] of Object.entries(map.imports || {})) imports[name] = new URL(String(url), origin).href;
  const escape = (/** @type {string} */ text) => text.replace(/&/g, '&amp;').replace(/"/g, '&quot;').replace(/</g, '&lt;');
  const json = JSON.stringify({ imports }).replace(/</g, '\\u003c');
  const api = `${origin}/api/v1/documents/${id}`;
  return `<script type="importmap">${json}</script>\n` +
    `<script type="module" src="${escape(origin)}/static/viewer/element.js"></script>\n` +
    `<mock3d-viewer src="${escape(api)}" poster="${escape(api)}/render.png" alt="${escape(`${title || 'Untitled'}: a relightable image`)}"></mock3d-viewer>\n`;
}

export class Editor {
  /** @param {Document} doc @param {HTMLElement} root @param {Client} client @param {string} id */
  constructor(doc, root, client, id) {
    this.doc = doc;
    this.root = root;
    this.client = client;
    this.id = id;
    /** @type {any} */ this.document = null;
    this.etag = '';
    this.history = new History(id, typeof indexedDB === 'undefined' ? null : indexedDbKeeper());
    /** @type {string | null} */ this.layer = null;
    this.light = 0;
    /** @type {{label: string, op: Op, source: string} | null} */ this.pending = null;
    /** @type {Promise<unknown>} */ this.queue = Promise.resolve();
    /** @type {any[]} */ this.builderList = [];
    /** @type {{builder: string, png: Blob, layer: string} | null} */ this.preview = null;
    /** @type {AbortController | null} */ this.building = null;
    /** @type {any} */ this.live = null;
    this.liveFrame = 0;
    /** @type {{key: string, layer: string, complex: any} | null} the selected 2-complex, corners resolved */
    this.resolved = null;
    this.modelFace = 0;
    /** @type {number[]} faces picked with Shift besides modelFace (extrude and wrinkle take them all) */
    this.modelGroup = [];
    this.modelEdge = 0;
    /** @type {{layerId: string, complex: any} | null} a 2-complex being dragged (_previewComplex) */
    this.liveComplex = null;
    this.liveComplexFrame = 0;
    this.liveSupersample = LIVE_SAMPLES;
    this.liveRasterMs = 0;
    /** whether the preview shown took the server's samples (one with fewer is drawn again
     *  with all of them once the drag rests: what the drag shows at rest is what is stored) */
    this.liveSettled = true;
    this.liveRefine = 0; // the timer of that redraw
    // the page's parts (made by _skeleton)
    const none = /** @type {any} */ (null);
    /** @type {Viewer} */ this.viewer = none;
    /** @type {SVGSVGElement} */ this.handles = none;
    /** @type {HTMLElement} */ this.statusLine = none;
    /** @type {HTMLElement} */ this.conflict = none;
    /** @type {HTMLInputElement} */ this.titleInput = none;
    /** @type {HTMLButtonElement} */ this.undoButton = none;
    /** @type {HTMLButtonElement} */ this.redoButton = none;
    /** @type {HTMLElement} */ this.meta = none;
    /** @type {HTMLElement} */ this.panel = none;
  }

  // ----- boot -----

  async open() {
    this._skeleton();
    try {
      const [{ document, etag }] = await Promise.all([this.client.getDocument(this.id), this.history.restore()]);
      this.document = document;
      this.etag = etag;
      this.layer = document.layers.length ? document.layers[document.layers.length - 1].id : null;
      await this._loadViewer();
      this.render();
      this._status(`Opened "${document.title || 'Untitled'}" (version ${document.version}).`);
      this.builderList = await this.client.builders();
      this.renderShape();
      await this._takePending();
    } catch (error) {
      this._status(`Could not open this document: ${said(error)}`, true);
      throw error;
    }
  }

  /** An image the start page left for this new document (dropped there). */
  async _takePending() {
    try {
      const { takePendingImage } = await import('./start.js');
      const image = await takePendingImage(this.id);
      if (image) await this.addImage(image);
    } catch (error) {
      this._status(`The image from the start page could not be added: ${said(error)}`, true);
    }
  }

  /** The document and its images from the API (with the token: private ones too). */
  async _loadViewer() {
    const bytes = new Uint8Array(await (await this.client.exportBundle(this.id)).arrayBuffer());
    const { document, images } = await readBundle(bytes);
    await this.viewer.load({ document, images });
    if (this.viewer.statusText.startsWith('Could not')) throw new Error(this.viewer.statusText);
  }

  _skeleton() {
    const { doc } = this;
    const el = (/** @type {string} */ tag, /** @type {any} */ props = {}, /** @type {any[]} */ kids = []) => h(doc, tag, props, kids);
    this.viewer = /** @type {Viewer} */ (el('mock3d-viewer', { id: 'viewer', interaction: 'none', loading: 'eager', alt: 'The document, relit' }));
    this.handles = /** @type {SVGSVGElement} */ (/** @type {unknown} */ (doc.createElementNS('http://www.w3.org/2000/svg', 'svg')));
    this.handles.id = 'handles';
    this.handles.setAttribute('aria-hidden', 'true');
    this.statusLine = el('p', { id: 'status', class: 'status', role: 'status', 'aria-live': 'polite' });
    this.conflict = el('div', { id: 'conflict', class: 'conflict', role: 'alert', hidden: true });
    this.titleInput = /** @type {HTMLInputElement} */ (el('input', { id: 'doc-title', maxlength: '200', onchange: () => this._edit('Rename the document', { kind: 'patchDocument', patch: { title: this.titleInput.value } }, 'doc-title') }));
    this.undoButton = /** @type {HTMLButtonElement} */ (el('button', { type: 'button', id: 'undo', onclick: () => this.undo(), title: 'Undo (Ctrl+Z)' }, ['Undo']));
    this.redoButton = /** @type {HTMLButtonElement} */ (el('button', { type: 'button', id: 'redo', onclick: () => this.redo(), title: 'Redo (Ctrl+Shift+Z)' }, ['Redo']));
    const panelToggle = el('button', { type: 'button', id: 'panel-toggle', 'aria-controls': 'panel', 'aria-expanded': 'true' }, ['Panel']);
    this.meta = el('span', { id: 'doc-meta', class: 'meta' });
    const stage = el('section', { class: 'stage', id: 'stage', 'aria-label': 'Canvas' }, [
      el('div', { class: 'canvas-wrap', id: 'canvas-wrap' }, [this.viewer, this.handles]),
      el('p', { class: 'hint', text: 'Drop or paste an image to add a layer. Drag the selected layer to move it, its corner to scale, its top handle to rotate; drag a light\'s dot to move it.' }),
    ]);
    this.panel = el('aside', { id: 'panel', class: 'panel', 'aria-label': 'Editor panels' });
    panelToggle.addEventListener('click', () => {
      const open = this.panel.hidden;
      this.panel.hidden = !open;
      panelToggle.setAttribute('aria-expanded', String(open));
    });
    this.root.replaceChildren(
      el('header', { class: 'bar' }, [
        el('a', { href: '/', class: 'home' }, ['mock3d']),
        el('label', { class: 'title', for: 'doc-title' }, ['Title']), this.titleInput, this.meta,
        el('span', { class: 'actions' }, [this.undoButton, this.redoButton,
          el('a', { id: 'share-link', class: 'button', href: `/d/${this.id}`, target: '_blank', rel: 'noopener' }, ['Share page']),
          panelToggle]),
      ]),
      this.conflict, this.statusLine,
      el('div', { class: 'workspace' }, [stage, this.panel]),
    );
    if (this.doc.defaultView && this.doc.defaultView.matchMedia('(max-width: 700px)').matches) {
      this.panel.hidden = true;
      panelToggle.setAttribute('aria-expanded', 'false');
    }
    doc.addEventListener('keydown', (event) => this._key(event));
    const wrap = /** @type {HTMLElement} */ (stage.querySelector('#canvas-wrap'));
    stage.addEventListener('dragover', (event) => { event.preventDefault(); wrap.classList.add('dropping'); });
    stage.addEventListener('dragleave', () => wrap.classList.remove('dropping'));
    stage.addEventListener('drop', (event) => {
      event.preventDefault();
      wrap.classList.remove('dropping');
      const file = event.dataTransfer?.files[0];
      if (file) this.addImage(file);
    });
    doc.addEventListener('paste', (event) => {
      const target = /** @type {HTMLElement | null} */ (event.target);
      if (target && (target.tagName === 'INPUT' || target.tagName === 'TEXTAREA')) return;
      const item = [...(event.clipboardData?.items || [])].find((i) => i.type.startsWith('image/'));
      const file = item?.getAsFile();
      if (file) this.addImage(file);
    });
    const level = el('p', { id: 'level', class: 'level', 'aria-live': 'off' });
    stage.firstElementChild?.after(level); // under the canvas
    this.viewer.addEventListener('render', (event) => {
      // what the canvas shows: a real-time frame while something moves, then refined; the
      // frames at rest (detail.rest) change no handle, and redrawing them would replace
      // the one under the pointer
      const { level: shown, rest } = /** @type {CustomEvent} */ (event).detail;
      level.textContent = shown === 'full' ? 'Full quality' : `Refining… (${shown} shown)`;
      level.classList.toggle('busy', shown !== 'full');
      if (!rest) this._drawHandles();
    });
    new ResizeObserver(() => this._drawHandles()).observe(this.viewer);
  }

  /** @param {KeyboardEvent} event */
  _key(event) {
    const target = /** @type {HTMLElement | null} */ (event.target);
    const typing = target && (target.tagName === 'INPUT' || target.tagName === 'TEXTAREA' || target.tagName === 'SELECT');
    if ((event.ctrlKey || event.metaKey) && event.key.toLowerCase() === 'z' && !typing) {
      event.preventDefault();
      if (event.shiftKey) this.redo();
      else this.undo();
    } else if ((event.ctrlKey || event.metaKey) && event.key.toLowerCase() === 'y' && !typing) {
      event.preventDefault();
      this.redo();
    }
  }

  /** @param {string} message @param {boolean} [bad] */
  _status(message, bad = false) {
    this.statusLine.textContent = message;
    this.statusLine.classList.toggle('bad', bad);
  }

  // ----- changes -----

  /**
   * Make a change: the op sent with If-Match (after the writes before it), its inverse kept
   * for undo. Errors go next to the control `source` names; a stale version opens the
   * conflict banner with the change kept.
   * @param {string} label @param {Op} op @param {string} source the id of the control
   * @param {{transfer?: import('./api.js').Transfer}} [options]
   */
  _edit(label, op, source, options = {}) {
    clearTimeout(this.liveRefine); // an edit supersedes the live preview's redraw
    this.liveRefine = 0;
    const run = this.queue.then(async () => {
      this._clearError(source);
      const before = this.document;
      if (op.kind === 'patchLayer' && unchanged(layerOf(before, op.layer), op.patch)) return;
      if (op.kind === 'patchDocument' && unchanged(before, op.patch)) return;
      try {
        const undo = await inverseOf(op, before, (layer, kind) => (layer === null
          ? this.client.backdropImage(this.id, /** @type {'background' | 'environment'} */ (kind))
          : this.client.channel(this.id, layer, kind)));
        this.etag = await applyOp(this.client, this.id, op, this.etag, options.transfer);
        await this.history.push({ label, redo: op, undo });
        await this._refresh();
        this._status(`${label}: saved (version ${this.document.version}).`);
      } catch (error) {
        this._failed(error, label, op, source);
      }
    });
    this.queue = run;
    return run;
  }

  /**
   * @param {unknown} error @param {string} label @param {Op} op @param {string} source
   */
  _failed(error, label, op, source) {
    if (error instanceof ApiError && error.stale) {
      this.pending = { label, op, source };
      this._showConflict();
      return;
    }
    const message = said(error);
    this._showError(source, error instanceof ApiError ? this._fieldMessage(error) : message);
    this._status(`${label}: not saved. ${message}`, true);
    this._refresh().catch(() => {}); // what is stored (nothing changed on a refused write)
  }

  /** The message of an API error, each field named. @param {ApiError} error */
  _fieldMessage(error) {
    const fields = error.errors.map((e) => `${e.field.replace(/^(body|form|query)\./, '')}: ${e.detail}`);
    return fields.length ? fields.join('; ') : error.message;
  }

  /** The stored document (after a change, an undo, a conflict) shown everywhere. */
  async _refresh() {
    const { document, etag } = await this.client.getDocument(this.id);
    this.document = document;
    this.etag = etag;
    if (this.layer && !document.layers.some((/** @type {any} */ l) => l.id === this.layer)) {
      this.layer = document.layers.length ? document.layers[document.layers.length - 1].id : null;
    }
    this.light = Math.min(this.light, Math.max(0, document.lights.length - 1));
    await this._show(document);
    this.render();
  }

  /** Show `document` in the viewer, fetching the images it names that are not shown yet.
   *  @param {any} document */
  async _show(document) {
    const shown = this.viewer.images || new Map();
    /** @type {Map<string, Uint8Array>} */
    const fresh = new Map();
    for (const layer of document.layers) {
      for (const [kind, key] of Object.entries(layer.channels)) {
        if (!shown.has(/** @type {string} */ (key)) && !fresh.has(/** @type {string} */ (key))) {
          const blob = await this.client.channel(this.id, layer.id, kind);
          fresh.set(/** @type {string} */ (key), new Uint8Array(await blob.arrayBuffer()));
        }
      }
    }
    for (const which of /** @type {const} */ (['background', 'environment'])) {
      const key = document[which].image;
      if (key && !shown.has(key)) {
        const blob = await this.client.backdropImage(this.id, which);
        fresh.set(key, new Uint8Array(await blob.arrayBuffer()));
      }
    }
    this.viewer.update(document, fresh);
  }

  /** A control's value shown live (nothing sent): the viewer relights at its real-time level.
   *  @param {any} document */
  _preview(document) {
    this.live = document;
    if (this.liveFrame) return;
    this.liveFrame = requestAnimationFrame(() => {
      this.liveFrame = 0;
      try {
        this.viewer.update(this.live);
      } catch (error) {
        this._status(said(error), true);
      }
    });
  }

  /**
   * Show a 2-complex layer with `complex` at once (a drag of its points or corner vectors):
   * its channels rasterised in the page (complex_live.js, as the server will when the drag
   * is saved) at the layer's image size, at most once per animation frame; supersampled
   * as the server does (5²) while that takes at most 25 ms, less past it.
   * @param {string} layerId @param {any} complex the stored form, edited
   */
  _previewComplex(layerId, complex) {
    this.liveComplex = { layerId, complex };
    clearTimeout(this.liveRefine);
    this.liveRefine = 0;
    this.liveSettled = false;
    if (this.liveComplexFrame) return;
    this.liveComplexFrame = requestAnimationFrame(() => {
      this.liveComplexFrame = 0;
      const live = this.liveComplex;
      if (!live) return;
      try {
        const document = structuredClone(this.document);
        const layer = layerOf(document, live.layerId);
        const image = this.viewer.images?.get(layer.channels.shape);
        if (!image) return;
        const start = performance.now();
        const samples = this.liveSupersample;
        const { shape, depth } = rasterisedChannels(live.complex, image.cols, image.rows, samples);
        this.liveRasterMs = performance.now() - start;
        // the server's 5² samples while they fit a frame's share, fewer past it
        const ms = this.liveRasterMs * 25 / (samples ** 2);
        this.liveSupersample = ms <= 25 ? LIVE_SAMPLES : ms * 9 / 25 <= 40 ? 3 : 1;
        this.liveSettled = samples === LIVE_SAMPLES;
        if (!this.liveSettled) {
          this.liveRefine = window.setTimeout(() => {
            this.liveRefine = 0;
            this.liveSupersample = LIVE_SAMPLES;
            this._previewComplex(live.layerId, live.complex);
          }, LIVE_REST_MS);
        }
        layer.complex = live.complex;
        layer.channels = { ...layer.channels, shape: 'live:shape', depth: 'live:depth' };
        this.viewer.update(document, new Map([['live:shape', shape], ['live:depth', depth]]));
      } catch (error) {
        this._status(`This shape cannot be shown: ${said(error)}`, true);
      }
    });
  }

  undo() {
    return this._replay('undo');
  }

  redo() {
    return this._replay('redo');
  }

  /** Send the op of the change undo (or redo) would take, after the writes before it.
   *  @param {'undo' | 'redo'} way */
  _replay(way) {
    this.queue = this.queue.then(async () => {
      const change = way === 'undo' ? this.history.nextUndo : this.history.nextRedo;
      if (!change) return;
      const op = way === 'undo' ? change.undo : change.redo;
      try {
        this.etag = await applyOp(this.client, this.id, op, this.etag);
        await (way === 'undo' ? this.history.undone() : this.history.redone());
        await this._refresh();
        this._status(`${way === 'undo' ? 'Undone' : 'Redone'}: ${change.label}.`);
      } catch (error) {
        this._failed(error, `${way === 'undo' ? 'Undo' : 'Redo'} ${change.label}`, op, way);
      }
    });
    return this.queue;
  }

  _showConflict() {
    const pending = /** @type {{label: string, op: Op, source: string}} */ (this.pending);
    const { doc } = this;
    this.conflict.hidden = false;
    this.conflict.replaceChildren(
      h(doc, 'p', {}, [h(doc, 'strong', { text: 'This document was changed elsewhere' }),
        ` (in another tab or by another client) after this page loaded it. Your change "${pending.label}" was not saved; it is kept here. The page now shows the newer version.`]),
      h(doc, 'p', { class: 'row' }, [
        h(doc, 'button', { type: 'button', id: 'reapply', onclick: () => this._reapply() }, ['Re-apply my change']),
        h(doc, 'button', { type: 'button', id: 'discard', onclick: () => { this.pending = null; this.conflict.hidden = true; } }, ['Discard my change']),
      ]),
    );
    this._refresh().catch((error) => this._status(said(error), true));
    this._status(`Not saved: "${pending.label}" — the document changed elsewhere.`, true);
  }

  _reapply() {
    const pending = this.pending;
    if (!pending) return Promise.resolve();
    this.pending = null;
    this.conflict.hidden = true;
    return this.queue.then(() => this._edit(pending.label, pending.op, pending.source));
  }

  /** @param {string} source @param {string} message */
  _showError(source, message) {
    const slot = this.doc.getElementById(`${source}-error`);
    if (slot) slot.textContent = message;
  }

  /** @param {string} source */
  _clearError(source) {
    const slot = this.doc.getElementById(`${source}-error`);
    if (slot) slot.textContent = '';
  }

  // ----- layers -----

  /**
   * A new layer from an image file (inflated by the server: the artwork alone).
   * @param {Blob} file
   */
  async addImage(file) {
    const progress = /** @type {HTMLProgressElement} */ (this.doc.getElementById('upload-progress'));
    let png;
    try {
      png = await asPng(this.doc, file);
    } catch (error) {
      this._showError('add-image', said(error));
      this._status(`Not added: ${said(error)}`, true);
      return;
    }
    const name = (/** @type {any} */ (file).name || 'Layer').replace(/\.[a-z0-9]+$/i, '').slice(0, 200);
    const id = `l${Date.now().toString(36)}${Math.floor(Math.random() * 1e6).toString(36)}`;
    // centred on the canvas (the API places a new layer at the top-left corner)
    const { width, height } = await pngSize(png);
    const placement = { x: (this.document.canvas.width - width) / 2, y: (this.document.canvas.height - height) / 2,
      scale: 1, rotation_deg: 0, flip_x: false, flip_y: false };
    const layer = { id, name, placement };
    progress.hidden = false;
    progress.value = 0;
    await this._edit(`Add layer ${name}`, { kind: 'addLayer', layer, index: -1, files: { artwork: png } }, 'add-image', {
      transfer: { onProgress: ({ loaded, total }) => { progress.max = total || 1; progress.value = loaded; } },
    });
    progress.hidden = true;
    if (this.document.layers.some((/** @type {any} */ l) => l.id === id)) {
      this.layer = id;
      this.render();
    }
  }

  /** "Add a shape": a new layer whose geometry is a 2-complex (grid, polygon, toroid). */
  _addShapeControl() {
    const { doc } = this;
    const kind = /** @type {HTMLSelectElement} */ (h(doc, 'select', { id: 'shape-kind' }, [
      h(doc, 'option', { value: 'grid' }, ['Patch grid (2 × 2)']),
      h(doc, 'option', { value: 'polygon' }, ['Polygon (6 sides)']),
      h(doc, 'option', { value: 'toroid' }, ['Ring (8 segments)'])]));
    const add = async () => {
      const { width: w, height: hh } = this.document.canvas;
      const r = Math.min(w, hh) * 0.35;
      /** @type {Object<string, Object<string, number>>} */
      const args = {
        grid: { x: w / 2 - r, y: hh / 2 - r, width: 2 * r, height: 2 * r, cols: 2, rows: 2 },
        polygon: { cx: w / 2, cy: hh / 2, radius: r, sides: 6 },
        toroid: { cx: w / 2, cy: hh / 2, r_outer: r, r_inner: r * 0.5, segments: 8 },
      };
      try {
        const complex = await this.client.makeComplex(kind.value, args[kind.value]);
        const id = `c${Date.now().toString(36)}${Math.floor(Math.random() * 1e6).toString(36)}`;
        const name = kind.selectedOptions[0].textContent?.replace(/ \(.*\)$/, '') || 'Shape';
        await this._edit(`Add the shape ${name}`, { kind: 'addComplexLayer', layer: { id, name }, index: -1, complex }, 'add-shape');
        if (this.document.layers.some((/** @type {any} */ l) => l.id === id)) this.select(id);
      } catch (error) {
        this._showError('add-shape', said(error));
      }
    };
    return h(doc, 'div', { class: 'control' }, [
      h(doc, 'label', { for: 'shape-kind' }, ['Or model a shape (a 2-complex of patches)']),
      h(doc, 'p', { class: 'row' }, [kind, h(doc, 'button', { type: 'button', id: 'add-shape', onclick: add }, ['Add the shape'])]),
      h(doc, 'p', { class: 'error', id: 'add-shape-error', role: 'alert' }),
    ]);
  }

  /**
   * Pick face `f` (the one the Face box shows); with `add`, it joins the faces picked
   * before, or leaves them if it was one.
   * @param {number} f @param {boolean} add
   */
  pickFace(f, add) {
    const group = new Set(add ? [this.modelFace, ...this.modelGroup] : []);
    if (add && group.has(f) && group.size > 1) {
      group.delete(f);
      this.modelFace = [...group][0];
    } else {
      group.add(f);
      this.modelFace = f;
    }
    group.delete(this.modelFace);
    this.modelGroup = [...group].sort((a, b) => a - b);
  }

  /** The picked faces (Face box first) that a complex of `count` faces has. @param {number} count */
  pickedFaces(count) {
    return [this.modelFace, ...this.modelGroup].filter((f) => f >= 0 && f < count);
  }

  /** The selected layer's 2-complex with every corner resolved (for its handles), fetched
   *  once per version. */
  async _resolve() {
    const layer = this.layer ? this.document.layers.find((/** @type {any} */ l) => l.id === this.layer) : null;
    if (!layer || !layer.complex) {
      this.resolved = null;
      return;
    }
    const key = `${layer.id}@${this.document.version}`;
    if (this.resolved && this.resolved.key === key) return;
    const complex = await this.client.complex(this.id, layer.id, true);
    this.resolved = { key, layer: layer.id, complex };
    this._drawHandles();
  }

  renderModel() {
    const { doc } = this;
    const layer = this.layer ? this.document.layers.find((/** @type {any} */ l) => l.id === this.layer) : null;
    if (!layer || !layer.complex) return null;
    const c = layer.complex;
    const face = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'number', id: 'model-face', min: '0', max: String(c.faces.length - 1), step: '1', value: String(Math.min(this.modelFace || 0, c.faces.length - 1)) }));
    const edge = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'number', id: 'model-edge', min: '0', max: String(c.edges.length - 1), step: '1', value: String(Math.min(this.modelEdge || 0, c.edges.length - 1)) }));
    face.addEventListener('change', () => { this.modelFace = Number(face.value); this.modelGroup = []; this._drawHandles(); });
    edge.addEventListener('change', () => { this.modelEdge = Number(edge.value); });
    const run = (/** @type {string} */ operation, /** @type {string} */ label, /** @type {() => any} */ args) => h(doc, 'button', {
      type: 'button', id: `op-${operation}`,
      onclick: () => this._edit(`${label} (${layer.name || layer.id})`, { kind: 'complexOperation', layer: layer.id, operation, args: args() }, 'model'),
    }, [label]);
    const f = () => Number(face.value);
    const group = this.pickedFaces(c.faces.length);
    const e = () => Number(edge.value);
    return this._section('model', 'Model (2-complex)', [
      h(doc, 'p', { class: 'note', text: `${c.faces.length} faces, ${c.edges.length} edges, ${c.points.length} points. On the canvas: click a face or an edge to pick it (outlined; Shift-click adds faces to extrude or wrinkle together), drag a point to move it (Shift: up and down in depth), drag a corner's arrow to turn its field vector; the relit shape follows the pointer.` }),
      h(doc, 'div', { class: 'row' }, [h(doc, 'label', { for: 'model-face' }, ['Face']), face, h(doc, 'label', { for: 'model-edge' }, ['Edge']), edge]),
      h(doc, 'p', { class: 'row' }, [
        run('split-face', 'Split face', () => ({ face: f() })),
        run('split-edge', 'Split edge', () => ({ edge: e() })),
        run('remove-quad', 'Remove face', () => ({ face: f() })),
        run('insert-quad', 'Add a quad on the edge', () => ({ edge: e(), distance: Math.max(4, this.document.canvas.width / 8) })),
        run('insert-handle', 'Insert a handle on the edge', () => ({ edge: e(), offset: [this.document.canvas.width / 8, -this.document.canvas.height / 8, 0] })),
        run('extrude', group.length > 1 ? `Extrude the ${group.length} faces` : 'Extrude the face', () => ({ faces: this.pickedFaces(c.faces.length), offset: [0, 0, 4] })),
        run('wrinkle', group.length > 1 ? `Wrinkle the ${group.length} faces` : 'Wrinkle the face', () => ({ faces: this.pickedFaces(c.faces.length), amplitude: 3, waves: 2 })),
      ]),
      h(doc, 'p', { class: 'error', id: 'model-error', role: 'alert' }),
    ]);
  }

  /** @param {string} layerId */
  select(layerId) {
    this.layer = layerId;
    this.preview = null;
    this.render();
    this.renderShape();
  }

  /** @param {string} layerId @param {number} delta +1 toward the front */
  move(layerId, delta) {
    const order = this.document.layers.map((/** @type {any} */ l) => l.id);
    const at = order.indexOf(layerId);
    const to = Math.max(0, Math.min(order.length - 1, at + delta));
    if (to === at) return Promise.resolve();
    order.splice(at, 1);
    order.splice(to, 0, layerId);
    return this._edit('Reorder the layers', { kind: 'order', order }, 'layers');
  }

  renderLayers() {
    const { doc } = this;
    const list = h(doc, 'ol', { id: 'layer-list', class: 'layers', 'aria-label': 'Layers, front first' });
    const layers = [...this.document.layers].reverse(); // front first, as paint programs list them
    for (const layer of layers) {
      const selected = layer.id === this.layer;
      const item = h(doc, 'li', { class: selected ? 'layer selected' : 'layer', draggable: 'true', dataset: { layer: layer.id } }, [
        h(doc, 'input', { type: 'checkbox', checked: layer.visible, 'aria-label': `Show ${layer.name || layer.id}`,
          onchange: (/** @type {Event} */ e) => this._edit(`${/** @type {HTMLInputElement} */ (e.target).checked ? 'Show' : 'Hide'} ${layer.name || layer.id}`,
            { kind: 'patchLayer', layer: layer.id, patch: { visible: /** @type {HTMLInputElement} */ (e.target).checked } }, 'layers') }),
        h(doc, 'button', { type: 'button', class: 'pick', 'aria-pressed': String(selected), onclick: () => this.select(layer.id) }, [layer.name || layer.id]),
        h(doc, 'button', { type: 'button', class: 'icon', 'aria-label': `Move ${layer.name || layer.id} forward`, title: 'Forward', onclick: () => this.move(layer.id, +1) }, ['↑']),
        h(doc, 'button', { type: 'button', class: 'icon', 'aria-label': `Move ${layer.name || layer.id} back`, title: 'Back', onclick: () => this.move(layer.id, -1) }, ['↓']),
        h(doc, 'button', { type: 'button', class: 'icon danger', 'aria-label': `Delete ${layer.name || layer.id}`, title: 'Delete',
          onclick: () => { if (this.doc.defaultView?.confirm(`Delete the layer "${layer.name || layer.id}"? (Undo brings it back.)`)) this._edit(`Delete ${layer.name || layer.id}`, { kind: 'deleteLayer', layer: layer.id }, 'layers'); } }, ['✕']),
      ]);
      item.addEventListener('dragstart', (event) => event.dataTransfer?.setData('text/x-mock3d-layer', layer.id));
      item.addEventListener('dragover', (event) => event.preventDefault());
      item.addEventListener('drop', (event) => {
        event.preventDefault();
        event.stopPropagation();
        const moved = event.dataTransfer?.getData('text/x-mock3d-layer');
        if (!moved || moved === layer.id) return;
        const order = this.document.layers.map((/** @type {any} */ l) => l.id).filter((/** @type {string} */ l) => l !== moved);
        order.splice(order.indexOf(layer.id) + 1, 0, moved);
        this._edit('Reorder the layers', { kind: 'order', order }, 'layers');
      });
      item.addEventListener('keydown', (event) => {
        if (event.altKey && (event.key === 'ArrowUp' || event.key === 'ArrowDown')) {
          event.preventDefault();
          this.move(layer.id, event.key === 'ArrowUp' ? +1 : -1);
        }
      });
      list.append(item);
    }
    const picker = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'file', id: 'add-image', accept: IMAGE_TYPES,
      onchange: () => { const f = picker.files?.[0]; if (f) this.addImage(f); picker.value = ''; } }));
    return this._section('layers', 'Layers', [
      layers.length ? list : h(doc, 'p', { class: 'note', text: 'No layers yet: add an image (it is inflated into a shape by default).' }),
      h(doc, 'p', { class: 'note', text: 'Alt+↑/↓ on a layer moves it; drag layers to reorder.' }),
      h(doc, 'label', { for: 'add-image', class: 'file' }, ['Add an image as a layer']), picker,
      this._addShapeControl(),
      h(doc, 'progress', { id: 'upload-progress', hidden: true, 'aria-label': 'Upload progress' }),
      h(doc, 'p', { class: 'error', id: 'add-image-error', role: 'alert' }),
      h(doc, 'p', { class: 'error', id: 'layers-error', role: 'alert' }),
    ]);
  }

  // ----- placement and material -----

  /**
   * A labelled slider with a number box: `live` shows a value while it is dragged or typed,
   * `save` keeps it when released.
   * @param {string} idBase @param {string} label @param {number} value @param {[number, number, number]} range
   * @param {{unit?: string, help?: string, digits?: number, live: (v: number) => void, save: (v: number) => void}} how
   */
  _slider(idBase, label, value, range, how) {
    const { doc } = this;
    const [lo, hi, step] = range;
    const { unit = '', help = '', digits } = how;
    const shown = digits === undefined ? value : Math.round(value * 10 ** digits) / 10 ** digits;
    const slider = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'range', id: `${idBase}-range`, min: String(lo), max: String(hi), step: String(step), value: String(value), 'aria-label': `${label} slider` }));
    const box = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'number', id: idBase, step: String(step), value: String(shown), 'aria-describedby': help ? `${idBase}-help` : null }));
    const live = (/** @type {number} */ v) => { if (Number.isFinite(v)) how.live(v); };
    slider.addEventListener('input', () => { box.value = slider.value; live(Number(slider.value)); });
    slider.addEventListener('change', () => how.save(Number(slider.value)));
    box.addEventListener('input', () => { if (box.value !== '') { slider.value = box.value; live(Number(box.value)); } });
    box.addEventListener('change', () => {
      if (box.value === '' || !Number.isFinite(Number(box.value))) {
        this._showError(idBase, `${label} needs a number`);
        return;
      }
      how.save(Number(box.value));
    });
    return h(doc, 'div', { class: 'control number' }, [
      h(doc, 'label', { for: idBase }, [label, unit ? h(doc, 'span', { class: 'unit', text: ` (${unit})` }) : null]),
      h(doc, 'div', { class: 'pair' }, [slider, box]),
      help ? h(doc, 'p', { class: 'help', id: `${idBase}-help`, text: help }) : null,
      h(doc, 'p', { class: 'error', id: `${idBase}-error`, role: 'alert' }),
    ]);
  }

  /**
   * A labelled number control of a field of the selected layer.
   * @param {string} idBase @param {string} label @param {number} value @param {[number, number, number]} range
   * @param {(v: number) => any} patchOf the layer patch for a value @param {string} [unit] @param {string} [help]
   */
  _number(idBase, label, value, range, patchOf, unit = '', help = '') {
    const layerId = /** @type {string} */ (this.layer);
    return this._slider(idBase, label, value, range, {
      unit, help,
      live: (v) => this._preview(this._withLayer(layerId, patchOf(v))),
      save: (v) => this._edit(`Set ${label.toLowerCase()}`, { kind: 'patchLayer', layer: layerId, patch: patchOf(v) }, idBase),
    });
  }

  /** The document with a layer patched (for live previews). @param {string} layerId @param {any} patch */
  _withLayer(layerId, patch) {
    const document = structuredClone(this.document);
    document.layers = document.layers.map((/** @type {any} */ l) => (l.id === layerId ? merged(l, patch) : l));
    return document;
  }

  renderPlacement() {
    const { doc } = this;
    const layer = this.layer ? layerOf(this.document, this.layer) : null;
    if (!layer) return this._section('placement', 'Layer', [h(doc, 'p', { class: 'note', text: 'Select a layer.' })]);
    const p = layer.placement;
    const w = this.document.canvas.width;
    const flip = (/** @type {'flip_x' | 'flip_y'} */ axis, /** @type {string} */ label) => h(doc, 'button', {
      type: 'button', id: `place-${axis}`, 'aria-pressed': String(p[axis]),
      onclick: () => this._edit(label, { kind: 'patchLayer', layer: layer.id, patch: { placement: { [axis]: !p[axis] } } }, 'placement'),
    }, [label]);
    const name = /** @type {HTMLInputElement} */ (h(doc, 'input', { id: 'layer-name', value: layer.name, maxlength: '200', autocomplete: 'off' }));
    name.addEventListener('change', () => this._edit(`Rename ${layer.name || layer.id} to ${name.value}`, { kind: 'patchLayer', layer: layer.id, patch: { name: name.value } }, 'layer-name'));
    return this._section('placement', 'Layer', [
      h(doc, 'div', { class: 'control' }, [h(doc, 'label', { for: 'layer-name' }, ['Name']), name,
        h(doc, 'p', { class: 'error', id: 'layer-name-error', role: 'alert' })]),
      this._number('place-x', 'X', p.x, [-w, w, 1], (v) => ({ placement: { x: v } }), 'px'),
      this._number('place-y', 'Y', p.y, [-this.document.canvas.height, this.document.canvas.height, 1], (v) => ({ placement: { y: v } }), 'px'),
      this._number('place-scale', 'Scale', p.scale, [0.05, 4, 0.01], (v) => ({ placement: { scale: v } })),
      this._number('place-rotation', 'Rotation', p.rotation_deg, [-180, 180, 1], (v) => ({ placement: { rotation_deg: v } }), '°', 'clockwise on the canvas; the field turns with the layer'),
      h(doc, 'p', { class: 'row' }, [flip('flip_x', 'Flip horizontally'), ' ', flip('flip_y', 'Flip vertically')]),
      this._number('place-z', 'Base depth', layer.z, [-200, 200, 0.5], (v) => ({ z: v }), 'px', 'how far in front of the canvas the layer sits'),
      this._number('place-tilt-x', 'Tilt across', layer.tilt[0], [-1, 1, 0.01], (v) => ({ tilt: [v, layer.tilt[1]] }), '', 'depth change per pixel to the right'),
      this._number('place-tilt-y', 'Tilt down', layer.tilt[1], [-1, 1, 0.01], (v) => ({ tilt: [layer.tilt[0], v] }), '', 'depth change per pixel downward'),
      h(doc, 'p', { class: 'error', id: 'placement-error', role: 'alert' }),
    ]);
  }

  renderMaterial() {
    const { doc } = this;
    const layer = this.layer ? layerOf(this.document, this.layer) : null;
    if (!layer) return this._section('material', 'Material', [h(doc, 'p', { class: 'note', text: 'Select a layer.' })]);
    const m = layer.material;
    const controls = MATERIAL.map(([key, c]) => {
      const idBase = `mat-${key}`;
      const patchOf = (/** @type {any} */ v) => ({ material: { [key]: v } });
      if (c.kind === 'number' || c.kind === 'integer') {
        return this._number(idBase, c.label, m[key], /** @type {[number, number, number]} */ (c.range), patchOf, c.unit || '', c.help);
      }
      return this._choice(idBase, c, m[key], (v) => this._edit(`Set ${c.label.toLowerCase()}`, { kind: 'patchLayer', layer: layer.id, patch: patchOf(v) }, idBase),
        (v) => this._preview(this._withLayer(layer.id, patchOf(v))));
    });
    return this._section('material', 'Material', [...controls, this._presets(layer)]);
  }

  /**
   * A checkbox, select or colour control. @param {string} idBase
   * @param {import('./labels.js').Control} c @param {any} value
   * @param {(v: any) => void} save @param {(v: any) => void} live
   */
  _choice(idBase, c, value, save, live) {
    const { doc } = this;
    /** @type {HTMLInputElement | HTMLSelectElement} */
    let input;
    if (c.kind === 'boolean') {
      input = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'checkbox', id: idBase, checked: Boolean(value), 'aria-describedby': `${idBase}-help` }));
      input.addEventListener('change', () => save(/** @type {HTMLInputElement} */ (input).checked));
    } else if (c.kind === 'colour') {
      input = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'color', id: idBase, value: hexOf(value), 'aria-describedby': `${idBase}-help` }));
      input.addEventListener('input', () => live(rgbOf(/** @type {HTMLInputElement} */ (input).value)));
      input.addEventListener('change', () => save(rgbOf(/** @type {HTMLInputElement} */ (input).value)));
    } else {
      input = /** @type {HTMLSelectElement} */ (h(doc, 'select', { id: idBase, 'aria-describedby': `${idBase}-help` },
        (c.choices || []).map(([v, text]) => h(doc, 'option', { value: v, selected: v === value }, [text]))));
      input.addEventListener('change', () => save(/** @type {HTMLSelectElement} */ (input).value));
    }
    return h(doc, 'div', { class: `control ${c.kind}` }, [
      h(doc, 'label', { for: idBase }, [c.label]), input,
      h(doc, 'p', { class: 'help', id: `${idBase}-help`, text: c.help }),
      h(doc, 'p', { class: 'error', id: `${idBase}-error`, role: 'alert' }),
    ]);
  }

  /** Material presets: kept in this browser, applied to the selected layer, shared as JSON.
   *  @param {any} layer */
  _presets(layer) {
    const { doc } = this;
    /** @type {Object<string, any>} */
    const presets = JSON.parse(localStorage.getItem(PRESETS_KEY) || '{}');
    const select = /** @type {HTMLSelectElement} */ (h(doc, 'select', { id: 'preset' }, [
      h(doc, 'option', { value: '' }, ['Choose a preset…']),
      ...Object.keys(presets).sort().map((name) => h(doc, 'option', { value: name }, [name]))]));
    const importer = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'file', id: 'preset-file', accept: 'application/json,.json' }));
    const keep = (/** @type {Object<string, any>} */ all) => { localStorage.setItem(PRESETS_KEY, JSON.stringify(all)); this.render(); };
    importer.addEventListener('change', async () => {
      const file = importer.files?.[0];
      if (!file) return;
      try {
        const parsed = JSON.parse(await file.text());
        if (!parsed || parsed.format !== 'mock3d-material' || typeof parsed.material !== 'object') {
          throw new Error('not a mock3d material preset (expected {"format": "mock3d-material", "name", "material"})');
        }
        keep({ ...presets, [String(parsed.name || file.name)]: parsed.material });
      } catch (error) {
        this._showError('preset', `${file.name}: ${said(error)}`);
      }
    });
    return h(doc, 'fieldset', { class: 'presets' }, [
      h(doc, 'legend', { text: 'Presets' }),
      h(doc, 'label', { for: 'preset' }, ['Preset']), select,
      h(doc, 'p', { class: 'row' }, [
        h(doc, 'button', { type: 'button', id: 'preset-apply', onclick: () => {
          const chosen = presets[select.value];
          if (chosen) this._edit(`Apply preset ${select.value}`, { kind: 'patchLayer', layer: layer.id, patch: { material: chosen } }, 'preset');
        } }, ['Apply']),
        h(doc, 'button', { type: 'button', id: 'preset-save', onclick: () => {
          const name = this.doc.defaultView?.prompt('Name of the preset:', layer.name || 'My material');
          if (name) keep({ ...presets, [name]: structuredClone(layer.material) });
        } }, ['Save the current material']),
        h(doc, 'button', { type: 'button', id: 'preset-export', onclick: () => {
          const name = select.value || layer.name || 'material';
          const material = presets[select.value] || layer.material;
          download(doc, new Blob([JSON.stringify({ format: 'mock3d-material', version: 1, name, material }, null, 2)], { type: 'application/json' }), `${name}.mock3d-material.json`);
        } }, ['Download as JSON']),
      ]),
      h(doc, 'label', { for: 'preset-file' }, ['Load a preset file']), importer,
      h(doc, 'p', { class: 'error', id: 'preset-error', role: 'alert' }),
    ]);
  }

  // ----- shape: builders and channels -----

  renderShape() {
    const section = this.doc.getElementById('section-shape');
    const fresh = this._shapeSection();
    if (section) section.replaceWith(fresh);
    return fresh;
  }

  _shapeSection() {
    const { doc } = this;
    const layer = this.layer ? this.document && this.document.layers.find((/** @type {any} */ l) => l.id === this.layer) : null;
    if (!layer) return this._section('shape', 'Shape', [h(doc, 'p', { class: 'note', text: 'Select a layer.' })]);
    const usable = this.builderList.filter((b) => b.at_least <= 1 && b.gives.includes('shape'));
    const select = /** @type {HTMLSelectElement} */ (h(doc, 'select', { id: 'builder', 'aria-describedby': 'builder-help' },
      usable.map((b) => h(doc, 'option', { value: b.name, selected: b.name === (this.preview?.builder || 'inflate') }, [b.name]))));
    const formSlot = h(doc, 'div', { id: 'builder-form' });
    const help = h(doc, 'p', { class: 'help', id: 'builder-help' });
    /** @type {ReturnType<typeof renderForm> | null} */
    let form = null;
    /** @type {import('./schema_form.js').Field[]} */
    let fields = [];
    const showForm = () => {
      const builder = usable.find((b) => b.name === select.value);
      help.textContent = builder ? builder.summary : '';
      fields = builder ? fieldsOf(builder.params) : [];
      form = builder ? renderForm(doc, fields, {}, { idPrefix: 'param-' }) : null;
      formSlot.replaceChildren(...(form ? [form.element] : []));
    };
    select.addEventListener('change', showForm);
    const source = layer.channels.albedo ? 'albedo' : layer.channels.light ? 'light' : 'shape';
    const progress = /** @type {HTMLProgressElement} */ (h(doc, 'progress', { id: 'build-progress', hidden: true, 'aria-label': 'Build progress' }));
    const buildButton = h(doc, 'button', { type: 'button', id: 'build-preview', onclick: () => form && this.buildPreview(select.value, source, form, fields, progress) }, ['Preview']);
    const keepButton = h(doc, 'button', { type: 'button', id: 'build-keep', disabled: !this.preview, onclick: () => this.keepPreview() }, ['Keep']);
    const cancelButton = h(doc, 'button', { type: 'button', id: 'build-cancel', onclick: () => this.cancelPreview() }, ['Cancel']);
    const channelRows = CHANNELS.map((kind) => {
      const input = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'file', id: `channel-${kind}`, accept: IMAGE_TYPES }));
      input.addEventListener('change', async () => {
        const file = input.files?.[0];
        input.value = '';
        if (!file) return;
        try {
          const png = await asPng(doc, file);
          await this._edit(`Replace the ${kind} channel`, { kind: 'channels', layer: layer.id, files: { [kind]: png }, remove: [] }, `channel-${kind}`, { transfer: { onProgress: ({ loaded, total }) => { progress.hidden = false; progress.max = total || 1; progress.value = loaded; } } });
        } catch (error) {
          this._showError(`channel-${kind}`, said(error));
        } finally {
          progress.hidden = true;
        }
      });
      return h(doc, 'li', {}, [
        h(doc, 'label', { for: `channel-${kind}` }, [`${kind}${layer.channels[kind] ? ' (set)' : ''}`]), input,
        layer.channels[kind] && kind !== 'shape' ? h(doc, 'button', { type: 'button', class: 'icon danger', 'aria-label': `Remove the ${kind} channel`,
          onclick: () => this._edit(`Remove the ${kind} channel`, { kind: 'channels', layer: layer.id, files: {}, remove: [kind] }, `channel-${kind}`) }, ['✕']) : null,
        h(doc, 'p', { class: 'error', id: `channel-${kind}-error`, role: 'alert' }),
      ]);
    });
    const section = this._section('shape', 'Shape', [
      h(doc, 'label', { for: 'builder' }, ['Build the shape map with']), select, help, formSlot,
      h(doc, 'p', { class: 'note', text: `From the layer's ${source} image.` }),
      h(doc, 'p', { class: 'row' }, [buildButton, ' ', keepButton, ' ', cancelButton]), progress,
      h(doc, 'p', { class: 'error', id: 'build-error', role: 'alert' }),
      h(doc, 'details', { class: 'channels' }, [h(doc, 'summary', { text: 'Channels: upload or replace' }), h(doc, 'ul', {}, channelRows)]),
    ]);
    if (usable.length) queueMicrotask(showForm);
    return section;
  }

  /**
   * Build a shape map from the layer's image and show it in place (nothing stored).
   * @param {string} builder @param {string} source the channel kind the image comes from
   * @param {ReturnType<typeof renderForm>} form @param {import('./schema_form.js').Field[]} fields
   * @param {HTMLProgressElement} progress
   */
  async buildPreview(builder, source, form, fields, progress) {
    const layer = layerOf(this.document, /** @type {string} */ (this.layer));
    const { params, errors } = form.values();
    this._clearError('build');
    if (errors && Object.keys(errors).length) {
      form.showErrors(errors);
      this._showError('build', 'Some parameters are out of range (see above).');
      return;
    }
    this.building?.abort();
    const controller = new AbortController();
    this.building = controller;
    progress.hidden = false;
    progress.removeAttribute('value');
    const started = performance.now();
    this._status(`Building the ${builder} shape map…`);
    try {
      const image = await this.client.channel(this.id, layer.id, source);
      const png = await this.client.build(builder, [image], params, {
        signal: controller.signal,
        onProgress: ({ loaded, total }) => {
          if (loaded < total) { progress.max = total; progress.value = loaded; } else progress.removeAttribute('value');
        },
      });
      this.preview = { builder, png, layer: layer.id };
      const bytes = new Uint8Array(await png.arrayBuffer());
      const key = `preview-${layer.id}`;
      const document = this._withLayer(layer.id, { channels: { ...layer.channels, shape: key } });
      document.layers = document.layers.map((/** @type {any} */ l) => (l.id === layer.id ? { ...l, channels: { ...l.channels, shape: key } } : l));
      this.viewer.update(document, new Map([[key, decodePng(bytes, 'the preview')]]));
      const keep = /** @type {HTMLButtonElement} */ (this.doc.getElementById('build-keep'));
      keep.disabled = false;
      this._status(`Preview of ${builder} (${((performance.now() - started) / 1000).toFixed(1)} s): Keep stores it as the layer's shape map, Cancel goes back.`);
    } catch (error) {
      if (error instanceof DOMException && error.name === 'AbortError') {
        this._status('Build cancelled: nothing changed.');
      } else {
        if (error instanceof ApiError) form.showErrors(errorsFrom(error, fields));
        this._showError('build', error instanceof ApiError ? this._fieldMessage(error) : said(error));
        this._status(`The ${builder} build failed: ${said(error)}`, true);
      }
    } finally {
      progress.hidden = true;
      if (this.building === controller) this.building = null;
    }
  }

  keepPreview() {
    const preview = this.preview;
    if (!preview) return Promise.resolve();
    this.preview = null;
    return this._edit(`Build the shape map (${preview.builder})`, { kind: 'channels', layer: preview.layer, files: { shape: preview.png }, remove: [] }, 'build');
  }

  cancelPreview() {
    this.building?.abort();
    if (this.preview) {
      this.preview = null;
      this.viewer.update(this.document);
      this._status('Preview dropped: the stored shape map is shown.');
    }
    const keep = /** @type {HTMLButtonElement | null} */ (this.doc.getElementById('build-keep'));
    if (keep) keep.disabled = true;
  }

  // ----- lights and scene -----

  /** @param {any[]} lights @param {string} label @param {string} source */
  _lights(lights, label, source) {
    return this._edit(label, { kind: 'lights', lights }, source);
  }

  renderLights() {
    const { doc } = this;
    const lights = this.document.lights;
    const w = this.document.canvas.width;
    const hgt = this.document.canvas.height;
    const rows = lights.map((/** @type {any} */ light, /** @type {number} */ i) => {
      const set = (/** @type {any} */ patch, /** @type {string} */ label) => {
        const next = structuredClone(lights);
        next[i] = { ...next[i], ...patch };
        return this._lights(next, label, `light-${i}`);
      };
      const live = (/** @type {any} */ patch) => {
        const document = structuredClone(this.document);
        document.lights[i] = { ...document.lights[i], ...patch };
        this._preview(document);
      };
      const number = (/** @type {string} */ key, /** @type {string} */ label, /** @type {number} */ value, /** @type {[number, number, number]} */ range, /** @type {(v: number) => any} */ patchOf, unit = '') =>
        this._slider(`light-${i}-${key}`, label, value, range, {
          unit, digits: 3,
          live: (v) => live(patchOf(v)),
          save: (v) => set(patchOf(v), `Set light ${i + 1} ${label.toLowerCase()}`),
        });
      const kindSelect = /** @type {HTMLSelectElement} */ (h(doc, 'select', { id: `light-${i}-kind` }, [
        h(doc, 'option', { value: 'point', selected: light.kind === 'point' }, ['Point']),
        h(doc, 'option', { value: 'directional', selected: light.kind === 'directional' }, ['Directional'])]));
      kindSelect.addEventListener('change', () => {
        const next = structuredClone(lights);
        next[i] = kindSelect.value === 'point'
          ? { kind: 'point', position: [w / 2, hgt / 2, Math.max(w, hgt) / 2], color: light.color, intensity: light.intensity, radius_px: 0, decay: 0 }
          : { kind: 'directional', direction: [0.5, -0.5, 0.7071], color: light.color, intensity: light.intensity, angular_radius_deg: 0 };
        this._lights(next, `Make light ${i + 1} ${kindSelect.value}`, `light-${i}`);
      });
      const colour = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'color', id: `light-${i}-color`, value: hexOf(light.color) }));
      colour.addEventListener('input', () => live({ color: rgbOf(colour.value) }));
      colour.addEventListener('change', () => set({ color: rgbOf(colour.value) }, `Set light ${i + 1} colour`));
      const where = light.kind === 'point'
        ? [number('x', 'X', light.position[0], [0, w, 1], (v) => ({ position: [v, light.position[1], light.position[2]] }), 'px'),
          number('y', 'Y', light.position[1], [0, hgt, 1], (v) => ({ position: [light.position[0], v, light.position[2]] }), 'px'),
          number('z', 'Height', light.position[2], [1, 2 * Math.max(w, hgt), 1], (v) => ({ position: [light.position[0], light.position[1], v] }), 'px'),
          number('radius', 'Radius', light.radius_px, [0, Math.max(w, hgt) / 4, 0.5], (v) => ({ radius_px: v }), 'px')]
        : [number('elevation', 'Elevation', Math.asin(Math.min(1, light.direction[2])) * 180 / Math.PI, [1, 90, 1], (v) => {
          const az = Math.atan2(light.direction[1], light.direction[0]);
          const e = v * Math.PI / 180;
          return { direction: [Math.cos(e) * Math.cos(az), Math.cos(e) * Math.sin(az), Math.sin(e)] };
        }, '°'),
        number('azimuth', 'Azimuth', Math.atan2(light.direction[1], light.direction[0]) * 180 / Math.PI, [-180, 180, 1], (v) => {
          const e = Math.asin(Math.min(1, light.direction[2]));
          const az = v * Math.PI / 180;
          return { direction: [Math.cos(e) * Math.cos(az), Math.cos(e) * Math.sin(az), Math.sin(e)] };
        }, '°'),
        number('angular', 'Angular radius', light.angular_radius_deg, [0, 20, 0.1], (v) => ({ angular_radius_deg: v }), '°')];
      return h(doc, 'fieldset', { class: i === this.light ? 'light selected' : 'light' }, [
        h(doc, 'legend', {}, [h(doc, 'button', { type: 'button', class: 'pick', 'aria-pressed': String(i === this.light), onclick: () => { this.light = i; this._drawHandles(); this.render(); } }, [`Light ${i + 1}`])]),
        h(doc, 'label', { for: `light-${i}-kind` }, ['Kind']), kindSelect,
        h(doc, 'label', { for: `light-${i}-color` }, ['Colour']), colour,
        number('intensity', 'Intensity', light.intensity, [0, 4, 0.01], (v) => ({ intensity: v })),
        ...where,
        h(doc, 'button', { type: 'button', class: 'danger', id: `light-${i}-remove`, onclick: () => this._lights(lights.filter((/** @type {any} */ _, /** @type {number} */ k) => k !== i), `Remove light ${i + 1}`, 'lights') }, ['Remove this light']),
        h(doc, 'p', { class: 'error', id: `light-${i}-error`, role: 'alert' }),
      ]);
    });
    const add = (/** @type {string} */ kind) => {
      const light = kind === 'point'
        ? { kind: 'point', position: [w / 3, hgt / 3, Math.max(w, hgt) / 2], color: [1, 1, 1], intensity: 1, radius_px: 0, decay: 0 }
        : { kind: 'directional', direction: [-0.5, -0.5, 0.7071], color: [1, 1, 1], intensity: 1, angular_radius_deg: 0 };
      this.light = lights.length;
      return this._lights([...lights, light], `Add a ${kind} light`, 'lights');
    };
    return this._section('lights', 'Lights', [
      ...rows,
      h(doc, 'p', { class: 'row' }, [
        h(doc, 'button', { type: 'button', id: 'add-point-light', onclick: () => add('point') }, ['Add a point light']), ' ',
        h(doc, 'button', { type: 'button', id: 'add-directional-light', onclick: () => add('directional') }, ['Add a directional light'])]),
      h(doc, 'p', { class: 'error', id: 'lights-error', role: 'alert' }),
    ]);
  }

  renderScene() {
    const { doc } = this;
    const d = this.document;
    const patch = (/** @type {any} */ p, /** @type {string} */ label, /** @type {string} */ source) => this._edit(label, { kind: 'patchDocument', patch: p }, source);
    const controls = RENDER.map(([key, c]) => {
      const idBase = `render-${key}`;
      if (c.kind === 'number') {
        return this._docNumber(idBase, c.label, d.render[key], /** @type {[number, number, number]} */ (c.range), (v) => ({ render: { [key]: v } }), c.help);
      }
      return this._choice(idBase, c, d.render[key], (v) => patch({ render: { [key]: v } }, `Set ${c.label.toLowerCase()}`, idBase), () => {});
    });
    const background = this._choice('scene-background', { label: 'Background colour', help: 'behind every layer', kind: 'colour' }, d.background.color,
      (v) => patch({ background: { color: [...v, d.background.color[3]] } }, 'Set the background colour', 'scene-background'),
      (v) => { const doc2 = structuredClone(d); doc2.background.color = [...v, d.background.color[3]]; this._preview(doc2); });
    const environment = this._choice('scene-environment', { label: 'Environment colour', help: 'what shiny layers reflect', kind: 'colour' }, d.environment.color,
      (v) => patch({ environment: { color: v } }, 'Set the environment colour', 'scene-environment'),
      (v) => { const doc2 = structuredClone(d); doc2.environment.color = v; this._preview(doc2); });
    return this._section('scene', 'Scene', [
      this._docNumber('scene-ambient', 'Ambient light', d.ambient, [0, 1, 0.01], (v) => ({ ambient: v }), 'light from everywhere, without shadows'),
      background, this._backdropImage('background', 'Background image', 'shown behind every layer, stretched to the canvas'),
      environment, this._backdropImage('environment', 'Environment image', 'what shiny layers reflect (a picture of the surroundings)'),
      ...controls,
    ]);
  }

  /** A backdrop's image: pick one (uploaded with progress) or remove it.
   *  @param {'background' | 'environment'} which @param {string} label @param {string} help */
  _backdropImage(which, label, help) {
    const { doc } = this;
    const idBase = `scene-${which}-image`;
    const set = Boolean(this.document[which].image);
    const input = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'file', id: idBase, accept: IMAGE_TYPES, 'aria-describedby': `${idBase}-help` }));
    const progress = /** @type {HTMLProgressElement} */ (h(doc, 'progress', { hidden: true, 'aria-label': `${label} upload` }));
    input.addEventListener('change', async () => {
      const file = input.files?.[0];
      input.value = '';
      if (!file) return;
      try {
        const png = await asPng(doc, file);
        progress.hidden = false;
        await this._edit(`Set the ${label.toLowerCase()}`, { kind: 'backdrop', which, image: png }, idBase,
          { transfer: { onProgress: ({ loaded, total }) => { progress.max = total || 1; progress.value = loaded; } } });
      } catch (error) {
        this._showError(idBase, said(error));
      } finally {
        progress.hidden = true;
      }
    });
    return h(doc, 'div', { class: 'control file' }, [
      h(doc, 'label', { for: idBase }, [`${label}${set ? ' (set)' : ''}`]), input,
      set ? h(doc, 'button', { type: 'button', class: 'danger', id: `${idBase}-remove`,
        onclick: () => this._edit(`Remove the ${label.toLowerCase()}`, { kind: 'backdrop', which, image: null }, idBase) }, ['Remove it']) : null,
      progress,
      h(doc, 'p', { class: 'help', id: `${idBase}-help`, text: help }),
      h(doc, 'p', { class: 'error', id: `${idBase}-error`, role: 'alert' }),
    ]);
  }

  /**
   * A labelled number control of a document field. @param {string} idBase @param {string} label
   * @param {number} value @param {[number, number, number]} range @param {(v: number) => any} patchOf
   * @param {string} help
   */
  _docNumber(idBase, label, value, range, patchOf, help) {
    return this._slider(idBase, label, value, range, {
      help,
      live: (v) => this._preview(merged(this.document, patchOf(v))),
      save: (v) => this._edit(`Set ${label.toLowerCase()}`, { kind: 'patchDocument', patch: patchOf(v) }, idBase),
    });
  }

  renderOut() {
    const { doc } = this;
    const api = `/api/v1/documents/${this.id}`;
    const share = `${location.origin}/d/${this.id}`;
    const width = /** @type {HTMLInputElement} */ (h(doc, 'input', { type: 'number', id: 'png-width', min: '16', max: '2048', step: '1', value: String(Math.min(this.document.canvas.width, 2048)) }));
    const orbitStatus = h(doc, 'span', { id: 'orbit-status', role: 'status' });
    const embed = embedSnippet(doc, location.origin, this.id, this.document.title);
    return this._section('out', 'Share and download', [
      h(doc, 'label', { for: 'share-url' }, ['Share link (read-only; visitors can make an editable copy)']),
      h(doc, 'input', { id: 'share-url', readonly: true, value: share }),
      h(doc, 'p', { class: 'row' }, [
        h(doc, 'button', { type: 'button', id: 'copy-share', onclick: () => navigator.clipboard?.writeText(share).then(() => this._status('Share link copied.'), () => this._status('Copy the link from the box above.')) }, ['Copy the link']),
        ' ', h(doc, 'a', { href: `/d/${this.id}`, target: '_blank', rel: 'noopener' }, ['Open the share page'])]),
      h(doc, 'label', { for: 'embed-code' }, ['Embed: paste this into a page to show the relightable picture there']),
      h(doc, 'textarea', { id: 'embed-code', class: 'code', readonly: true, rows: '5', spellcheck: 'false', text: embed }),
      h(doc, 'p', { class: 'note', text: 'A page on another site also needs this server to allow its origin (MOCK3D_CORS_ORIGINS).' }),
      h(doc, 'ul', { class: 'downloads' }, [
        h(doc, 'li', {}, [h(doc, 'button', { type: 'button', id: 'download-bundle', onclick: async () => download(doc, await this.client.exportBundle(this.id), `${this.id}.mock3d`) }, ['.mock3d bundle'])]),
        h(doc, 'li', {}, [h(doc, 'a', { id: 'download-html', href: `${api}/export.html`, download: `${this.id}.html` }, ['Offline HTML'])]),
        h(doc, 'li', {}, [h(doc, 'label', { for: 'png-width' }, ['PNG width (px) ']), width, ' ',
          h(doc, 'button', { type: 'button', id: 'download-png', onclick: async () => {
            try {
              const response = await fetch(`${api}/render.png?width=${Number(width.value)}`, { headers: this.client.token ? { Authorization: `Bearer ${this.client.token}` } : {} });
              if (!response.ok) throw new Error((await response.json().catch(() => ({}))).detail || `HTTP ${response.status}`);
              download(doc, await response.blob(), `${this.id}-${width.value}.png`);
            } catch (error) { this._showError('png-width', said(error)); }
          } }, ['Download PNG'])]),
        h(doc, 'li', {}, [h(doc, 'button', { type: 'button', id: 'orbit-video', onclick: async () => {
          try {
            const { recordOrbit } = await import('./orbit.js');
            orbitStatus.textContent = 'Recording…';
            const blob = await recordOrbit(this.viewer, { seconds: 4, onProgress: (/** @type {number} */ f) => { orbitStatus.textContent = `Recording ${Math.round(f * 100)} %`; } });
            orbitStatus.textContent = '';
            download(doc, blob, `${this.id}-orbit.webm`);
          } catch (error) { orbitStatus.textContent = said(error); }
        } }, ['Light-orbit video (WebM)']), ' ', orbitStatus]),
      ]),
      h(doc, 'p', { class: 'error', id: 'png-width-error', role: 'alert' }),
    ]);
  }

  // ----- drawing -----

  /** @param {string} key @param {string} title @param {(Node | null)[]} children */
  _section(key, title, children) {
    const { doc } = this;
    return h(doc, 'section', { class: 'group', id: `section-${key}`, 'aria-labelledby': `section-${key}-heading` },
      [h(doc, 'h2', { id: `section-${key}-heading`, text: title }), ...children]);
  }

  render() {
    const d = this.document;
    if (!d) return;
    const focused = /** @type {HTMLElement | null} */ (this.doc.activeElement);
    const focusId = focused && this.panel.contains(focused) ? focused.id : '';
    const openDetails = [...this.panel.querySelectorAll('details[open]')].map((e) => e.closest('section')?.id);
    // what an error slot says stays said through the redraw (a refused edit redraws the stored
    // document), unless another layer is shown: its slots would speak of the one before
    const errorTexts = this.panel.dataset.layer === (this.layer || '')
      ? [...this.panel.querySelectorAll('p.error[id]')].filter((e) => e.textContent).map((e) => [e.id, e.textContent]) : [];
    this.panel.dataset.layer = this.layer || '';
    this.titleInput.value = d.title;
    // the whole canvas in view: as wide as the stage, no taller than the window
    const wrap = /** @type {HTMLElement} */ (this.viewer.parentElement);
    wrap.style.width = `min(100%, calc((100vh - 9rem) * ${d.canvas.width / d.canvas.height}))`;
    this.meta.textContent = `${d.canvas.width}×${d.canvas.height} px · ${d.layers.length} layer${d.layers.length === 1 ? '' : 's'} · version ${d.version}`;
    this.undoButton.disabled = !this.history.nextUndo;
    this.undoButton.title = this.history.nextUndo ? `Undo: ${this.history.nextUndo.label}` : 'Nothing to undo';
    this.redoButton.disabled = !this.history.nextRedo;
    this.redoButton.title = this.history.nextRedo ? `Redo: ${this.history.nextRedo.label}` : 'Nothing to redo';
    const shape = this.doc.getElementById('section-shape');
    const model = this.renderModel();
    this.panel.replaceChildren(this.renderLayers(), ...(model ? [model] : []),
      shape && shape.dataset.layer === this.layer ? shape : this._shapeSection(),
      this.renderPlacement(), this.renderMaterial(), this.renderLights(), this.renderScene(), this.renderOut());
    this._resolve().catch((error) => this._status(`The 2-complex could not be read: ${said(error)}`, true));
    const shapeSection = /** @type {HTMLElement} */ (this.doc.getElementById('section-shape'));
    shapeSection.dataset.layer = this.layer || '';
    for (const id of openDetails) if (id) this.doc.getElementById(id)?.querySelector('details')?.setAttribute('open', '');
    for (const [id, text] of errorTexts) {
      const slot = this.doc.getElementById(/** @type {string} */ (id));
      if (slot && !slot.textContent) slot.textContent = text;
    }
    if (focusId) this.doc.getElementById(focusId)?.focus();
    this._drawHandles();
  }

  _drawHandles() {
    if (!this.document) return;
    layerHandles(this, this.handles);
  }
}

/**
 * The editor of `id` in `doc` (#editor). Without a token for it, says so and offers to paste
 * one or make an editable copy.
 * @param {Document} doc @param {string} id
 */
export async function startEditor(doc, id) {
  const root = /** @type {HTMLElement} */ (doc.getElementById('editor'));
  const token = tokenFor(id);
  if (!token) {
    const input = /** @type {HTMLInputElement} */ (h(doc, 'input', { id: 'paste-token', autocomplete: 'off', spellcheck: 'false' }));
    const error = h(doc, 'p', { class: 'error', id: 'paste-token-error', role: 'alert' });
    root.replaceChildren(h(doc, 'section', { class: 'no-token' }, [
      h(doc, 'h1', { text: 'This browser cannot edit this document' }),
      h(doc, 'p', { text: 'Editing needs the document\'s edit token, which was given once, to whoever created it. It is not stored in this browser.' }),
      h(doc, 'label', { for: 'paste-token' }, ['Paste the edit token']), input,
      h(doc, 'button', { type: 'button', id: 'use-token', onclick: async () => {
        const client = new Client({ token: input.value.trim() });
        try {
          const { document } = await client.getDocument(id);
          // a write against version 0 (none has it) proves the token without writing: the
          // token is checked first (403 for another document's, 401 for none), then the version
          await client.patchDocument(id, { title: document.title }, '"0"');
          error.textContent = 'The server accepted a write it should have refused; nothing was done.';
        } catch (e) {
          if (e instanceof ApiError && e.stale) {
            rememberToken(id, input.value.trim());
            location.reload();
            return;
          }
          error.textContent = e instanceof ApiError && (e.status === 403 || e.status === 401)
            ? 'This is not the edit token of this document.' : said(e);
        }
      } }, ['Use this token']), error,
      h(doc, 'p', {}, [h(doc, 'a', { href: `/d/${id}` }, ['Open the share page instead']), ' (it offers an editable copy of your own).']),
    ]));
    return null;
  }
  const editor = new Editor(doc, root, new Client({ token }), id);
  /** @type {any} */ (globalThis).mock3dEditor = editor; // for tests and the console
  await editor.open();
  return editor;
}
