// @ts-check
// An edit as data: every change the editor makes is an Op, sent to the API as one write with
// If-Match (apply), and undone by the Op that puts back what it changed (inverse), computed
// from the document before the change. Ops are structured-clonable (images as Blobs), so
// that the history survives a reload (history.js keeps them in IndexedDB).

/**
 * @typedef {import('./api.js').Client} Client
 * @typedef {{kind: 'patchLayer', layer: string, patch: any}
 *   | {kind: 'patchDocument', patch: any}
 *   | {kind: 'lights', lights: any[]}
 *   | {kind: 'order', order: string[]}
 *   | {kind: 'addLayer', layer: any, index: number, files: Object<string, Blob>}
 *   | {kind: 'deleteLayer', layer: string}
 *   | {kind: 'channels', layer: string, files: Object<string, Blob>, remove: string[]}
 *   | {kind: 'backdrop', which: 'background' | 'environment', image: Blob | null}
 *   | {kind: 'addComplexLayer', layer: any, index: number, complex: any}
 *   | {kind: 'complex', layer: string, complex: any}
 *   | {kind: 'complexPatch', layer: string, patch: any}
 *   | {kind: 'complexOperation', layer: string, operation: string, args: any}} Op
 * @typedef {{label: string, redo: Op, undo: Op}} Change
 */

/** The layer `id` of `document` (an Error naming it if missing). @param {any} document
 *  @param {string} id */
export function layerOf(document, id) {
  const layer = document.layers.find((/** @type {any} */ l) => l.id === id);
  if (!layer) throw new Error(`the document has no layer ${JSON.stringify(id)} (deleted elsewhere?)`);
  return layer;
}

/**
 * The values `before` holds for every field `patch` sets (nested objects field by field,
 * as the API merges them): the patch that undoes `patch`.
 * @param {any} before @param {any} patch @returns {any}
 */
export function priorOf(before, patch) {
  /** @type {any} */
  const out = {};
  for (const [key, value] of Object.entries(patch)) {
    const old = before ? before[key] : undefined;
    if (value && typeof value === 'object' && !Array.isArray(value) && old && typeof old === 'object' &&
      !Array.isArray(old)) {
      out[key] = priorOf(old, value);
    } else {
      out[key] = old === undefined ? null : structuredClone(old);
    }
  }
  return out;
}

/** `patch` merged into a copy of `target` (as the API's PATCH merges).
 *  @param {any} target @param {any} patch @returns {any} */
export function merged(target, patch) {
  const out = structuredClone(target);
  for (const [key, value] of Object.entries(patch)) {
    if (value && typeof value === 'object' && !Array.isArray(value) && out[key] && typeof out[key] === 'object' &&
      !Array.isArray(out[key])) {
      out[key] = merged(out[key], value);
    } else {
      out[key] = structuredClone(value);
    }
  }
  return out;
}

/** True when applying `patch` to `target` would change nothing. @param {any} target @param {any} patch */
export function unchanged(target, patch) {
  return JSON.stringify(merged(target, patch)) === JSON.stringify(target);
}

/**
 * The Op that undoes `op` on `document` (the document before `op`). Channels, deleted
 * layers and backdrops need their images: `images(layerId, kind)` gives a channel's PNG as
 * stored, and `images(null, 'background' | 'environment')` a backdrop's.
 * @param {Op} op @param {any} document
 * @param {(layer: string | null, kind: string) => Promise<Blob>} images
 * @returns {Promise<Op>}
 */
