// @ts-check
// Undo and redo of the editor's changes (ops.js), kept per document in IndexedDB so that
// they survive a reload. A change is undone by sending its `undo` op; a new change clears
// the redo stack. The stacks hold at most LIMIT changes (the oldest are dropped).

const DB = 'mock3d-editor';
const STORE = 'history';
export const LIMIT = 100;

/** @typedef {import('./ops.js').Change} Change */
/** @typedef {{undo: Change[], redo: Change[]}} Stacks */
/** @typedef {{load(id: string): Promise<Stacks | null>, save(id: string, stacks: Stacks): Promise<void>}} Keeper */

export class History {
  /** @param {string} id the document @param {Keeper | null} [keeper] */
  constructor(id, keeper = null) {
    this.id = id;
    this.keeper = keeper;
    /** @type {Change[]} */
    this.undoStack = [];
    /** @type {Change[]} */
    this.redoStack = [];
  }

  /** Read the stacks kept for this document (none: empty). */
  async restore() {
    const kept = this.keeper ? await this.keeper.load(this.id) : null;
    if (kept) {
      this.undoStack = kept.undo || [];
      this.redoStack = kept.redo || [];
    }
    return this;
  }

  _save() {
    return this.keeper ? this.keeper.save(this.id, { undo: this.undoStack, redo: this.redoStack })
      : Promise.resolve();
  }

  /** A change made: undoable; nothing to redo. @param {Change} change */
  push(change) {
    this.undoStack.push(change);
    if (this.undoStack.length > LIMIT) this.undoStack.splice(0, this.undoStack.length - LIMIT);
    this.redoStack = [];
    return this._save();
  }

  /** The change undo would revert (null: none). */
  get nextUndo() {
    return this.undoStack[this.undoStack.length - 1] || null;
  }

  /** The change redo would make again (null: none). */
  get nextRedo() {
    return this.redoStack[this.redoStack.length - 1] || null;
  }

  /** After the undo op of nextUndo was applied. */
  undone() {
    const change = this.undoStack.pop();
    if (change) this.redoStack.push(change);
    return this._save();
  }

  /** After the redo op of nextRedo was applied. */
  redone() {
    const change = this.redoStack.pop();
    if (change) this.undoStack.push(change);
    return this._save();
  }

  /** Forget everything (the document was replaced or deleted). */
  clear() {
    this.undoStack = [];
    this.redoStack = [];
    return this._save();
  }
}

/** @returns {Promise<IDBDatabase>} */
function openDb() {
  return new Promise((resolve, reject) => {
    const request = indexedDB.open(DB, 1);
    request.onupgradeneeded = () => request.result.createObjectStore(STORE);
    request.onsuccess = () => resolve(request.result);
    request.onerror = () => reject(request.error);
  });
}

/** The history kept in this browser's IndexedDB (a Keeper). @returns {Keeper} */
export function indexedDbKeeper() {
  /** @type {Promise<IDBDatabase> | null} */
  let db = null;
  const database = () => (db ||= openDb());
  /** @template T @param {IDBTransactionMode} mode @param {(store: IDBObjectStore) => IDBRequest<T>} body
   *  @returns {Promise<T>} */
  const run = async (mode, body) => {
    const store = (await database()).transaction(STORE, mode).objectStore(STORE);
    return new Promise((resolve, reject) => {
      const request = body(store);
      request.onsuccess = () => resolve(request.result);
      request.onerror = () => reject(request.error);
    });
  };
  return {
    load: (id) => run('readonly', (store) => store.get(id)),
    save: async (id, stacks) => { await run('readwrite', (store) => store.put(stacks, id)); },
  };
}
