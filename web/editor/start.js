// @ts-check
// The start page `/` (server/api/templates/start.html holds its markup): "New document"
// (a title and a canvas size, or a picture dropped, pasted or picked: a document of the
// picture's size whose editor makes it the first layer), and the documents this browser
// can edit, each with its thumbnail and open, share page, duplicate and delete; and "Open a
// file": a `.mock3d` bundle, a Photoshop `.psd` or an OpenRaster `.ora` file becomes a new
// document (POST /documents/import, with upload progress and Cancel), then the editor opens.
//
// What a picked or dropped file is, is read from its first bytes (sniffFile), never from its
// name: a PNG, JPEG, WebP or GIF is a picture (a document of its size, the picture handed to
// the editor below); a PSD (`8BPS`) or a zip (an OpenRaster file or a bundle: the server
// tells them apart) is imported; anything else is refused in the page, naming the file.
//
// Which documents: those whose edit token this browser keeps (tokens.js) and those that
// `GET /documents` lists for the browser's own token (every document made here shares it);
// one entry per id. A document listed only by the own token gets that token remembered, so
// that the editor finds it.
//
// The picture's hand-over to the editor: IndexedDB database `mock3d-pending` (version 1),
// object store `images`, key = the new document's id, value
// `{file: Blob, name: string, type: string, width: number, height: number, saved: number}`
// (`saved`: Date.now()). The start page writes it before it opens `/edit/{id}`; the editor
// calls `takePendingImage(id)`, which reads and deletes the entry in one transaction and
// gives a File (or null). Entries older than a day are dropped when the start page opens.
// IndexedDB, not sessionStorage: a picture can be tens of MB, and a Blob is stored as it is.

import { ApiError, Client } from './api.js';
import { forgetToken, knownDocuments, ownToken, rememberToken } from './tokens.js';

export const PENDING_DB = 'mock3d-pending';
export const PENDING_STORE = 'images';
const PENDING_MAX_AGE_MS = 24 * 3600 * 1000;
/** the API's canvas limits (server/scene/model.py Canvas: 1 to MAX_CANVAS_PX a side) */
export const MAX_CANVAS_PX = 8192;
/** the API's title limit (server/api/schemas.py Title) */
export const MAX_TITLE = 500;
const THUMBNAIL_PX = 256;

/** Canvas sizes offered, [label, width, height]. */
export const PRESETS = /** @type {const} */ ([
  ['Square', 512, 512],
  ['Large square', 1024, 1024],
  ['Landscape 4:3', 1024, 768],
  ['Wide 16:9', 1280, 720],
  ['Portrait 4:5', 1080, 1350],
  ['Phone 9:16', 720, 1280],
  ['Poster 2:3', 1024, 1536],
  ['Small square', 256, 256],
]);

/**
 * @typedef {{id: string, title: string, visibility: string, version: number,
 *   canvas: {width: number, height: number}, layers: number, created_at: number,
 *   updated_at: number}} Summary one entry of GET /documents
 * @typedef {{id: string, token: string, summary: Summary | null, problem: string | null}} Entry
 * @typedef {{file: Blob, name: string, type: string, width: number, height: number, saved: number}} Pending
 */

// ----- pure parts -----

/**
 * What is wrong with a canvas size, or null (the API's limits: whole pixels, 1 to 8192).
 * @param {number} width @param {number} height @returns {{field: 'width' | 'height', message: string} | null}
 */
export function sizeProblem(width, height) {
  for (const [field, value] of /** @type {const} */ ([['width', width], ['height', height]])) {
    const name = field === 'width' ? 'Width' : 'Height';
    if (!Number.isFinite(value)) return { field, message: `${name}: type a number of pixels` };
    if (!Number.isInteger(value)) return { field, message: `${name}: a whole number of pixels` };
    if (value < 1 || value > MAX_CANVAS_PX) {
      return { field, message: `${name}: 1 to ${MAX_CANVAS_PX} px (not ${value})` };
    }
  }
  return null;
}

/** Why an image cannot become a canvas of its size, or null. @param {number} width
 *  @param {number} height */
export function imageSizeProblem(width, height) {
  if (width > MAX_CANVAS_PX || height > MAX_CANVAS_PX) {
    return `The image is ${width} × ${height} px; a canvas is at most ${MAX_CANVAS_PX} px a side. ` +
      'Scale it down, or make a canvas of a preset size and add the image in the editor.';
  }
  if (width < 1 || height < 1) return 'The image has no pixels.';
  return null;
}

/**
 * One entry per document: those GET /documents listed for the own token (newest first, as
 * it answers) with their summaries, then those this browser knows only by their own token
 * (to be read one by one).
 * @param {[string, string][]} known (id, token) pairs this browser keeps
 * @param {Summary[]} listed GET /documents for `own`
 * @param {string | null} own the browser's own token
 * @returns {Entry[]}
 */
export function mergeDocuments(known, listed, own) {
  const tokens = new Map(known);
  /** @type {Map<string, Entry>} */
  const entries = new Map();
  for (const summary of listed) {
    if (entries.has(summary.id)) continue;
    entries.set(summary.id, { id: summary.id, token: tokens.get(summary.id) || own || '', summary, problem: null });
  }
  for (const [id, token] of known) {
    if (!entries.has(id)) entries.set(id, { id, token, summary: null, problem: null });
  }
  return [...entries.values()];
}

