// @ts-check
// The REST API (README "The web service") as the editor uses it: one method per route, the
// edit token on every call, If-Match on every write, and problem+json answers turned into
// ApiError (which names the offending fields, so that a page can show each message next to
// its control). Uploads go through XMLHttpRequest for their progress events.

const PREFIX = '/api/v1';

/**
 * @typedef {{field: string, detail: string}} FieldError
 * @typedef {{type?: string, title?: string, status?: number, detail?: string,
 *   errors?: FieldError[]}} Problem
 * @typedef {{loaded: number, total: number}} Progress
 * @typedef {{onProgress?: (progress: Progress) => void, signal?: AbortSignal}} Transfer
 * @typedef {{document: any, etag: string}} Versioned a document and its ETag
 */

/** An error answer of the API (or of the network), with what it names. */
export class ApiError extends Error {
  /**
   * @param {number} status HTTP status (0: no answer)
   * @param {Problem} problem
   */
  constructor(status, problem) {
    const fields = (problem.errors || []).map((e) => `${e.field}: ${e.detail}`);
    super(problem.detail || problem.title || `HTTP ${status}` + (fields.length ? ` (${fields.join('; ')})` : ''));
    this.name = 'ApiError';
    this.status = status;
    this.problem = problem;
    /** @type {FieldError[]} */
    this.errors = problem.errors || [];
    /** the problem's slug (`stale-version`, `missing-shape`, …) */
    this.slug = (problem.type || '').replace(/^urn:mock3d:problem:/, '');
  }

  /** The message for a field (`body.material.s2`, `form.shape`, …) or any below it.
   *  @param {string} field */
  about(field) {
    const hit = this.errors.find((e) => e.field === field || e.field.startsWith(`${field}.`));
    return hit ? hit.detail : null;
  }

  /** True when another write came first (412): the page shows the newer version. */
  get stale() {
    return this.status === 412;
  }
}

/** @param {Response} response @returns {Promise<ApiError>} */
async function failure(response) {
  let problem = {};
  try {
    problem = await response.json();
  } catch { /* not JSON: the status says it */ }
  return new ApiError(response.status, { title: response.statusText, ...problem });
}

export class Client {
  /**
   * @param {{base?: string, token?: string | null, fetch?: typeof fetch}} [options]
   */
  constructor(options = {}) {
    this.base = (options.base || '').replace(/\/$/, '');
    this.token = options.token || null;
    this._fetch = options.fetch || globalThis.fetch.bind(globalThis);
  }

  /** @param {string} path */
  url(path) {
    return `${this.base}${PREFIX}${path}`;
  }

  /** @param {string | null} [etag] @param {Object<string, string>} [extra] */
  _headers(etag = null, extra = {}) {
    /** @type {Object<string, string>} */
    const headers = { ...extra };
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    if (etag) headers['If-Match'] = etag;
    return headers;
  }

  /**
   * @param {string} method @param {string} path
   * @param {{json?: any, etag?: string | null, signal?: AbortSignal}} [options]
   * @returns {Promise<Response>}
   */
  async _call(method, path, options = {}) {
    /** @type {Object<string, string>} */
    const extra = options.json === undefined ? {} : { 'Content-Type': 'application/json' };
    let response;
    try {
      response = await this._fetch(this.url(path), {
        method,
        headers: this._headers(options.etag, extra),
        body: options.json === undefined ? undefined : JSON.stringify(options.json),
        signal: options.signal,
        cache: 'no-cache',
      });
    } catch (error) {
      if (error instanceof DOMException && error.name === 'AbortError') throw error;
      throw new ApiError(0, { title: 'No answer', detail: `the server did not answer (${error})` });
    }
    if (!response.ok) throw await failure(response);
    return response;
  }

  /** @param {Response} response @returns {Promise<Versioned>} */
  static async _versioned(response) {
    const body = await response.json();
    return { document: body.document || body, etag: response.headers.get('ETag') || '' };
  }

  /**
   * A multipart POST (or PUT) with upload progress (XMLHttpRequest: fetch has no upload progress).
   * @param {string} path @param {FormData} form @param {string | null} etag
   * @param {Transfer} [transfer] @param {'json' | 'blob'} [kind] @param {string} [method]
   * @returns {Promise<{body: any, etag: string}>}
   */
  _upload(path, form, etag, transfer = {}, kind = 'json', method = 'POST') {
    return new Promise((resolve, reject) => {
      const xhr = new XMLHttpRequest();
      xhr.open(method, this.url(path));
      xhr.responseType = kind === 'blob' ? 'blob' : 'text';
      for (const [name, value] of Object.entries(this._headers(etag))) xhr.setRequestHeader(name, value);
      const { onProgress, signal } = transfer;
      if (onProgress) {
        xhr.upload.onprogress = (event) => onProgress({ loaded: event.loaded, total: event.total });
      }
      if (signal) {
        if (signal.aborted) {
          reject(new DOMException('cancelled', 'AbortError'));
          return;
        }
        signal.addEventListener('abort', () => xhr.abort(), { once: true });
      }
      xhr.onabort = () => reject(new DOMException('cancelled', 'AbortError'));
      xhr.onerror = () => reject(new ApiError(0, { title: 'No answer', detail: 'the upload failed: the server did not answer' }));
      xhr.onload = async () => {
        const tag = xhr.getResponseHeader('ETag') || '';
        if (xhr.status >= 200 && xhr.status < 300) {
          resolve({ body: kind === 'blob' ? xhr.response : JSON.parse(xhr.responseText || 'null'), etag: tag });
          return;
        }
        let problem = {};
        try {
          const text = kind === 'blob' ? await /** @type {Blob} */ (xhr.response).text() : xhr.responseText;
          problem = JSON.parse(text);
        } catch { /* the status says it */ }
        reject(new ApiError(xhr.status, { title: xhr.statusText, ...problem }));
      };
      xhr.send(form);
    });
  }

