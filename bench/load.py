"""The load run of issue 16: two server processes on one store, 32 clients for 60 s.

    python bench/load.py [--backend postgresql|sqlite] [--seconds 60] [--clients 32]
                         [--processes 2] [--documents 4] [--render-backend auto|gl|numpy]
                         [--mix read=0.5,render=0.25,upload=0.1,edit=0.15] [--json OUT]

Starts its own PostgreSQL (``initdb`` + ``pg_ctl`` in a temporary folder, as the tests
do; ``--backend sqlite``: the embedded default, one SQLite file in the data folder) and
``--processes`` ``mock3d serve`` processes on loopback ports over that database and one
blob folder, seeds ``--documents`` documents (the demo at 256², the rest a dome layer
each), then runs ``--clients`` client threads for ``--seconds``. Each request picks a
kind by ``--mix``, a document and a process at random:

- ``read``: ``GET /documents/{id}``;
- ``render``: ``GET …/render.png`` at 64 to 1024 px wide (mostly small) with a random
  light, so that no render comes from the PNG cache;
- ``upload``: a new dome shape map (64 to 256 px), as a new layer (up to four per
  document) or as a new shape map of such a layer, with ``If-Match``;
- ``edit``: ``PATCH /documents/{id}`` of the title with ``If-Match``.

Writes send the version last seen and retry once on a 412 (with the ETag it carries).
Prints requests/s and, per kind, the count, p50 / p99 latency of every answer, the 503
share and the statuses; writes the table to ``--json`` (bench/load.json). Exits 1 if any
answer is ≥ 500 other than 503 or any request got no answer. Never a test: the figures
belong to the machine.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

from loadgen import (  # bench/loadgen.py, beside this file
    ROOT,
    WEIGHTS,
    cluster,
    print_table,
    run_clients,
    save,
    seed_documents,
    server_env,
    table,
)


def parse_mix(text: str) -> dict[str, float]:
    """``read=0.5,render=0.25`` → ``{"read": 0.5, "render": 0.25}`` (known kinds only)."""
    mix: dict[str, float] = {}
    for part in text.split(","):
        kind, _, weight = part.partition("=")
        if kind not in WEIGHTS:
            raise argparse.ArgumentTypeError(f"unknown kind {kind!r}; kinds: {', '.join(WEIGHTS)}")
        mix[kind] = float(weight)
    return mix


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--backend", choices=("postgresql", "sqlite"), default="postgresql")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--documents", type=int, default=4)
    parser.add_argument("--render-backend", choices=("auto", "gl", "numpy"), default="auto")
    parser.add_argument("--mix", type=parse_mix, default=dict(WEIGHTS))
    parser.add_argument("--json", type=Path, default=Path(__file__).with_name("load.json"))
    parser.add_argument(
        "--server-root",
        type=Path,
        default=ROOT,
        help="the checkout whose server runs (another commit's, for a before/after)",
    )
    args = parser.parse_args()
    if not (0 < args.seconds <= 3600 and 1 <= args.clients <= 256 and 1 <= args.processes <= 8):
        parser.error("--seconds in (0, 3600], --clients 1 to 256, --processes 1 to 8")
    with tempfile.TemporaryDirectory(prefix="mock3d-load-") as folder:
        env = server_env(args.render_backend)
        servers_of = cluster(Path(folder), args.backend, args.processes, env, args.server_root)
        with servers_of as (servers, _):
            urls = [server.url for server in servers]
            seeds = seed_documents(urls[0], args.documents)
            print(f"{len(servers)} processes ({args.backend}), {len(seeds)} documents seeded")
            log, elapsed = run_clients(
                args.clients, lambda: urls, seeds, args.seconds, kinds=args.mix
            )
    summary = table(log.results, elapsed)
    summary["run"] = {
        "command": " ".join(["python", "bench/load.py", *sys.argv[1:]]),
        "backend": args.backend,
        "processes": args.processes,
        "clients": args.clients,
        "render_backend": args.render_backend,
        "server_root": str(args.server_root),
        "mix": args.mix,
        "machine": f"{platform.machine()}, {platform.node()}",
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    print_table(summary)
    save(args.json, summary)
    print(f"saved {args.json}")
    return 1 if summary["server_errors"] or summary["no_answer"] else 0


if __name__ == "__main__":
    sys.exit(main())
