"""The document store: metadata and blobs together, behind their two interfaces.

Writes put blobs first and commit the metadata that references them second, so a crash
between the two leaves an unreferenced blob (collected later), never a reference to a
missing one. :func:`open_store` builds one: a blob folder inside the data folder and
SQLite beside it (the default, created on first start) or PostgreSQL.

Nothing here keeps a document in memory: every read asks the metadata store, so a
write by another process is seen at once. The one cache holds decoded images by blob
key, and a key names its bytes for ever.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import numpy as np

from server.scene.model import Document
from server.storage.base import (
    BlobStore,
    MetadataStore,
    QuotaExceededError,
    Quotas,
    StoredDocument,
    Visibility,
)
from server.storage.blobs import FileBlobStore
from server.storage.codecs import decode_png, encode_png
from server.storage.images import Upload
from server.storage.postgres import PostgresMetadataStore
from server.storage.sqlite import SQLiteMetadataStore

DATABASE_NAME = "mock3d.sqlite3"
BLOBS_NAME = "blobs"
ORPHAN_GRACE_S = 3600.0
IMAGE_CACHE_BYTES = 256 << 20
NO_QUOTAS = Quotas()


class DocumentStore:
    """Documents and their images.

    Parameters
    ----------
    metadata, blobs
        The two back ends.
    orphan_grace_s : float
        A blob no document references is deleted by :meth:`collect_orphans` only once
        it was last put this long ago, so an upload whose metadata is still being
        committed keeps its blob.

    Attributes
    ----------
    before_decode : callable or None
        Called with a stored PNG's bytes before :meth:`image` decodes it (not when the
        decoded image is cached): the web service admits the decode against its memory
        budget there, as it does an upload's.
    """

    def __init__(
        self,
        metadata: MetadataStore,
        blobs: BlobStore,
        *,
        orphan_grace_s: float = ORPHAN_GRACE_S,
        image_cache_bytes: int = IMAGE_CACHE_BYTES,
        quotas: Quotas = NO_QUOTAS,
    ) -> None:
        self.metadata = metadata
        self.blobs = blobs
        self.orphan_grace_s = orphan_grace_s
        self.quotas = quotas
        self.before_decode: Callable[[bytes], None] | None = None
        self._cache = _ArrayCache(image_cache_bytes)

    def create(self, document: Document, visibility: Visibility, owner: str) -> StoredDocument:
        """Store a new document at version 1 (within the quotas: QuotaExceededError)."""
        self._check_size(document, None)
        now = time.time()
        first = document.model_copy(update={"version": 1})
        record = StoredDocument(first, visibility, owner, now, now)
        self.metadata.create(record, self.quotas.max_documents_per_token)
        return self.metadata.get(document.id)

    def get(self, document_id: str) -> StoredDocument:
        """The current document; raises ``DocumentNotFoundError``."""
        return self.metadata.get(document_id)

    def replace(
        self, document: Document, expected_version: int, visibility: Visibility
    ) -> StoredDocument:
        """Commit a new version; raises ``StaleVersionError`` if another write won, and
        QuotaExceededError if it would grow past a quota."""
        self._check_size(document, document.id)
        return self.metadata.replace(document, expected_version, visibility)

    def document_bytes(self, document: Document) -> int:
        """The bytes of the document's stored images, each distinct blob once."""
        return sum(self.blobs.size(key) for key in set(document.image_keys()))

    def _check_size(self, document: Document, current_id: str | None) -> None:
        """Refuse a document past the layer or byte quota, unless it replaces one that is
        no smaller (a quota lowered later does not freeze the documents beyond it)."""
        quotas = self.quotas
        for quota, limit, measure in (
            ("max_layers", quotas.max_layers, lambda d: len(d.layers)),
            ("max_document_bytes", quotas.max_document_bytes, self.document_bytes),
        ):
            if limit is None:
                continue
            value = measure(document)
            if value <= limit:
                continue
            if current_id is not None and value <= measure(self.get(current_id).document):
                continue
            unit = "layers" if quota == "max_layers" else "bytes of images"
            raise QuotaExceededError(
                quota, limit, f"the document would have {value} {unit}; the quota is {limit}"
            )

    def delete(self, document_id: str, expected_version: int) -> None:
        """Delete a document; its images become orphans unless shared."""
        self.metadata.delete(document_id, expected_version)

    def list_owned(self, owner: str, limit: int, offset: int) -> tuple[list[StoredDocument], int]:
        """One page of an owner's documents, newest first, and their count."""
        return self.metadata.list_owned(owner, limit, offset)

    def owner_exists(self, owner: str) -> bool:
        """Whether an edit token with this digest was issued here."""
        return self.metadata.owner_exists(owner)

    def put_uploads(self, uploads: Iterable[Upload]) -> None:
        """Store uploads' canonical PNGs (each under its :attr:`Upload.key`)."""
        for upload in uploads:
            self.blobs.put(upload.png)
            self._cache.put(upload.key, upload.array)

    def put_images(self, images: Mapping[str, np.ndarray]) -> dict[str, str]:
        """Store arrays as canonical PNGs; return the old key → blob key mapping."""
        return {key: self.blobs.put(encode_png(array)) for key, array in images.items()}

    def image_bytes(self, key: str) -> bytes:
        """The PNG stored under ``key``; raises ``BlobNotFoundError``."""
        return self.blobs.get(key)

    def image(self, key: str) -> np.ndarray:
        """The decoded (read-only) array of the PNG under ``key``."""
        cached = self._cache.get(key)
        if cached is None:
            data = self.blobs.get(key)
            if self.before_decode is not None:
                self.before_decode(data)
            cached = decode_png(data, max_pixels=2**62)
            cached.flags.writeable = False
            self._cache.put(key, cached)
        return cached

    def images(self, document: Document) -> dict[str, np.ndarray]:
        """Every image the document references, decoded."""
        return {key: self.image(key) for key in sorted(document.image_keys())}

    def prepare(self) -> None:
        """The start-up work: migrate the metadata, remove old temporary blob files,
        collect orphans (each waits for, or copes with, other processes doing the same)."""
        self.metadata.migrate()
        self.blobs.clear_temporary(self.orphan_grace_s)
        self.collect_orphans()

    def collect_orphans(self) -> int:
        """Delete blobs that no document references (past the grace); return how many."""
        candidates = list(self.blobs.keys_older_than(self.orphan_grace_s))
        referenced = self.metadata.referenced_blobs()
        return sum(
            self.blobs.delete_if_older(key, self.orphan_grace_s)
            for key in candidates
            if key not in referenced
        )

    def close(self) -> None:
        """Release the back ends."""
        self.metadata.close()