/** Newest first; entries without a summary last, in their order. @param {Entry[]} entries */
export function newestFirst(entries) {
  return entries.map((entry, i) => ({ entry, i })).sort((a, b) => {
    const ta = a.entry.summary ? a.entry.summary.updated_at : -Infinity;
    const tb = b.entry.summary ? b.entry.summary.updated_at : -Infinity;
    return tb - ta || a.i - b.i;
  }).map(({ entry }) => entry);
}

/** The `width` of a thumbnail render: the canvas fitted in a 256 px box, never enlarged.
 *  @param {{width: number, height: number}} canvas @param {number} [box] */
export function thumbnailWidth(canvas, box = THUMBNAIL_PX) {
  const scale = Math.min(1, box / Math.max(canvas.width, canvas.height));
  return Math.max(1, Math.round(canvas.width * scale));
}

/**
 * "just now", "5 minutes ago", "yesterday", "3 days ago", then the date.
 * @param {number} seconds a Unix time (the API's updated_at) @param {number} now Date.now()
 * @param {string} [locale]
 */
export function age(seconds, now, locale = 'en') {
  const delta = Math.round(now / 1000 - seconds);
  if (delta < 45) return 'just now';
  const words = new Intl.RelativeTimeFormat(locale, { numeric: 'auto' });
  if (delta < 3600) return words.format(-Math.max(1, Math.round(delta / 60)), 'minute');
  if (delta < 86400) return words.format(-Math.round(delta / 3600), 'hour');
  if (delta < 7 * 86400) return words.format(-Math.round(delta / 86400), 'day');
  return new Date(seconds * 1000).toLocaleDateString(locale, { year: 'numeric', month: 'short', day: 'numeric' });
}

/** A document's title for people (never empty). @param {Summary | null} summary */
export function titleOf(summary) {
  return (summary && summary.title.trim()) || 'Untitled';
}

/** The title a duplicate gets. @param {string} title */
export function copyTitle(title) {
  return `${title.trim() || 'Untitled'} (copy)`.slice(0, MAX_TITLE);
}

/** The light a new document starts with: a point light above its upper left, so that a
 *  picture dropped in relights at once. @param {number} width @param {number} height */
export function firstLight(width, height) {
  const round = (/** @type {number} */ v) => Math.round(v * 10) / 10;
  return { kind: 'point', position: [round(0.2 * width), round(0.2 * height), round(0.6 * Math.max(width, height))] };
}

/** A title from a file name ("my cat.final.png" → "my cat.final"). @param {string} name */
export function titleFromFile(name) {
  return name.replace(/\.[A-Za-z0-9]{1,5}$/, '').trim().slice(0, MAX_TITLE);
}

/**
 * @typedef {'png' | 'jpeg' | 'gif' | 'webp' | 'psd' | 'ora' | 'zip'} FileKind
 * @typedef {'picture' | 'import'} Route
 */

/** How many first bytes sniffFile reads (an OpenRaster's `mimetype` member lies in them). */
export const SNIFF_BYTES = 128;
const PICTURES = new Set(['png', 'jpeg', 'gif', 'webp']);

/**
 * What a file is, from its first bytes (at least SNIFF_BYTES of them where it has as many):
 * a picture's magic number, a PSD's `8BPS`, an OpenRaster file (a zip whose first member is
 * `mimetype`, stored, holding `image/openraster`), another zip (a `.mock3d` bundle, for the
 * server to judge), or null.
 * @param {Uint8Array} head @returns {FileKind | null}
 */
export function sniffFile(head) {
  const starts = (/** @type {number[]} */ bytes, at = 0) => bytes.every((b, i) => head[at + i] === b);
  const ascii = (/** @type {string} */ text) => [...text].map((c) => c.charCodeAt(0));
  if (starts([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a])) return 'png';
  if (starts([0xff, 0xd8, 0xff])) return 'jpeg';
  if (starts(ascii('GIF87a')) || starts(ascii('GIF89a'))) return 'gif';
  if (starts(ascii('RIFF')) && starts(ascii('WEBP'), 8)) return 'webp';
  if (starts(ascii('8BPS'))) return 'psd';
  if (!starts([0x50, 0x4b, 0x03, 0x04])) return null;
  // a zip's first local header: method at 8, stored size at 18, name length at 26, extra
  // length at 28, the name at 30, then the extra field and the data
  const u16 = (/** @type {number} */ at) => (head[at] ?? 0) | ((head[at + 1] ?? 0) << 8);
  const name = 30;
  const data = name + u16(26) + u16(28);
  const ora = u16(8) === 0 && u16(26) === 8 && starts(ascii('mimetype'), name) &&
    u16(18) === 16 && starts(ascii('image/openraster'), data);
  return ora ? 'ora' : 'zip';
}

/** Where a file of that kind goes: a picture makes a document of its size, the others are
 *  imported; null: neither. @param {FileKind | null} kind @returns {Route | null} */
