"""The document store: metadata and blobs together, behind their two interfaces.

Writes put blobs first and commit the metadata that references them second, so a crash
between the two leaves an unreferenced blob (collected later), never a reference to a
missing one. :func:`open_embedded` builds the default: SQLite and a blob folder inside
one data folder, created on first start.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from server.scene.model import Document
from server.storage.base import BlobStore, MetadataStore, StoredDocument, Visibility
from server.storage.blobs import FileBlobStore
from server.storage.codecs import decode_png, encode_png
from server.storage.images import Upload
from server.storage.sqlite import SQLiteMetadataStore

DATABASE_NAME = "mock3d.sqlite3"
BLOBS_NAME = "blobs"
ORPHAN_GRACE_S = 3600.0
IMAGE_CACHE_BYTES = 256 << 20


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
    """

    def __init__(
        self,
        metadata: MetadataStore,
        blobs: BlobStore,
        *,
        orphan_grace_s: float = ORPHAN_GRACE_S,
        image_cache_bytes: int = IMAGE_CACHE_BYTES,
    ) -> None:
        self.metadata = metadata
        self.blobs = blobs
        self.orphan_grace_s = orphan_grace_s
        self._cache = _ArrayCache(image_cache_bytes)

    def create(self, document: Document, visibility: Visibility, owner: str) -> StoredDocument:
        """Store a new document at version 1."""
        now = time.time()
        first = document.model_copy(update={"version": 1})
        self.metadata.create(StoredDocument(first, visibility, owner, now, now))
        return self.metadata.get(document.id)

    def get(self, document_id: str) -> StoredDocument:
        """The current document; raises ``DocumentNotFoundError``."""
        return self.metadata.get(document_id)

    def replace(
        self, document: Document, expected_version: int, visibility: Visibility
    ) -> StoredDocument:
        """Commit a new version; raises ``StaleVersionError`` if another write won."""
        return self.metadata.replace(document, expected_version, visibility)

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
            cached = decode_png(self.blobs.get(key), max_pixels=2**62)
            cached.flags.writeable = False
            self._cache.put(key, cached)
        return cached

    def images(self, document: Document) -> dict[str, np.ndarray]:
        """Every image the document references, decoded."""
        return {key: self.image(key) for key in sorted(document.image_keys())}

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


def open_embedded(
    data_dir: str | os.PathLike[str], *, orphan_grace_s: float = ORPHAN_GRACE_S
) -> DocumentStore:
    """The embedded store in ``data_dir`` (created if missing, migrated if old).

    Temporary files of blob writes that a crash interrupted are removed first.
    """
    folder = Path(data_dir)
    folder.mkdir(parents=True, exist_ok=True)
    blobs = FileBlobStore(folder / BLOBS_NAME)
    blobs.clear_temporary()
    metadata = SQLiteMetadataStore(folder / DATABASE_NAME)
    return DocumentStore(metadata, blobs, orphan_grace_s=orphan_grace_s)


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
