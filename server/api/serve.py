"""``mock3d serve``: the demo document on first start, then uvicorn on a bound socket.

The socket is bound before the server starts, so ``--port 0`` picks a free port and the
printed URLs carry the real one (tests read it from the first line).
"""

from __future__ import annotations

import json
import os
import socket
from collections.abc import Callable
from pathlib import Path

import uvicorn

from server.api.app import create_app
from server.api.security import new_document_id, new_token, token_digest
from server.api.settings import Settings
from server.scene.demo import build_demo
from server.storage.base import DocumentNotFoundError
from server.storage.codecs import atomic_output
from server.storage.store import open_embedded

DEMO_FILE = "demo.json"


def ensure_demo(settings: Settings) -> tuple[str, bool] | None:
    """The demo document's id and whether it was made now (on first start).

    Its id and edit token are kept in ``<data dir>/demo.json`` (mode 0600), so that the
    person running the server can edit it. None if the demo was deleted since.
    """
    record = Path(settings.data_dir) / DEMO_FILE
    store = open_embedded(settings.data_dir, orphan_grace_s=settings.orphan_grace_s)
    try:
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
    finally:
        store.close()


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
        sock.listen(128)
    except OSError:
        sock.close()
        raise
    return sock


def serve(settings: Settings, host: str, port: int, say: Callable[[str], None]) -> None:
    """Bind, make sure the demo exists, print the URLs, and serve until stopped."""
    sock = bind(host, port)
    shown = f"[{host}]" if ":" in host else host
    base = f"http://{shown}:{sock.getsockname()[1]}"
    say(f"serving {base}/api/v1 (data in {settings.data_dir}); Ctrl-C stops")
    demo = ensure_demo(settings) if settings.demo else None
    if demo is not None:
        state = "created" if demo[1] else "existing"
        say(f"demo document ({state}): {base}/d/{demo[0]}")
    config = uvicorn.Config(create_app(settings), log_level="info", timeout_graceful_shutdown=5)
    uvicorn.Server(config).run(sockets=[sock])
