"""The store's start-up: connect at once, migrate in the background.

Connecting is quick and its failure fatal (a wrong URL, password or host stops the
process with a message naming the database), so it happens before the server starts.
Migrating may take long, or wait for another process that is migrating the same
database; meanwhile the server already answers: ``/health`` (alive) says the database
is reachable, ``/ready`` says 503 until the migrations and the orphan collection are
done, and requests that need the store wait for them, at most :data:`READY_WAIT_S`.
"""

from __future__ import annotations

import logging
import threading
from typing import Literal

from server.api.admission import hold
from server.api.settings import Settings
from server.storage.base import MetadataStore, Quotas
from server.storage.codecs import decode_bytes
from server.storage.store import DocumentStore, open_store

log = logging.getLogger("mock3d.api")
#: how long a request waits for the start-up work before it is answered 503
READY_WAIT_S = 30.0
State = Literal["migrating", "ready", "failed"]


def open_configured_store(settings: Settings) -> DocumentStore:
    """The store ``settings`` name (connected, not migrated)."""
    url = settings.database_url.get_secret_value() if settings.database_url else None
    store = open_store(
        settings.data_dir,
        database_url=url,
        pool_size=settings.database_pool_size,
        orphan_grace_s=settings.orphan_grace_s,
        quotas=Quotas(
            max_documents_per_token=settings.max_documents_per_token,
            max_document_bytes=settings.max_document_bytes,
            max_layers=settings.max_layers,
        ),
    )
    store.before_decode = _hold_stored_decode
    return store


def _hold_stored_decode(png: bytes) -> None:
    """Hold, for the rest of the request, what decoding a stored image takes (from its
    header): renders, exports and size checks decode stored blobs that the image cache
    no longer holds, and retried requests for large images would decode them side by
    side beyond the budget."""
    hold(decode_bytes(png, max_pixels=2**62), "decoding a stored image")


class StoreGate:
    """``store`` behind its start-up work (:meth:`DocumentStore.prepare`), run on a
    thread of its own once :meth:`start` is called."""

    def __init__(self, store: DocumentStore) -> None:
        self._store = store
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._prepare, name="mock3d-start", daemon=True)
        self.failure: str | None = None

    def start(self) -> None:
        """Begin the start-up work."""
        self._thread.start()

    def _prepare(self) -> None:
        try:
            self._store.prepare()
        except Exception as error:  # reported by /ready and the log; the process lives on
            self.failure = f"{type(error).__name__}: {error}"
            log.exception("the store's start-up failed")
        finally:
            self._done.set()

    @property
    def state(self) -> State:
        """Where the start-up work is."""
        if not self._done.is_set():
            return "migrating"
        return "failed" if self.failure is not None else "ready"

    @property
    def metadata(self) -> MetadataStore:
        """The metadata store, ready or not (for health checks: its kind, a ping)."""
        return self._store.metadata

    def wait(self, timeout_s: float) -> DocumentStore | None:
        """The store once ready, waiting at most ``timeout_s``; None if it is not."""
        self._done.wait(timeout_s)
        return self._store if self.state == "ready" else None

    def close(self) -> None:
        """Close the store (a migration still waiting then fails with it)."""
        self._store.close()
        self._thread.join(5.0)
