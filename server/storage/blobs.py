"""A content-addressed blob store on disk: the embedded default :class:`BlobStore`.

Each blob is the file ``<root>/<first two hex digits>/<sha256 hex>``. A blob is written
to a temporary file beside its final name, fsynced and renamed into place
(:func:`~server.storage.codecs.atomic_output`), so a blob that can be seen is complete:
a crash leaves at most a dot-named temporary file, which no lookup ever returns and
:meth:`FileBlobStore.clear_temporary` removes. Identical bytes are stored once; putting
them again only refreshes the file's time, which keeps a blob that is about to be
referenced away from orphan collection.

One server process owns a data folder: the lock that makes :meth:`put` and
:meth:`delete_if_older` atomic with respect to each other is a thread lock.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from server.storage.base import BlobNotFoundError
from server.storage.codecs import atomic_output

_KEY = re.compile(r"^[0-9a-f]{64}$")
_PREFIX = re.compile(r"^[0-9a-f]{2}$")


def blob_key(data: bytes) -> str:
    """The key of ``data``: the lowercase hex SHA-256 of its bytes."""
    return hashlib.sha256(data).hexdigest()


def is_blob_key(key: str) -> bool:
    """Whether ``key`` has the form of a blob key (64 lowercase hex digits)."""
    return bool(_KEY.match(key))


class FileBlobStore:
    """Blobs as files under ``root`` (created if missing)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()

    def _path(self, key: str) -> Path:
        if not is_blob_key(key):
            raise BlobNotFoundError(key)
        return self.root / key[:2] / key

    def put(self, data: bytes) -> str:
        """Store ``data`` durably; return its key (equal bytes are stored once)."""
        key = blob_key(data)
        path = self._path(key)
        with self._lock:
            if path.exists():
                os.utime(path)
                return key
        path.parent.mkdir(exist_ok=True)
        with atomic_output(path) as handle:
            handle.write(data)
        return key

    def get(self, key: str) -> bytes:
        """The bytes stored under ``key``."""
        try:
            return self._path(key).read_bytes()
        except FileNotFoundError as error:
            raise BlobNotFoundError(key) from error

    def exists(self, key: str) -> bool:
        """Whether ``key`` is stored."""
        return is_blob_key(key) and self._path(key).is_file()

    def keys(self) -> Iterator[str]:
        """Every stored key (temporary files excluded)."""
        for folder in sorted(self.root.iterdir()):
            if folder.is_dir() and _PREFIX.match(folder.name):
                for path in sorted(folder.iterdir()):
                    if is_blob_key(path.name) and path.name.startswith(folder.name):
                        yield path.name

    def keys_older_than(self, age_s: float) -> Iterator[str]:
        """Keys whose file was last put at least ``age_s`` seconds ago."""
        limit = time.time() - age_s
        for key in self.keys():
            with contextlib.suppress(FileNotFoundError):
                if self._path(key).stat().st_mtime <= limit:
                    yield key

    def delete_if_older(self, key: str, age_s: float) -> bool:
        """Delete ``key`` if it was last put at least ``age_s`` seconds ago."""
        path = self._path(key)
        with self._lock:
            try:
                if path.stat().st_mtime > time.time() - age_s:
                    return False
                path.unlink()
            except FileNotFoundError:
                return False
        return True

    def temporary_files(self) -> list[Path]:
        """Temporary files that interrupted writes left behind."""
        return sorted(self.root.glob("*/.*.tmp"))

    def clear_temporary(self) -> int:
        """Remove the temporary files of interrupted writes; return how many."""
        removed = 0
        for path in self.temporary_files():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed += 1
        return removed