export function routeOf(kind) {
  if (!kind) return null;
  return PICTURES.has(kind) ? 'picture' : 'import';
}

/** What is said of a file that is none of those. @param {string} name */
export function unknownFileProblem(name) {
  return `${name ? `“${name}”` : 'This file'} was not opened: it is not a .mock3d bundle, a Photoshop ` +
    '(.psd) or OpenRaster (.ora) file, nor a PNG, JPEG, WebP or GIF picture (its first bytes are ' +
    'none of theirs). Nothing was created.';
}

/** A byte count for people ("900 B", "340 KB", "1.2 MB"). @param {number} bytes */
export function byteSize(bytes) {
  if (bytes < 1000) return `${bytes} B`;
  if (bytes < 1e6) return `${Math.round(bytes / 1e3)} KB`;
  return `${(bytes / 1e6).toFixed(bytes < 1e8 ? 1 : 0)} MB`;
}

/**
 * Call the API as this browser: with its own token, so that a new document shares it, and
 * once more with none when the server does not know that token (401: its data was reset, or
 * another server), so that a new token is issued rather than a dead end.
 * @template T @param {string | null} own the browser's own token (ownToken())
 * @param {(client: Client) => Promise<T>} call @returns {Promise<T>}
 */
export async function asThisBrowser(own, call) {
  try {
    return await call(new Client({ token: own }));
  } catch (error) {
    if (!(own && error instanceof ApiError && error.status === 401)) throw error;
    return call(new Client());
  }
}

// ----- the pending image (IndexedDB) -----

/** @param {IDBFactory} idb @returns {Promise<IDBDatabase>} */
function openPending(idb) {
  return new Promise((resolve, reject) => {
    const request = idb.open(PENDING_DB, 1);
    request.onupgradeneeded = () => {
      if (!request.result.objectStoreNames.contains(PENDING_STORE)) request.result.createObjectStore(PENDING_STORE);
    };
    request.onsuccess = () => resolve(request.result);
    request.onerror = () => reject(request.error || new Error('IndexedDB would not open'));
    request.onblocked = () => reject(new Error('IndexedDB is blocked by another tab'));
  });
}

/**
 * Run `work` in one transaction on the pending store; resolves with what `work` gave once
 * the transaction has completed.
 * @template T @param {IDBTransactionMode} mode @param {(store: IDBObjectStore) => () => T} work
 *   gives a function read on completion @param {IDBFactory} idb @returns {Promise<T>}
 */
async function withPending(mode, work, idb) {
  const db = await openPending(idb);
  try {
    return await new Promise((resolve, reject) => {
      const tx = db.transaction(PENDING_STORE, mode);
      const result = work(tx.objectStore(PENDING_STORE));
      tx.oncomplete = () => resolve(result());
      tx.onerror = () => reject(tx.error || new Error('IndexedDB transaction failed'));
      tx.onabort = () => reject(tx.error || new Error('IndexedDB transaction aborted'));
    });
  } finally {
    db.close();
  }
}

/**
 * Leave an image for the editor of document `id` (see the top of this file).
 * @param {string} id @param {Blob & {name?: string}} file
 * @param {{width: number, height: number}} size @param {IDBFactory} [idb]
 */
export async function putPendingImage(id, file, size, idb = globalThis.indexedDB) {
  /** @type {Pending} */
  const entry = { file, name: file.name || 'image', type: file.type || 'application/octet-stream',
    width: size.width, height: size.height, saved: Date.now() };
  await withPending('readwrite', (store) => {
    store.put(entry, id);
    return () => undefined;
  }, idb);
}

/**
 * The image the start page left for document `id`, as a File (its name and type), removed
 * from the store as it is taken; null when there is none (or no IndexedDB).
 * @param {string} id @param {IDBFactory} [idb] @returns {Promise<File | null>}
 */
export async function takePendingImage(id, idb = globalThis.indexedDB) {
  if (!idb) return null;
  return withPending('readwrite', (store) => {
    /** @type {Pending | null} */
    let found = null;
    const request = store.get(id);
    request.onsuccess = () => {
      found = request.result || null;
      if (found) store.delete(id);
    };
    return () => {
      const entry = /** @type {Pending | null} */ (found);
      if (!entry) return null;
      return entry.file instanceof File && entry.file.name === entry.name
        ? entry.file : new File([entry.file], entry.name, { type: entry.type });
    };
  }, idb);
}

/** Drop hand-overs nobody took (older than a day). @param {IDBFactory} [idb] */
export async function prunePending(idb = globalThis.indexedDB) {
  if (!idb) return;
  const limit = Date.now() - PENDING_MAX_AGE_MS;
  await withPending('readwrite', (store) => {
    const request = store.openCursor();
    request.onsuccess = () => {
      const cursor = request.result;
      if (!cursor) return;
      if (!(cursor.value && cursor.value.saved > limit)) cursor.delete();
      cursor.continue();
    };
    return () => undefined;
  }, idb);
}

// ----- the page -----

/** @param {unknown} error */
function said(error) {
  if (error instanceof ApiError) {
    const named = error.errors.map((e) => e.detail).filter(Boolean);
    return named.length && !error.message.includes(named[0]) ? `${error.message} (${named.join('; ')})` : error.message;
  }
  return String((error && /** @type {any} */ (error).message) || error);
}