  // documents

  /** A new document (with the browser's token, so that its documents share it).
   *  @param {any} body DocumentCreate @returns {Promise<{document: any, id: string, token: string, etag: string}>} */
  async createDocument(body) {
    const response = await this._call('POST', '/documents', { json: body });
    const created = await response.json();
    return { document: created.document, id: created.id, token: created.edit_token,
      etag: response.headers.get('ETag') || '' };
  }

  /** The documents of this client's token. @returns {Promise<any[]>} */
  async listDocuments() {
    const response = await this._call('GET', '/documents');
    return (await response.json()).data;
  }

  /** @param {string} id @returns {Promise<Versioned & {visibility: string, share_path: string}>} */
  async getDocument(id) {
    const response = await this._call('GET', `/documents/${id}`);
    const body = await response.json();
    return { document: body.document, etag: response.headers.get('ETag') || '',
      visibility: body.visibility, share_path: body.share_path };
  }

  /** @param {string} id @param {any} patch DocumentUpdate @param {string} etag */
  async patchDocument(id, patch, etag) {
    return Client._versioned(await this._call('PATCH', `/documents/${id}`, { json: patch, etag }));
  }

  /** @param {string} id @param {string} etag */
  async deleteDocument(id, etag) {
    await this._call('DELETE', `/documents/${id}`, { etag });
  }

  /** A new document from a `.mock3d` bundle. @param {Blob} file @param {Transfer} [transfer] */
  async importDocument(file, transfer = {}) {
    const form = new FormData();
    // the file's own name: the server titles a PSD or OpenRaster import after it
    form.append('file', file, /** @type {any} */ (file).name || 'document.mock3d');
    const { body, etag } = await this._upload('/documents/import', form, null, transfer);
    return { document: body.document, id: body.id, token: body.edit_token, etag };
  }

  /** The bundle of a document. @param {string} id @returns {Promise<Blob>} */
  async exportBundle(id) {
    return (await this._call('GET', `/documents/${id}/export.mock3d`)).blob();
  }

  // layers

  /**
   * A new layer on top from image files by channel kind (`shape`, `albedo`, …, or
   * `artwork` alone: the server builds its shape map).
   * @param {string} id @param {Object<string, Blob>} files @param {{name?: string, id?: string}} fields
   * @param {string} etag @param {Transfer} [transfer]
   * @returns {Promise<{layer: any, etag: string}>}
   */
  async addLayer(id, files, fields, etag, transfer = {}) {
    const form = new FormData();
    for (const [kind, file] of Object.entries(files)) form.append(kind, file, `${kind}.png`);
    if (fields.name) form.append('name', fields.name);
    if (fields.id) form.append('id', fields.id);
    const { body, etag: tag } = await this._upload(`/documents/${id}/layers`, form, etag, transfer);
    return { layer: body, etag: tag };
  }

  /** @param {string} id @param {string} layer @param {any} patch LayerUpdate @param {string} etag
   *  @returns {Promise<{layer: any, etag: string}>} */
  async patchLayer(id, layer, patch, etag) {
    const response = await this._call('PATCH', `/documents/${id}/layers/${layer}`, { json: patch, etag });
    return { layer: await response.json(), etag: response.headers.get('ETag') || '' };
  }

  /** @param {string} id @param {string[]} order back to front @param {string} etag */
  async reorderLayers(id, order, etag) {
    const response = await this._call('PUT', `/documents/${id}/layers/order`, { json: { order }, etag });
    return { layers: (await response.json()).data, etag: response.headers.get('ETag') || '' };
  }

  /** @param {string} id @param {string} layer @param {string} etag */
  async deleteLayer(id, layer, etag) {
    const response = await this._call('DELETE', `/documents/${id}/layers/${layer}`, { etag });
    return { etag: response.headers.get('ETag') || '' };
  }

  /** Upload (or replace) channels of a layer. @param {string} id @param {string} layer
   *  @param {Object<string, Blob>} files @param {string} etag @param {Transfer} [transfer] */
  async putChannels(id, layer, files, etag, transfer = {}) {
    const form = new FormData();
    for (const [kind, file] of Object.entries(files)) form.append(kind, file, `${kind}.png`);
    const { body, etag: tag } = await this._upload(`/documents/${id}/layers/${layer}/channels`, form, etag, transfer);
    return { body, etag: tag };
  }

