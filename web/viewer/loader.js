// @ts-check
// Where a viewer's document comes from: a document URL of this API (its .mock3d export is
// one request with every image), a .mock3d bundle's URL, or data handed over inline.

import { readBundle } from '../render/scene/bundle.js';
import { decodePng } from '../render/scene/png.js';

/**
 * @typedef {import('../render/scene/model.js').Document} Document
 * @typedef {Map<string, import('../render/scene/png.js').Image>} Images
 */

/**
 * The bundle URL of `src`: itself when it names a .mock3d file, else the document's export.
 * @param {string} src @param {string} base
 */
export function bundleUrl(src, base) {
  const url = new URL(src, base);
  if (/\.mock3d$/i.test(url.pathname)) return url;
  url.pathname = `${url.pathname.replace(/\/+$/, '')}/export.mock3d`;
  return url;
}

/**
 * The bytes at `url`, reporting the fraction received (when the size is known).
 * @param {URL} url @param {(fraction: number) => void} progress @param {AbortSignal} [signal]
 */
export async function fetchBytes(url, progress, signal) {
  const response = await fetch(url, { signal });
  if (!response.ok) {
    let detail = '';
    try {
      const problem = await response.json();
      detail = problem && problem.detail ? `: ${problem.detail}` : '';
    } catch { /* not problem+json */ }
    throw new Error(`${url.pathname}: HTTP ${response.status}${detail}`);
  }
  const total = Number(response.headers.get('Content-Length')) || 0;
  if (!response.body || !total) {
    const bytes = new Uint8Array(await response.arrayBuffer());
    progress(1);
    return bytes;
  }
  const reader = response.body.getReader();
  const parts = [];
  let received = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    parts.push(value);
    received += value.length;
    progress(Math.min(received / total, 1));
  }
  const bytes = new Uint8Array(received);
  let at = 0;
  for (const part of parts) {
    bytes.set(part, at);
    at += part.length;
  }
  return bytes;
}

/**
 * A document and its decoded images from `src` (a document URL or a .mock3d URL).
 * @param {string} src @param {string} base @param {(fraction: number) => void} progress
 * @param {AbortSignal} [signal] @returns {Promise<{document: Document, images: Images}>}
 */
export async function loadSource(src, base, progress, signal) {
  const url = bundleUrl(src, base);
  const bytes = await fetchBytes(url, progress, signal);
  return await readBundle(bytes);
}

/**
 * Inline images (PNG bytes, or images already decoded) decoded.
 * @param {Map<string, Uint8Array | import('../render/scene/png.js').Image> | Object<string, Uint8Array>} images
 * @returns {Images}
 */
export function decodedImages(images) {
  const entries = images instanceof Map ? [...images] : Object.entries(images);
  return new Map(entries.map(([key, value]) => [key,
    value instanceof Uint8Array ? decodePng(value, `image ${key}`) : value]));
}

/**
 * Base64 text → bytes (the offline HTML carries its images this way: no fetch of data: URLs,
 * which its Content-Security-Policy forbids).
 * @param {string} text
 */
export function fromBase64(text) {
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i += 1) bytes[i] = binary.charCodeAt(i);
  return bytes;
}
