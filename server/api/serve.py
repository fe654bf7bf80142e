"""``mock3d serve``: the demo document on first start, then uvicorn on a bound socket.

The socket is bound before the server starts, so ``--port 0`` picks a free port and the
printed URLs carry the real one (tests read it from the first line). With ``workers``
above 1, uvicorn's supervisor runs that many server processes on the one socket (each
with its own store connections and render service) and restarts any that dies.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import os
import socket
from collections.abc import Callable, Iterator
from pathlib import Path

import uvicorn
from uvicorn.supervisors import Multiprocess

from server.api.app import create_app
from server.api.security import new_document_id, new_token, token_digest
from server.api.settings import Settings
from server.api.startup import open_configured_store
from server.scene.demo import build_demo
from server.storage.base import DocumentNotFoundError
from server.storage.codecs import atomic_output
from server.storage.store import DocumentStore

DEMO_FILE = "demo.json"
MAX_WORKERS = 64


@contextlib.contextmanager
def _demo_lock(folder: Path) -> Iterator[None]:
    # processes started together on one data folder make one demo, not one each
    with (folder / f".{DEMO_FILE}.lock").open("wb") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        yield


def ensure_demo(settings: Settings, store: DocumentStore) -> tuple[str, bool] | None:
    """The demo document's id and whether it was made now (on first start).

    Its id and edit token are kept in ``<data dir>/demo.json`` (mode 0600), so that the
    person running the server can edit it. None if the demo was deleted since.
    """
    folder = Path(settings.data_dir)
    record = folder / DEMO_FILE
    with _demo_lock(folder):
        if record.exists():
            document_id = str(json.loads(record.read_text(encoding="utf-8"))["id"])
            try:
                store.get(document_id)
            except DocumentNotFoundError:
                return None
            return document_id, False
        document, images = build_demo(settings.demo_size)
        token = new_token()
        keyed = document.rekeyed(store.put_images(images))
        demo = keyed.model_copy(update={"id": new_document_id()})
        store.create(demo, "unlisted", token_digest(token))
        with atomic_output(record) as handle:
            os.fchmod(handle.fileno(), 0o600)
            handle.write(json.dumps({"id": demo.id, "edit_token": token}).encode("utf-8"))
        return demo.id, True


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # IPPROTO_TCP, not 0: asyncio turns Nagle off (TCP_NODELAY) only on accepted sockets
    # whose proto says TCP, and with Nagle on every answer written in two parts (headers,
    # body) waited for the client's delayed ACK: 40 ms a request on Linux
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    return sock


def check_workers(workers: int) -> None:
    """Raise ``ValueError`` naming the bounds unless ``1 <= workers <= MAX_WORKERS``."""
    if not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"must be from 1 to {MAX_WORKERS} (got {workers})")


def serve(
    settings: Settings, host: str, port: int, say: Callable[[str], None], *, workers: int = 1
) -> None:
    """Connect to the database, bind, make sure the demo exists, print the URLs, and
    serve (in ``workers`` processes) until stopped.

    A wrong database or a bad ``workers`` fails before anything listens.
    """
    check_workers(workers)
    store = open_configured_store(settings)
    try:
        sock = bind(host, port)
        shown = f"[{host}]" if ":" in host else host
        base = f"http://{shown}:{sock.getsockname()[1]}"
        processes = f"; {workers} worker processes" if workers > 1 else ""
        say(f"serving {base}/api/v1 (data in {settings.data_dir}{processes}); Ctrl-C stops")
        if settings.demo:
            store.prepare()
            demo = ensure_demo(settings, store)
            if demo is not None:
                state = "created" if demo[1] else "existing"
                say(f"demo document ({state}): {base}/d/{demo[0]}")
    finally:
        store.close()
    app = functools.partial(create_app, settings)  # picklable: workers are spawned
    config = uvicorn.Config(
        app, factory=True, workers=workers, log_level="info", timeout_graceful_shutdown=5
    )
    if workers == 1:
        uvicorn.Server(config).run(sockets=[sock])
    else:
        Multiprocess(config, sockets=[sock]).run()