/** The size of an image file, or an error saying it is none. @param {Blob} file
 *  @returns {Promise<{width: number, height: number}>} */
async function imageSize(file) {
  try {
    const bitmap = await createImageBitmap(file);
    const size = { width: bitmap.width, height: bitmap.height };
    bitmap.close();
    return size;
  } catch {
    const name = /** @type {any} */ (file).name;
    throw new Error(`${name ? `“${name}”` : 'This file'} is not an image this browser can read ` +
      '(PNG, JPEG, WebP or GIF).');
  }
}

/**
 * Wire the start page's markup (start.html) to the API and this browser's tokens.
 * @param {Document} doc
 */
export function startStartPage(doc) {
  const page = new StartPage(doc);
  page.start();
  return page;
}

class StartPage {
  /** @param {Document} doc */
  constructor(doc) {
    this.doc = doc;
    this.win = /** @type {Window} */ (doc.defaultView);
    const get = (/** @type {string} */ id) => /** @type {HTMLElement} */ (doc.getElementById(id));
    this.form = /** @type {HTMLFormElement} */ (get('new-form'));
    this.title = /** @type {HTMLInputElement} */ (get('new-title'));
    this.preset = /** @type {HTMLSelectElement} */ (get('new-preset'));
    this.width = /** @type {HTMLInputElement} */ (get('new-width'));
    this.height = /** @type {HTMLInputElement} */ (get('new-height'));
    this.file = /** @type {HTMLInputElement} */ (get('new-image'));
    this.openFile = /** @type {HTMLInputElement} */ (get('open-file'));
    this.openTransfer = get('open-transfer');
    this.openProgress = /** @type {HTMLProgressElement} */ (get('open-progress'));
    this.openCancel = /** @type {HTMLButtonElement} */ (get('open-cancel'));
    this.openStatus = get('open-status');
    /** @type {AbortController | null} the import under way */
    this.importing = null;
    this.drop = get('drop');
    this.create = /** @type {HTMLButtonElement} */ (get('new-create'));
    this.newStatus = get('new-status');
    this.list = get('doc-list');
    this.listStatus = get('docs-status');
    this.dialog = /** @type {HTMLDialogElement} */ (get('confirm-delete'));
    this.busy = false;
    /** @type {Entry[]} */
    this.entries = [];
  }

  start() {
    this._fillPresets();
    this.form.addEventListener('submit', (event) => {
      event.preventDefault();
      void this.createBlank();
    });
    this.preset.addEventListener('change', () => this._presetChosen());
    for (const input of [this.width, this.height]) {
      input.addEventListener('input', () => {
        this._matchPreset();
        this._error('size', '');
      });
    }
    this.file.addEventListener('change', () => {
      const file = this.file.files?.[0];
      this.file.value = '';
      if (file) void this.createFromImage(file);
    });
    this.openFile.addEventListener('change', () => {
      const file = this.openFile.files?.[0];
      this.openFile.value = '';
      if (file) void this.open(file, 'open');
    });
    this.openCancel.addEventListener('click', () => this.importing?.abort());
    this._bindDrop();
    this.list.addEventListener('click', (event) => {
      const button = /** @type {HTMLElement} */ (event.target).closest('button[data-action]');
      const item = button?.closest('li[data-id]');
      if (!(button instanceof HTMLButtonElement) || !(item instanceof HTMLElement)) return;
      const id = /** @type {string} */ (item.dataset.id);
      if (button.dataset.action === 'duplicate') void this.duplicate(id, button);
      if (button.dataset.action === 'delete') void this.confirmDelete(id, button);
      if (button.dataset.action === 'forget') this.forget(id);
    });
    prunePending().catch(() => { /* nothing to prune where IndexedDB is missing */ });
    void this.refresh();
  }

  // ----- new document -----

  _fillPresets() {
    const select = this.preset;
    select.replaceChildren(...PRESETS.map(([label, w, h]) => new Option(`${label}: ${w} × ${h}`, `${w}x${h}`)),
      new Option('Custom size', 'custom'));
    select.value = '512x512';
    this._presetChosen();
  }

  _presetChosen() {
    const [w, h] = this.preset.value.split('x').map(Number);
    if (w && h) {
      this.width.value = String(w);
      this.height.value = String(h);
      this._error('size', '');
    } else {
      this.width.focus();
    }
  }

  _matchPreset() {
    const value = `${this.width.value}x${this.height.value}`;
    this.preset.value = [...this.preset.options].some((o) => o.value === value) ? value : 'custom';
  }

  /** @param {'title' | 'size' | 'image' | 'open' | 'new'} slot @param {string} message */
  _error(slot, message) {
    const node = this.doc.getElementById(`${slot}-error`);
    if (node) node.textContent = message;
    const inputs = { title: [this.title], size: [this.width, this.height], image: [this.file],
      open: [this.openFile], new: [] }[slot];
    for (const input of inputs) input.toggleAttribute('aria-invalid', Boolean(message));
  }

