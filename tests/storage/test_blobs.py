"""Tests for server/storage/blobs.py: content addressing, atomic writes, collection."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time

import pytest

from server.storage import blobs
from server.storage.base import BlobNotFoundError
from server.storage.blobs import FileBlobStore, blob_key, is_blob_key


def test_blob_store_put_get_round_trip(tmp_path):
    """put returns the SHA-256 of the bytes; get returns them; the file is named by it."""
    store = FileBlobStore(tmp_path / "blobs")
    key = store.put(b"hello")
    assert key == hashlib.sha256(b"hello").hexdigest() == blob_key(b"hello")
    assert store.get(key) == b"hello" and store.exists(key)
    assert (tmp_path / "blobs" / key[:2] / key).read_bytes() == b"hello"


def test_blob_store_stores_identical_bytes_once(tmp_path):
    """Putting the same bytes twice gives one file and the same key."""
    store = FileBlobStore(tmp_path)
    assert store.put(b"x" * 10) == store.put(b"x" * 10)
    assert list(store.keys()) == [blob_key(b"x" * 10)]


def test_blob_store_refuses_keys_that_are_not_hashes(tmp_path):
    """A key that is not 64 hex digits is simply absent (no path traversal)."""
    store = FileBlobStore(tmp_path)
    for key in ("../etc/passwd", "AB" * 32, "", "0" * 63):
        assert not is_blob_key(key) or key == ""
        assert not store.exists(key)
        with pytest.raises(BlobNotFoundError):
            store.get(key)


def test_blob_store_kill_during_write_leaves_no_visible_blob(tmp_path):
    """A process SIGKILLed between write and rename leaves only a temporary file."""
    root = tmp_path / "blobs"
    script = f"""
import os, signal
from server.storage.blobs import FileBlobStore
os.fsync = lambda fd: os.kill(os.getpid(), signal.SIGKILL)
FileBlobStore({str(root)!r}).put(b"half" * 1000)
"""
    result = subprocess.run([sys.executable, "-c", script], timeout=60, check=False)
    assert result.returncode == -9
    store = FileBlobStore(root)
    assert list(store.keys()) == [] and not store.exists(blob_key(b"half" * 1000))
    assert len(store.temporary_files()) == 1
    assert store.clear_temporary(3600) == 0, "a young temporary file may be a write in progress"
    assert store.clear_temporary(0) == 1 and store.temporary_files() == []


def test_blob_store_delete_if_older_respects_age(tmp_path):
    """A blob put just now survives a grace of an hour and goes with a grace of zero."""
    store = FileBlobStore(tmp_path)
    key = store.put(b"orphan")
    assert list(store.keys_older_than(3600)) == []
    assert not store.delete_if_older(key, 3600) and store.exists(key)
    old = time.time() - 7200
    os.utime(store.root / key[:2] / key, (old, old))
    assert list(store.keys_older_than(3600)) == [key]
    assert store.delete_if_older(key, 3600) and not store.exists(key)
    assert not store.delete_if_older(key, 0)


def test_blob_store_put_again_refreshes_age(tmp_path):
    """Putting an existing blob again makes it young (it is about to be referenced)."""
    store = FileBlobStore(tmp_path)
    key = store.put(b"again")
    old = time.time() - 7200
    os.utime(store.root / key[:2] / key, (old, old))
    store.put(b"again")
    assert list(store.keys_older_than(3600)) == []


def _aged(store: FileBlobStore, data: bytes) -> str:
    """Put ``data`` and make it two hours old (an orphan past its grace)."""
    key = store.put(data)
    old = time.time() - 7200
    os.utime(store.root / key[:2] / key, (old, old))
    return key


def test_blob_store_put_just_before_a_deletion_keeps_the_blob(tmp_path, monkeypatch):
    """Another process's put refreshes an old orphan just before delete_if_older moves it:
    the moved file is young, so it goes back, and the blob stays."""
    store, other = FileBlobStore(tmp_path), FileBlobStore(tmp_path)
    key = _aged(store, b"wanted again")
    real_rename = os.rename

    def put_first(source, target):
        if str(target).endswith(".tmp"):
            assert other.put(b"wanted again") == key
        real_rename(source, target)

    monkeypatch.setattr(blobs.os, "rename", put_first)
    assert not store.delete_if_older(key, 3600)
    assert store.get(key) == b"wanted again" and store.temporary_files() == []


def test_blob_store_put_just_after_a_deletion_moved_it_keeps_the_blob(tmp_path, monkeypatch):
    """Another process's put right after delete_if_older moved an old orphan away finds
    nothing to refresh and writes the blob anew: the deletion removes only the old copy."""
    store, other = FileBlobStore(tmp_path), FileBlobStore(tmp_path)
    key = _aged(store, b"wanted again")
    real_rename = os.rename

    def put_after(source, target):
        real_rename(source, target)
        if str(target).endswith(".tmp"):
            assert other.put(b"wanted again") == key

    monkeypatch.setattr(blobs.os, "rename", put_after)
    assert store.delete_if_older(key, 3600)
    assert store.get(key) == b"wanted again" and store.temporary_files() == []