  /** @param {string} id @param {string} layer @param {string} kind @param {string} etag */
  async deleteChannel(id, layer, kind, etag) {
    const response = await this._call('DELETE', `/documents/${id}/layers/${layer}/channels/${kind}`, { etag });
    return { etag: response.headers.get('ETag') || '' };
  }

  /** A channel's PNG. @param {string} id @param {string} layer @param {string} kind */
  async channel(id, layer, kind) {
    return (await this._call('GET', `/documents/${id}/layers/${layer}/channels/${kind}`)).blob();
  }

  // lights

  /** @param {string} id @param {any[]} lights @param {string} etag */
  async putLights(id, lights, etag) {
    const response = await this._call('PUT', `/documents/${id}/lights`, { json: { lights }, etag });
    return { lights: (await response.json()).lights, etag: response.headers.get('ETag') || '' };
  }

  // 2-complexes

  /** A new 2-complex (stored nowhere). @param {string} kind grid, polygon, toroid, thicken
   *  @param {Object<string, any>} args @returns {Promise<any>} */
  async makeComplex(kind, args) {
    return (await this._call('POST', `/complexes/${kind}`, { json: { args } })).json();
  }

  /** A new layer whose geometry is `complex`. @param {string} id
   *  @param {{id?: string, name?: string, complex: any}} body @param {string} etag */
  async addComplexLayer(id, body, etag) {
    const response = await this._call('POST', `/documents/${id}/layers/complex`, { json: body, etag });
    return { layer: await response.json(), etag: response.headers.get('ETag') || '' };
  }

  /** A layer's 2-complex (`resolved`: every corner given, the defaults filled in).
   *  @param {string} id @param {string} layer @param {boolean} [resolved] */
  async complex(id, layer, resolved = false) {
    return (await this._call('GET', `/documents/${id}/layers/${layer}/complex${resolved ? '?resolved=true' : ''}`)).json();
  }

  /** @param {string} id @param {string} layer @param {any} complex @param {string} etag */
  async putComplex(id, layer, complex, etag) {
    const response = await this._call('PUT', `/documents/${id}/layers/${layer}/complex`, { json: complex, etag });
    return { layer: await response.json(), etag: response.headers.get('ETag') || '' };
  }

  /** Points moved and corners set. @param {string} id @param {string} layer
   *  @param {{points?: Object<string, (number | null)[]>, corners?: any[]}} patch @param {string} etag */
  async patchComplex(id, layer, patch, etag) {
    const response = await this._call('PATCH', `/documents/${id}/layers/${layer}/complex`, { json: patch, etag });
    return { layer: await response.json(), etag: response.headers.get('ETag') || '' };
  }

  /** @param {string} id @param {string} layer @param {string} operation
   *  @param {Object<string, any>} args @param {string} etag */
  async complexOperation(id, layer, operation, args, etag) {
    const response = await this._call('POST', `/documents/${id}/layers/${layer}/complex/operations`,
      { json: { operation, args }, etag });
    return { layer: await response.json(), etag: response.headers.get('ETag') || '' };
  }

  // background and environment ("backdrops")

  /**
   * Set a backdrop's image (PUT multipart `image`; its colour is kept).
   * @param {string} id @param {'background' | 'environment'} which @param {Blob} image
   * @param {string} etag @param {Transfer} [transfer] @returns {Promise<{etag: string}>}
   */
  async putBackdropImage(id, which, image, etag, transfer = {}) {
    const form = new FormData();
    form.append('image', image, `${which}.png`);
    const { etag: tag } = await this._upload(`/documents/${id}/${which}`, form, etag, transfer, 'json', 'PUT');
    return { etag: tag };
  }

  /** @param {string} id @param {'background' | 'environment'} which @param {string} etag */
  async deleteBackdropImage(id, which, etag) {
    const response = await this._call('DELETE', `/documents/${id}/${which}/image`, { etag });
    return { etag: response.headers.get('ETag') || '' };
  }

  /** A backdrop's image (PNG). @param {string} id @param {'background' | 'environment'} which */
  async backdropImage(id, which) {
    return (await this._call('GET', `/documents/${id}/${which}/image`)).blob();
  }

  // shape-map builders

  /** Every builder with its inputs and its parameters' JSON schema. @returns {Promise<any[]>} */
  async builders() {
    return (await (await this._call('GET', '/shape-maps')).json()).data;
  }

  /**
   * Build a shape map (stored nowhere: the page shows it, and keeps it by uploading it).
   * @param {string} builder @param {Blob[]} images @param {any} params
   * @param {Transfer & {output?: string}} [transfer] @returns {Promise<Blob>} the PNG
   */
  async build(builder, images, params, transfer = {}) {
    const form = new FormData();
    images.forEach((image, i) => form.append('images', image, `image-${i}.png`));
    form.append('params', JSON.stringify(params));
    const query = transfer.output ? `?output=${encodeURIComponent(transfer.output)}` : '';
    const { body } = await this._upload(`/shape-maps/${builder}${query}`, form, null, transfer, 'blob');
    return body;
  }
}