  /** @param {boolean} busy @param {string} [status] */
  _busy(busy, status = '') {
    this.busy = busy;
    this.create.disabled = busy;
    this.file.disabled = busy;
    this.openFile.disabled = busy;
    this.drop.classList.toggle('busy', busy);
    this.newStatus.textContent = status;
  }

  async createBlank() {
    if (this.busy) return;
    this._clearErrors();
    const width = this.width.value.trim() === '' ? NaN : Number(this.width.value);
    const height = this.height.value.trim() === '' ? NaN : Number(this.height.value);
    const bad = this.width.validity?.badInput ? { field: 'width', message: 'Width: type a number of pixels' }
      : this.height.validity?.badInput ? { field: 'height', message: 'Height: type a number of pixels' }
        : sizeProblem(width, height);
    if (bad) {
      this._error('size', bad.message);
      (bad.field === 'width' ? this.width : this.height).focus();
      return;
    }
    await this._create(this.title.value.trim(), width, height, null);
  }

  _clearErrors() {
    for (const slot of /** @type {const} */ (['title', 'size', 'image', 'open', 'new'])) this._error(slot, '');
    this.openStatus.textContent = '';
  }

  /**
   * A file picked with "Open a file" (`from` 'open') or dropped ('drop'): a picture makes a
   * document of its size, a PSD, OpenRaster file or bundle is imported (sniffFile decides,
   * from the bytes); anything else is refused, next to the control it came through.
   * @param {File} file @param {'open' | 'drop'} from
   */
  async open(file, from) {
    if (this.busy) return;
    let kind = null;
    try {
      kind = sniffFile(new Uint8Array(await file.slice(0, SNIFF_BYTES).arrayBuffer()));
    } catch { /* unreadable: none */ }
    const route = routeOf(kind);
    if (route === 'picture') {
      await this.createFromImage(file);
    } else if (route === 'import' && kind) {
      await this.importFile(file, kind);
    } else {
      this._clearErrors();
      this._error(from === 'open' ? 'open' : 'image', unknownFileProblem(file.name || ''));
    }
  }

  /**
   * Import a PSD, OpenRaster file or `.mock3d` bundle as a new document with the browser's
   * own token: its upload's progress shown, Cancel aborting it while it uploads (once the
   * server has it all, it makes the document, so Cancel is off then); a layered file's
   * document is named after the file (or the Title field); then the editor opens. A refusal
   * is shown next to "Open a file", naming the file and the problem; nothing is created.
   * @param {File} file @param {FileKind} kind what sniffFile said
   */
  async importFile(file, kind) {
    if (this.busy) return;
    this._clearErrors();
    const name = file.name || 'the file';
    const total = byteSize(file.size);
    const controller = new AbortController();
    this.importing = controller;
    this._busy(true);
    this.openTransfer.hidden = false;
    this.openCancel.disabled = false;
    this.openProgress.value = 0;
    this.openStatus.textContent = `Uploading “${name}” (${total})…`;
    /** @param {import('./api.js').Progress} progress */
    const onProgress = ({ loaded, total: size }) => {
      if (!size) return;
      if (loaded < size) {
        this.openProgress.value = loaded / size;
        this.openStatus.textContent = `Uploading “${name}”: ${Math.floor(100 * loaded / size)} % of ${total}`;
        return;
      }
      this.openProgress.removeAttribute('value'); // the server's part: no measure of it
      this.openCancel.disabled = true;
      this.openStatus.textContent = kind === 'zip' ? `Reading “${name}”…`
        : `Making a layer of each visible layer of “${name}” (each inflated)…`;
    };
    let made;
    try {
      made = await asThisBrowser(ownToken(),
        (client) => client.importDocument(file, { onProgress, signal: controller.signal }));
      rememberToken(made.id, made.token);
    } catch (error) {
      this.importing = null;
      this.openTransfer.hidden = true;
      this._busy(false);
      if (error instanceof DOMException && error.name === 'AbortError') {
        this.openStatus.textContent = `Cancelled: “${name}” was not opened.`;
      } else {
        this.openStatus.textContent = '';
        this._error('open', `“${name}” was not opened: ${said(error).replace(/\.$/, '')}. Nothing was created.`);
      }
      this.openFile.focus();
      return;
    }
    this.importing = null;
    const title = this.title.value.trim() || titleFromFile(file.name || '');
    if (kind !== 'zip' && title && title !== made.document?.title) {
      // a title typed in the form wins over the server's (the file's name)
      try {
        await new Client({ token: made.token }).patchDocument(made.id, { title }, made.etag);
      } catch { /* made, under the server's title: still the file's document */ }
    }
    this.openStatus.textContent = 'Opening the editor…';
    this.win.location.assign(`/edit/${encodeURIComponent(made.id)}`);
  }

  /** @param {File} file */
  async createFromImage(file) {
    if (this.busy) return;
    this._clearErrors();
    let size;
    try {
      size = await imageSize(file);
    } catch (error) {
      this._error('image', said(error));
      return;
    }
    const problem = imageSizeProblem(size.width, size.height);
    if (problem) {
      this._error('image', problem);
      return;
    }
    await this._create(this.title.value.trim() || titleFromFile(file.name || ''), size.width, size.height, file);
  }