export async function inverseOf(op, document, images) {
  switch (op.kind) {
    case 'patchLayer':
      return { kind: 'patchLayer', layer: op.layer, patch: priorOf(layerOf(document, op.layer), op.patch) };
    case 'patchDocument':
      return { kind: 'patchDocument', patch: priorOf(document, op.patch) };
    case 'lights':
      return { kind: 'lights', lights: structuredClone(document.lights) };
    case 'order':
      return { kind: 'order', order: document.layers.map((/** @type {any} */ l) => l.id) };
    case 'addLayer':
    case 'addComplexLayer':
      return { kind: 'deleteLayer', layer: op.layer.id };
    case 'complex':
    case 'complexPatch':
    case 'complexOperation':
      return { kind: 'complex', layer: op.layer, complex: structuredClone(layerOf(document, op.layer).complex) };
    case 'deleteLayer': {
      const layer = layerOf(document, op.layer);
      if (layer.complex) {
        // a 2-complex layer comes back as one (its shape and depth re-rasterised)
        const index = document.layers.findIndex((/** @type {any} */ l) => l.id === op.layer);
        return { kind: 'addComplexLayer', layer: structuredClone(layer), index, complex: structuredClone(layer.complex) };
      }
      /** @type {Object<string, Blob>} */
      const files = {};
      for (const kind of Object.keys(layer.channels)) files[kind] = await images(layer.id, kind);
      const index = document.layers.findIndex((/** @type {any} */ l) => l.id === op.layer);
      return { kind: 'addLayer', layer: structuredClone(layer), index, files };
    }
    case 'channels': {
      const layer = layerOf(document, op.layer);
      /** @type {Object<string, Blob>} */
      const files = {};
      const remove = [];
      for (const kind of [...Object.keys(op.files), ...op.remove]) {
        if (layer.channels[kind]) files[kind] = await images(layer.id, kind);
        else remove.push(kind);
      }
      return { kind: 'channels', layer: op.layer, files, remove };
    }
    case 'backdrop':
      return { kind: 'backdrop', which: op.which,
        image: document[op.which].image ? await images(null, op.which) : null };
    default:
      throw new Error(`unknown edit ${JSON.stringify(/** @type {any} */ (op).kind)}`);
  }
}

/** The fields of a layer a new layer's POST does not set (they follow as one PATCH). */
const LAYER_FIELDS = ['visible', 'placement', 'z', 'tilt', 'material', 'shape_import'];

/**
 * Send `op` to the API (each write with If-Match `etag`); the new ETag. A layer re-added
 * takes its id, fields and place back (POST, PATCH, PUT order: three writes, each checked).
 * @param {Client} client @param {string} id the document @param {Op} op @param {string} etag
 * @param {import('./api.js').Transfer} [transfer]
 * @returns {Promise<string>}
 */
export async function applyOp(client, id, op, etag, transfer = {}) {
  switch (op.kind) {
    case 'patchLayer':
      return (await client.patchLayer(id, op.layer, op.patch, etag)).etag;
    case 'patchDocument':
      return (await client.patchDocument(id, op.patch, etag)).etag;
    case 'lights':
      return (await client.putLights(id, op.lights, etag)).etag;
    case 'order':
      return (await client.reorderLayers(id, op.order, etag)).etag;
    case 'deleteLayer':
      return (await client.deleteLayer(id, op.layer, etag)).etag;
    case 'channels': {
      let tag = etag;
      if (Object.keys(op.files).length) tag = (await client.putChannels(id, op.layer, op.files, tag, transfer)).etag;
      for (const kind of op.remove) tag = (await client.deleteChannel(id, op.layer, kind, tag)).etag;
      return tag;
    }
    case 'backdrop':
      return op.image ? (await client.putBackdropImage(id, op.which, op.image, etag, transfer)).etag
        : (await client.deleteBackdropImage(id, op.which, etag)).etag;
    case 'complex':
      return (await client.putComplex(id, op.layer, op.complex, etag)).etag;
    case 'complexPatch':
      return (await client.patchComplex(id, op.layer, op.patch, etag)).etag;
    case 'complexOperation':
      return (await client.complexOperation(id, op.layer, op.operation, op.args, etag)).etag;
    case 'addLayer':
    case 'addComplexLayer': {
      const { layer } = op;
      const added = op.kind === 'addLayer'
        ? await client.addLayer(id, op.files, { name: layer.name, id: layer.id }, etag, transfer)
        : await client.addComplexLayer(id, { id: layer.id, name: layer.name, complex: op.complex }, etag);
      let tag = added.etag;
      if (layer.placement) {
        /** @type {any} */
        const patch = {};
        for (const field of LAYER_FIELDS) if (layer[field] !== undefined) patch[field] = layer[field];
        tag = (await client.patchLayer(id, added.layer.id, patch, tag)).etag;
      }
      if (op.index >= 0) {
        const { document } = await client.getDocument(id);
        const order = document.layers.map((/** @type {any} */ l) => l.id).filter((/** @type {string} */ l) => l !== added.layer.id);
        order.splice(Math.min(op.index, order.length), 0, added.layer.id);
        if (order.join() !== document.layers.map((/** @type {any} */ l) => l.id).join()) {
          tag = (await client.reorderLayers(id, order, tag)).etag;
        }
      }
      return tag;
    }
    default:
      throw new Error(`unknown edit ${JSON.stringify(/** @type {any} */ (op).kind)}`);
  }
}