def open_store(
    data_dir: str | os.PathLike[str],
    *,
    database_url: str | None = None,
    pool_size: int = 10,
    orphan_grace_s: float = ORPHAN_GRACE_S,
    quotas: Quotas = NO_QUOTAS,
) -> DocumentStore:
    """The store on ``data_dir`` (created if missing): blobs in ``data_dir/blobs``, and
    metadata in PostgreSQL at ``database_url`` or, without one, in SQLite beside them.

    It connects but does not migrate: call :meth:`DocumentStore.prepare`. Raises
    ``DatabaseUrlError`` or ``DatabaseUnavailableError`` naming what is wrong.
    """
    folder = Path(data_dir)
    metadata: MetadataStore
    if database_url is None:
        metadata = SQLiteMetadataStore(folder / DATABASE_NAME)
    else:  # connects first: a wrong database leaves no folder behind
        metadata = PostgresMetadataStore(database_url, pool_size=pool_size)
    folder.mkdir(parents=True, exist_ok=True)
    blobs = FileBlobStore(folder / BLOBS_NAME)
    return DocumentStore(metadata, blobs, orphan_grace_s=orphan_grace_s, quotas=quotas)


class _ArrayCache:
    """A thread-safe LRU of decoded images, bounded in bytes (blobs never change)."""

    def __init__(self, max_bytes: int) -> None:
        self._max_bytes = max_bytes
        self._items: OrderedDict[str, np.ndarray] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: str) -> np.ndarray | None:
        with self._lock:
            array = self._items.get(key)
            if array is not None:
                self._items.move_to_end(key)
            return array

    def put(self, key: str, array: np.ndarray) -> None:
        if array.nbytes > self._max_bytes:
            return
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return
            self._items[key] = array
            self._bytes += array.nbytes
            while self._bytes > self._max_bytes:
                _, dropped = self._items.popitem(last=False)
                self._bytes -= dropped.nbytes