  /**
   * Create the document (with the browser's own token, so that it shares it), keep its
   * token, leave the image for the editor, open the editor.
   * @param {string} title @param {number} width @param {number} height @param {File | null} file
   */
  async _create(title, width, height, file) {
    this._busy(true, file ? `Creating a ${width} × ${height} document for “${file.name}”…` : 'Creating…');
    const body = { title, canvas: { width, height }, lights: [firstLight(width, height)], ambient: 0.15 };
    let created;
    try {
      created = await asThisBrowser(ownToken(), (client) => client.createDocument(body));
      rememberToken(created.id, created.token);
    } catch (error) {
      this._busy(false);
      if (error instanceof ApiError && error.about('body.title')) this._error('title', `Title: ${error.about('body.title')}`);
      else if (error instanceof ApiError && error.about('body.canvas')) this._error(file ? 'image' : 'size', `Canvas: ${error.about('body.canvas')}`);
      else this._error(file ? 'image' : 'new', `Not created: ${said(error)}`);
      return;
    }
    if (file) {
      try {
        await putPendingImage(created.id, file, { width, height });
      } catch (error) {
        this._busy(false);
        this._error('image', `The document was made, but the image could not be handed to the editor ` +
          `(${said(error)}); open it and drop the image there.`);
        void this.refresh();
        return;
      }
    }
    this.newStatus.textContent = 'Opening the editor…';
    this.win.location.assign(`/edit/${encodeURIComponent(created.id)}`);
  }

  _bindDrop() {
    const zone = this.drop;
    const isFiles = (/** @type {DragEvent} */ event) => [...(event.dataTransfer?.types || [])].includes('Files');
    let depth = 0;
    zone.addEventListener('dragenter', (event) => {
      if (!isFiles(event)) return;
      event.preventDefault();
      depth += 1;
      zone.classList.add('over');
    });
    zone.addEventListener('dragover', (event) => {
      if (!isFiles(event)) return;
      event.preventDefault();
      if (event.dataTransfer) event.dataTransfer.dropEffect = 'copy';
    });
    zone.addEventListener('dragleave', () => {
      depth = Math.max(0, depth - 1);
      if (!depth) zone.classList.remove('over');
    });
    zone.addEventListener('drop', (event) => {
      event.preventDefault();
      depth = 0;
      zone.classList.remove('over');
      const file = [...(event.dataTransfer?.files || [])][0];
      if (file) void this.open(file, 'drop');
    });
    // a file dropped anywhere else on the page must not replace the page with the image
    this.win.addEventListener('dragover', (event) => { if (isFiles(event)) event.preventDefault(); });
    this.win.addEventListener('drop', (event) => {
      if (!isFiles(event)) return;
      event.preventDefault();
      const file = [...(event.dataTransfer?.files || [])][0];
      if (file && !zone.contains(/** @type {Node} */ (event.target))) void this.open(file, 'drop');
    });
    this.doc.addEventListener('paste', (event) => {
      const target = /** @type {HTMLElement} */ (event.target);
      if (target instanceof HTMLInputElement || target instanceof HTMLTextAreaElement) return;
      const file = [...(event.clipboardData?.files || [])].find((f) => f.type.startsWith('image/'));
      if (file) {
        event.preventDefault();
        void this.createFromImage(file);
      }
    });
  }

  // ----- the list -----

  /** Read the documents again and show them. @param {string} [focusId] an entry whose
   *  title link takes the focus afterwards */
  async refresh(focusId) {
    this.listStatus.textContent = this.list.childElementCount ? '' : 'Loading your documents…';
    this.list.setAttribute('aria-busy', 'true');
    const own = ownToken();
    /** @type {Summary[]} */
    let listed = [];
    let listProblem = '';
    if (own) {
      try {
        listed = await listAll(new Client({ token: own }));
      } catch (error) {
        // an own token this server does not know lists nothing; the others still show
        if (!(error instanceof ApiError && error.status === 401)) listProblem = said(error);
      }
    }
    const known = knownDocuments();
    const entries = mergeDocuments(known, listed, own);
    const held = new Set(known.map(([id]) => id));
    for (const entry of entries) {
      if (own && !held.has(entry.id)) rememberToken(entry.id, own); // so that the editor finds it
    }
    await Promise.all(entries.filter((e) => !e.summary).map(async (entry) => {
      try {
        const response = await new Client({ token: entry.token })._call('GET', `/documents/${encodeURIComponent(entry.id)}`);
        entry.summary = summaryOf(await response.json());
      } catch (error) {
        entry.problem = error instanceof ApiError && error.status === 404
          ? 'This document is not on this server any more (deleted, or another server).'
          : `Could not read it: ${said(error)}`;
      }
    }));
    this.entries = newestFirst(entries);
    this._show(this.entries);
    this.list.removeAttribute('aria-busy');
    this.list.dataset.loaded = 'true'; // read at least once (tests wait for it)
    this.listStatus.textContent = listProblem ? `Could not list the documents of this browser: ${listProblem}`
      : entries.length ? '' : 'No documents yet. Those you create here are listed here (this browser keeps their edit tokens).';
    if (focusId) {
      const link = this.list.querySelector(`li[data-id="${CSS.escape(focusId)}"] .doc-title a`);
      if (link instanceof HTMLElement) link.focus();
    }
  }

