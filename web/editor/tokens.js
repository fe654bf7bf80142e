// @ts-check
// The edit tokens this browser holds (DESIGN.md §10: a token is shown once, when a document
// is created, and every write needs it). The browser keeps one token of its own, sent when
// it creates or imports a document so that all its documents share it (GET /documents then
// lists them), and the tokens of documents made elsewhere that the user pasted in.

const KEY = 'mock3d.tokens.v1';

/**
 * @typedef {{own: string | null, documents: Object<string, string>}} Tokens
 * @typedef {Pick<Storage, 'getItem' | 'setItem'>} KeyValue
 */

/** @param {KeyValue} storage @returns {Tokens} */
export function readTokens(storage = globalThis.localStorage) {
  try {
    const parsed = JSON.parse(storage.getItem(KEY) || 'null');
    if (parsed && typeof parsed === 'object' && parsed.documents && typeof parsed.documents === 'object') {
      return { own: typeof parsed.own === 'string' ? parsed.own : null, documents: { ...parsed.documents } };
    }
  } catch { /* a corrupt entry counts as none */ }
  return { own: null, documents: {} };
}

/** @param {Tokens} tokens @param {KeyValue} storage */
function write(tokens, storage) {
  storage.setItem(KEY, JSON.stringify(tokens));
}

/** The token this browser holds for a document (null: none). @param {string} id
 *  @param {KeyValue} [storage] @returns {string | null} */
export function tokenFor(id, storage = globalThis.localStorage) {
  const tokens = readTokens(storage);
  return tokens.documents[id] || null;
}

/** The browser's own token (null before its first document). @param {KeyValue} [storage] */
export function ownToken(storage = globalThis.localStorage) {
  return readTokens(storage).own;
}

/**
 * Keep the token of a document just created or imported (the first one becomes the
 * browser's own). @param {string} id @param {string} token @param {KeyValue} [storage]
 */
export function rememberToken(id, token, storage = globalThis.localStorage) {
  const tokens = readTokens(storage);
  tokens.documents[id] = token;
  if (!tokens.own) tokens.own = token;
  write(tokens, storage);
}

/** Forget a deleted document. @param {string} id @param {KeyValue} [storage] */
export function forgetToken(id, storage = globalThis.localStorage) {
  const tokens = readTokens(storage);
  delete tokens.documents[id];
  write(tokens, storage);
}

/** Every document this browser holds a token for, with it. @param {KeyValue} [storage]
 *  @returns {[string, string][]} */
export function knownDocuments(storage = globalThis.localStorage) {
  return Object.entries(readTokens(storage).documents);
}
