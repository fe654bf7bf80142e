"""The load run of issue 16: two server processes on one store, 32 clients for 60 s.

    python bench/load.py [--backend postgresql|sqlite] [--seconds 60] [--warmup-s 5] [--clients 32]
                         [--processes 2] [--documents 4] [--render-backend auto|gl|numpy]
                         [--mix read=0.5,render=0.25,upload=0.1,edit=0.15] [--json OUT]
                         [--raw REQUESTS.jsonl] [--server-root CHECKOUT]

Starts its own PostgreSQL (``initdb`` + ``pg_ctl`` in a temporary folder, as the tests
do; ``--backend sqlite``: the embedded default, one SQLite file in the data folder) and
``--processes`` ``mock3d serve`` processes on loopback ports over that database and one
blob folder, seeds ``--documents`` documents (the demo at 256², the rest a dome layer
each), reads and renders each once through each process (what a process does once: its
render process, GL programs, pooled connections, decoded images), then runs
``--clients`` client threads for ``--warmup-s`` plus ``--seconds``. The table is of the
requests started after the first ``--warmup-s`` (32 clients starting at once on cold
processes; the warm-up's own table is in the JSON), the error counts of all. Each
request picks a kind by ``--mix``, a document and a process at random:

- ``read``: ``GET /documents/{id}``;
- ``render``: ``GET …/render.png`` at 64 to 1024 px wide (mostly small) with a random
  light, so that no render comes from the PNG cache;
- ``upload``: a new dome shape map (64 to 256 px), as a new layer (up to four per
  document) or as a new shape map of such a layer, with ``If-Match``;
- ``edit``: ``PATCH /documents/{id}`` of the title with ``If-Match``.

Writes send the version last seen and retry once on a 412 (with the ETag it carries); a
client told 503 waits as ``Retry-After`` says (at most 2 s) before its next request.
``--server-root DIR`` runs the server of another checkout (``git archive COMMIT | tar -x
-C DIR``): a before/after on the same machine, the same load.
Prints requests/s and, per kind, the count, p50 / p99 latency of every answer, the 503
share and the statuses; writes the table to ``--json`` (bench/load.json). Exits 1 if any
answer is ≥ 500 other than 503 or any request got no answer. Never a test: the figures
belong to the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from loadgen import (  # bench/loadgen.py, beside this file
    ROOT,
    WEIGHTS,
    cluster,
    run_clients,
    seed_documents,
    server_env,
    warm_up,
)
from loadtable import print_table, save, table  # bench/loadtable.py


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
    parser.add_argument("--warmup-s", type=float, default=5.0)
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--documents", type=int, default=4)
    parser.add_argument("--render-backend", choices=("auto", "gl", "numpy"), default="auto")
    parser.add_argument("--mix", type=parse_mix, default=dict(WEIGHTS))
    parser.add_argument("--json", type=Path, default=Path(__file__).with_name("load.json"))
    parser.add_argument("--raw", type=Path, help="also every request, one JSON object a line")
    parser.add_argument(
        "--server-root",
        type=Path,
        default=ROOT,
        help="the checkout whose server runs (another commit's, for a before/after)",
    )
    args = parser.parse_args()
    if not (0 < args.seconds <= 3600 and 1 <= args.clients <= 256 and 1 <= args.processes <= 8):
        parser.error("--seconds in (0, 3600], --clients 1 to 256, --processes 1 to 8")
    load_start = [round(x, 2) for x in os.getloadavg()]  # others' work on the machine
    with tempfile.TemporaryDirectory(prefix="mock3d-load-") as folder:
        env = server_env(args.render_backend)
        servers_of = cluster(Path(folder), args.backend, args.processes, env, args.server_root)
        with servers_of as (servers, _):
            urls = [server.url for server in servers]
            seeds = seed_documents(urls[0], args.documents)
            warm_up(urls, seeds)
            print(f"{len(servers)} processes ({args.backend}), {len(seeds)} documents seeded")
            log, elapsed = run_clients(
                args.clients, lambda: urls, seeds, args.warmup_s + args.seconds, kinds=args.mix
            )
    start = log.started + args.warmup_s
    summary = table([r for r in log.results if r.started >= start], args.seconds)
    # the requests in flight at the end are waited for: renders up to the request deadline
    summary["drain_s"] = round(elapsed - args.warmup_s - args.seconds, 1)
    summary["warmup"] = table([r for r in log.results if r.started < start], args.warmup_s)
    # the errors of the whole run, the warm-up's included
    summary["server_errors"] += summary["warmup"]["server_errors"]
    summary["no_answer"] += summary["warmup"]["no_answer"]
    summary["run"] = {
        "command": " ".join(["python", "bench/load.py", *sys.argv[1:]]),
        "backend": args.backend,
        "processes": args.processes,
        "clients": args.clients,
        "render_backend": args.render_backend,
        "server_root": str(args.server_root),
        "mix": args.mix,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "load_average": {"start": load_start, "end": [round(x, 2) for x in os.getloadavg()]},
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    print_table(summary)
    warm = summary["warmup"]
    reads = warm["kinds"].get("read", {"p50_ms": None, "p99_ms": None})
    print(
        f"warm-up (first {args.warmup_s:g} s, not in the table): {warm['requests']} requests, "
        f"reads p50 {reads['p50_ms']} ms, p99 {reads['p99_ms']} ms"
    )
    save(args.json, summary)
    if args.raw:
        lines = (json.dumps(dataclasses.asdict(result)) for result in log.results)
        args.raw.write_text("".join(f"{line}\n" for line in lines), encoding="utf-8")
    print(f"saved {args.json}")
    return 1 if summary["server_errors"] or summary["no_answer"] else 0


if __name__ == "__main__":
    sys.exit(main())