  /** @param {Entry[]} entries */
  _show(entries) {
    const { doc } = this;
    this.list.replaceChildren(...entries.map((entry) => this._card(doc, entry)));
  }

  /** @param {Document} doc @param {Entry} entry @returns {HTMLLIElement} */
  _card(doc, entry) {
    const { id, summary } = entry;
    const title = titleOf(summary);
    const item = doc.createElement('li');
    item.className = 'doc';
    item.dataset.id = id;
    const edit = `/edit/${encodeURIComponent(id)}`;
    const make = (/** @type {string} */ tag, /** @type {string} */ className, /** @type {string} */ text = '') => {
      const node = doc.createElement(tag);
      if (className) node.className = className;
      if (text) node.textContent = text;
      return node;
    };
    /** a visible word and the document's title for assistive technology */
    const named = (/** @type {HTMLElement} */ node, /** @type {string} */ word) => {
      node.append(word, make('span', 'vh', ` “${title}”`));
      return node;
    };

    const thumb = /** @type {HTMLAnchorElement} */ (make('a', 'thumb'));
    thumb.href = edit;
    thumb.tabIndex = -1; // the title's link is the same link, once in the tab order
    thumb.setAttribute('aria-hidden', 'true');
    if (summary) {
      const img = /** @type {HTMLImageElement} */ (make('img', ''));
      img.alt = '';
      img.loading = 'lazy';
      img.decoding = 'async';
      const w = thumbnailWidth(summary.canvas);
      img.width = w;
      img.height = Math.max(1, Math.round(summary.canvas.height * w / summary.canvas.width));
      img.addEventListener('error', () => thumb.classList.add('failed'), { once: true });
      img.addEventListener('load', () => thumb.classList.add('loaded'), { once: true });
      const src = `/api/v1/documents/${encodeURIComponent(id)}/render.png?width=${w}`;
      if (summary.visibility === 'private') this._privateThumbnail(img, src, entry.token);
      else img.src = src;
      thumb.append(img, make('span', 'thumb-note', 'No preview'));
    } else {
      thumb.classList.add('failed');
      thumb.append(make('span', 'thumb-note', 'Missing'));
    }

    const body = make('div', 'doc-body');
    const heading = make('h3', 'doc-title');
    const link = /** @type {HTMLAnchorElement} */ (make('a', '', title));
    link.href = edit;
    heading.append(link);
    body.append(heading);
    if (summary) {
      const meta = make('p', 'doc-meta');
      const { width, height } = summary.canvas;
      const time = /** @type {HTMLTimeElement} */ (make('time', '', `updated ${age(summary.updated_at, Date.now())}`));
      const when = new Date(summary.updated_at * 1000);
      time.dateTime = when.toISOString();
      time.title = when.toLocaleString();
      meta.append(`${width} × ${height} px · ${summary.layers} layer${summary.layers === 1 ? '' : 's'} · `, time);
      if (summary.visibility === 'private') meta.append(' · private');
      body.append(meta);
    }
    if (entry.problem) body.append(make('p', 'note', entry.problem));
    const actions = make('div', 'doc-actions');
    actions.setAttribute('role', 'group');
    actions.setAttribute('aria-label', `Actions for “${title}”`);
    if (summary) {
      const open = /** @type {HTMLAnchorElement} */ (named(make('a', 'button primary'), 'Open'));
      open.href = edit;
      actions.append(open);
      if (summary.visibility !== 'private') {
        const share = /** @type {HTMLAnchorElement} */ (named(make('a', 'button'), 'Share page'));
        share.href = `/d/${encodeURIComponent(id)}`;
        actions.append(share);
      }
      const duplicate = /** @type {HTMLButtonElement} */ (named(make('button', ''), 'Duplicate'));
      duplicate.type = 'button';
      duplicate.dataset.action = 'duplicate';
      const remove = /** @type {HTMLButtonElement} */ (named(make('button', 'danger'), 'Delete'));
      remove.type = 'button';
      remove.dataset.action = 'delete';
      actions.append(duplicate, remove);
    } else {
      const forget = /** @type {HTMLButtonElement} */ (named(make('button', ''), 'Forget'));
      forget.type = 'button';
      forget.dataset.action = 'forget';
      actions.append(forget);
    }
    const error = make('p', 'error');
    error.id = `doc-${id}-error`;
    error.setAttribute('aria-live', 'polite');
    body.append(actions, error);
    item.append(thumb, body);
    return /** @type {HTMLLIElement} */ (item);
  }

  /** A private document's render needs its token: fetched when it comes into view.
   *  @param {HTMLImageElement} img @param {string} src @param {string} token */
  _privateThumbnail(img, src, token) {
    const load = async () => {
      try {
        const response = await fetch(src, { headers: { Authorization: `Bearer ${token}` } });
        if (!response.ok) throw new Error(`HTTP ${response.status}`);
        img.src = URL.createObjectURL(await response.blob());
      } catch {
        img.dispatchEvent(new Event('error'));
      }
    };
    if (!('IntersectionObserver' in this.win)) {
      void load();
      return;
    }
    const observer = new IntersectionObserver((seen) => {
      if (seen.some((e) => e.isIntersecting)) {
        observer.disconnect();
        void load();
      }
    });
    observer.observe(img);
  }

