"""bench/bombs.py's promise at a small scale: eight zlib bombs just under the pixel limit,
uploaded and rendered at the largest allowed size at once, leave the server alive with
its peak memory growth (``VmHWM``) under the memory budget; the work past the budget is
503 with Retry-After and gets through on retrying.

Scaled down from the bench (40 MP bombs, 2048² renders, a 6 GiB budget): 1 MP bombs,
128² renders on numpy, a 160 MiB budget.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from bench.bombs import Client, bomb_png, run_client, status_kib
from tests.api.helpers import API, create_document
from tests.api.live import LiveServer

COUNT = 8
MAX_PIXELS = 1_000_000
SIDE = 999  # 998 001 pixels: just under the limit
SIZE = 128
BUDGET = 160 << 20


def test_eight_bombs_render_within_the_budget(tmp_path: Path) -> None:
    """8 bombs at once: every upload 201 and every render 200 in the end (503s retried),
    no other 5xx, the process alive, its peak RSS growth under the budget."""
    env = {
        "MOCK3D_MEMORY_BUDGET_BYTES": str(BUDGET),
        "MOCK3D_MAX_PIXELS": str(MAX_PIXELS),
        "MOCK3D_MAX_RENDER_PX": str(SIZE),
        "MOCK3D_RETRY_AFTER_S": "1",
    }
    args = argparse.Namespace(size=SIZE, fast=True, retries=60, deadline_s=120.0)
    bomb = bomb_png(SIDE)
    with LiveServer(tmp_path / "data", env=env) as server:
        assert server.process is not None
        pid = server.process.pid
        with server.client() as client:  # the first render's imports are no bomb's
            document_id, _ = create_document(client)
            assert client.get(f"{API}/documents/{document_id}/render.png").status_code == 200
        idle = status_kib(pid, "VmRSS") << 10
        clients = [Client(i) for i in range(COUNT)]
        end = time.monotonic() + args.deadline_s
        threads = [
            threading.Thread(target=run_client, args=(c, server.url, bomb, args, end))
            for c in clients
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(args.deadline_s)
        assert server.process.poll() is None, "the server died"
        peak = status_kib(pid, "VmHWM") << 10
    statuses = [status for client in clients for _, status, _ in client.answers]
    sys.stderr.write(  # the figures, shown with -s
        f"\n{COUNT} bombs of {SIDE}²: peak RSS {peak / 1e6:.0f} MB, growth "
        f"{(peak - idle) / 1e6:.0f} MB, budget {BUDGET / 1e6:.0f} MB; "
        f"503s {statuses.count(503)} of {len(statuses)} answers\n"
    )
    assert [c.error for c in clients] == [None] * COUNT
    for client in clients:
        final = [(what, status) for what, status, _ in client.answers if status != 503]
        assert final == [("create", 201), ("upload", 201), ("render", 200)], client.answers
    assert 503 in statuses  # the budget did refuse some of the work at once
    assert peak - idle < BUDGET
