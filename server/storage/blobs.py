"""A content-addressed blob store on disk: the embedded default :class:`BlobStore`.

Each blob is the file ``<root>/<first two hex digits>/<sha256 hex>``. A blob is written
to a temporary file beside its final name, fsynced and renamed into place
(:func:`~server.storage.codecs.atomic_output`), so a blob that can be seen is complete:
a crash leaves at most a dot-named temporary file, which no lookup ever returns and
:meth:`FileBlobStore.clear_temporary` removes once it is old. Identical bytes are stored
once; putting them again only refreshes the file's time, which keeps a blob that is
about to be referenced away from orphan collection.

Several processes (on one machine, or on several that mount the folder) may share a
root, so nothing here relies on a lock one process holds: :meth:`put` and
:meth:`delete_if_older` agree through renames, which are atomic (see
:meth:`delete_if_older`), and a temporary file is only removed once nobody can still be
writing it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import secrets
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

    def _path(self, key: str) -> Path:
        if not is_blob_key(key):
            raise BlobNotFoundError(key)
        return self.root / key[:2] / key

    def put(self, data: bytes) -> str:
        """Store ``data`` durably; return its key (equal bytes are stored once)."""
        key = blob_key(data)
        path = self._path(key)
        with contextlib.suppress(FileNotFoundError):
            os.utime(path)  # fails if absent, or if a deletion has just moved it away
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

    def size(self, key: str) -> int:
        """The byte length of the blob under ``key``."""
        try:
            return self._path(key).stat().st_size
        except FileNotFoundError as error:
            raise BlobNotFoundError(key) from error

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
        """Delete ``key`` if it was last put at least ``age_s`` seconds ago.

        The blob is first renamed to a temporary name, then its age is read there: a
        :meth:`put` that refreshed it before the rename shows in that age (it is put
        back), and one after the rename finds no file to refresh and writes the blob
        anew. Either way a put that returned leaves the blob in place (absent, in the
        first case, for the moment between the two renames).
        """
        path = self._path(key)
        moved = path.with_name(f".{key}.{secrets.token_hex(4)}.tmp")
        try:
            os.rename(path, moved)
        except FileNotFoundError:
            return False
        try:
            if moved.stat().st_mtime > time.time() - age_s:
                os.rename(moved, path)  # equal bytes if a put wrote it again meanwhile
                return False
            moved.unlink()
        except FileNotFoundError:  # another process's clear_temporary took it: old
            pass
        return True

    def temporary_files(self) -> list[Path]:
        """Temporary files: writes and deletions in progress, or interrupted."""
        return sorted(self.root.glob("*/.*.tmp"))

    def clear_temporary(self, age_s: float) -> int:
        """Remove temporary files last written at least ``age_s`` seconds ago (left by
        interrupted writes); return how many.

        A younger one may belong to a write in progress in another process.
        """
        removed, limit = 0, time.time() - age_s
        for path in self.temporary_files():
            with contextlib.suppress(FileNotFoundError):
                if path.stat().st_mtime <= limit:
                    path.unlink()
                    removed += 1
        return removed