  /** @param {string} id */
  _entry(id) {
    return this.entries.find((e) => e.id === id) || null;
  }

  /** @param {string} id @param {string} message */
  _cardError(id, message) {
    const node = this.doc.getElementById(`doc-${id}-error`);
    if (node) node.textContent = message;
  }

  /**
   * A copy through the bundle: export it (with its token, for private ones), import it with
   * the browser's own token (so that it shares it), name it "… (copy)".
   * @param {string} id @param {HTMLButtonElement} button
   */
  async duplicate(id, button) {
    const entry = this._entry(id);
    if (!entry || !entry.summary) return;
    const title = titleOf(entry.summary);
    button.disabled = true;
    this._cardError(id, '');
    this.listStatus.textContent = `Duplicating “${title}”…`;
    try {
      const bundle = await new Client({ token: entry.token }).exportBundle(id);
      const made = await asThisBrowser(ownToken(), (client) => client.importDocument(bundle));
      rememberToken(made.id, made.token);
      try {
        await new Client({ token: made.token }).patchDocument(made.id, { title: copyTitle(entry.summary.title) }, made.etag);
      } catch { /* the copy exists under the same title: still a copy */ }
      await this.refresh(made.id);
      this.listStatus.textContent = `Duplicated “${title}”.`;
    } catch (error) {
      button.disabled = false;
      this.listStatus.textContent = '';
      this._cardError(id, `Not duplicated: ${said(error)}`);
    }
  }

  /**
   * Ask, naming the document; delete it on "Delete" (with its current ETag) and forget its
   * token.
   * @param {string} id @param {HTMLButtonElement} button
   */
  async confirmDelete(id, button) {
    const entry = this._entry(id);
    if (!entry || !entry.summary) return;
    const title = titleOf(entry.summary);
    const dialog = this.dialog;
    const heading = /** @type {HTMLElement} */ (dialog.querySelector('#confirm-title'));
    const text = /** @type {HTMLElement} */ (dialog.querySelector('#confirm-text'));
    heading.textContent = `Delete “${title}”?`;
    text.textContent = `The document (${entry.summary.canvas.width} × ${entry.summary.canvas.height} px, ` +
      `${entry.summary.layers} layer${entry.summary.layers === 1 ? '' : 's'}) and its share link are removed for ` +
      'everyone. Exported files stay as they are. This cannot be undone.';
    dialog.returnValue = '';
    const answer = await new Promise((resolve) => {
      dialog.addEventListener('close', () => resolve(dialog.returnValue), { once: true });
      dialog.showModal();
    });
    if (answer !== 'delete') {
      button.focus();
      return;
    }
    button.disabled = true;
    this._cardError(id, '');
    try {
      const client = new Client({ token: entry.token });
      const { etag } = await client.getDocument(id);
      await client.deleteDocument(id, etag);
      forgetToken(id);
      const items = [...this.list.children];
      const index = items.findIndex((li) => li instanceof HTMLElement && li.dataset.id === id);
      const next = /** @type {HTMLElement | undefined} */ (items[index + 1] || items[index - 1]);
      this.entries = this.entries.filter((e) => e.id !== id);
      items[index]?.remove();
      this.listStatus.textContent = `Deleted “${title}”.`;
      const link = next?.querySelector('.doc-title a');
      if (link instanceof HTMLElement) link.focus();
      else /** @type {HTMLElement} */ (this.doc.getElementById('docs-heading')).focus();
      if (!this.list.childElementCount) this.listStatus.textContent += ' No documents left.';
    } catch (error) {
      button.disabled = false;
      this._cardError(id, `Not deleted: ${said(error)}`);
      button.focus();
    }
  }

  /** Forget a document this server no longer has. @param {string} id */
  forget(id) {
    forgetToken(id);
    this.entries = this.entries.filter((e) => e.id !== id);
    this._show(this.entries);
    this.listStatus.textContent = 'Forgotten.';
  }
}

/** Every document of a token (GET /documents pages through at most 100 at a time).
 *  @param {Client} client @returns {Promise<Summary[]>} */
async function listAll(client) {
  /** @type {Summary[]} */
  const all = [];
  for (let offset = 0; offset < 10_000; offset += 100) {
    const response = await client._call('GET', `/documents?limit=100&offset=${offset}`);
    const page = await response.json();
    all.push(...page.data);
    if (all.length >= page.count || !page.data.length) break;
  }
  return all;
}

/** A list entry from GET /documents/{id} (DocumentPublic). @param {any} body
 *  @returns {Summary} */
export function summaryOf(body) {
  const document = body.document;
  return {
    id: document.id,
    title: document.title || '',
    visibility: body.visibility,
    version: document.version,
    canvas: document.canvas,
    layers: (document.layers || []).length,
    created_at: body.created_at ?? 0,
    updated_at: body.updated_at ?? 0,
  };
}
