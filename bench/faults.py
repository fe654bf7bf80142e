"""The fault runs of issue 16: SIGKILL a server process under load, restart the database.

    python bench/faults.py [--kills 20] [--clients 32] [--gap-s 0.5 4] [--down-s 10]
                           [--parts kills database] [--seed 0] [--json OUT]

Both parts run against two ``mock3d serve`` processes on one PostgreSQL (started here,
as the tests start it) and one blob folder, under the load of bench/load.py (reads,
renders, uploads, edits with If-Match, split across both processes):

- ``kills``: ``--kills`` times, after a random ``--gap-s`` pause, process B is sent
  SIGKILL and started again on its port (it answers /ready before the next pause).
  Process A must answer every request: no answer ≥ 500 other than 503, no request left
  without an answer.
- ``database``: once, PostgreSQL stops (``pg_ctl stop -m fast``) for ``--down-s`` and
  starts again. Requests made while it is down must be answered 503 problem+json (none
  past the request deadline); from :data:`SETTLE_S` after it is back none may be a
  database 503, and none at all ≥ 500 other than 503 or without an answer (the load's
  own 503s, a full render queue, stay allowed).

Every write answered 2xx is recorded with the version it made (its ETag) and what it
set (a title, a layer's shape-map key); writes with no answer (a refused connection
aside: nothing was sent) or an answer ≥ 500 are recorded as of unknown outcome. After
each part, :func:`verify` checks the store: every blob hashes to its name; every
document loads and validates, and every image it references is there and decodes; no
layer lacks its shape map; no version was acknowledged twice; each document's version
lies between the writes acknowledged and those plus the unknown ones; each title and
shape map is the last acknowledged or an unknown one; the versions each client saw
never went back. Prints the counts, writes them to ``--json`` (bench/faults.json) and
exits 1 if any check failed.
"""

from __future__ import annotations

import argparse
import hashlib
import random
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx2
import psycopg
from loadgen import (  # bench/loadgen.py, beside this file
    API,
    REQUEST_TIMEOUT_S,
    Log,
    Result,
    Seed,
    cluster,
    run_clients,
    seed_documents,
    server_env,
)
from loadtable import print_table, save, table  # bench/loadtable.py

from server.storage.store import open_store
from tests.api.live import LiveServer
from tests.postgres import PostgresServer

#: the most seconds a part's load may run, whatever happens
MAX_PART_S = 1800.0
#: seconds after the database is back within which a process may still say it is not
#: (it asks again at most every second: PROBE_INTERVAL_S)
SETTLE_S = 2.0


def _load_beside(
    action: Callable[[], None], servers: list[LiveServer], seeds: list[Seed], clients: int
) -> tuple[Log, float]:
    """``clients`` loading ``servers`` while ``action`` runs on a thread of its own; the
    load stops when it returns (or raises). The load's log and its seconds."""
    stop, log = threading.Event(), Log()
    urls = [server.url for server in servers]

    def side() -> None:
        try:
            action()
        finally:
            stop.set()

    thread = threading.Thread(target=side, daemon=True)
    thread.start()
    _, elapsed = run_clients(clients, lambda: urls, seeds, MAX_PART_S, log=log, stop=stop)
    thread.join(60)
    return log, elapsed


def kill_part(
    servers: list[LiveServer], seeds: list[Seed], args: argparse.Namespace
) -> dict[str, Any]:
    """SIGKILL process B ``--kills`` times under load, restarting it each time."""
    victim, rng = servers[1], random.Random(args.seed)
    kills: list[float] = []

    def killer() -> None:
        for _ in range(args.kills):
            time.sleep(rng.uniform(*args.gap_s))
            killed = time.monotonic()
            victim.kill()
            victim.start()  # the same port; returns once /ready is 200
            kills.append(round(time.monotonic() - killed, 2))

    log, elapsed = _load_beside(killer, servers, seeds, args.clients)
    by_server = {
        name: table([r for r in log.results if r.server == index], elapsed)
        for index, name in enumerate(("A (kept)", "B (killed)"))
    }
    return {
        "kills": len(kills),
        "restart_s": {"min": min(kills, default=0), "max": max(kills, default=0)},
        "load": table(log.results, elapsed),
        "by_server": by_server,
        "kept_failures": by_server["A (kept)"]["server_errors"]
        + by_server["A (kept)"]["no_answer"],
        "log": log,
    }


def database_part(
    servers: list[LiveServer],
    seeds: list[Seed],
    database: PostgresServer,
    args: argparse.Namespace,
) -> dict[str, Any]:
    """Stop PostgreSQL for ``--down-s`` under load, then start it again."""
    marks: dict[str, float] = {}

    def restarter() -> None:
        time.sleep(args.before_s)
        marks["halt"] = time.monotonic()
        database.halt()
        marks["down"] = time.monotonic()
        time.sleep(args.down_s)
        marks["resume"] = time.monotonic()
        database.resume()
        marks["up"] = time.monotonic()
        time.sleep(args.after_s)

    log, elapsed = _load_beside(restarter, servers, seeds, args.clients)
    phases: dict[str, list[Result]] = defaultdict(list)
    for result in log.results:
        phases[_phase(result, marks)].append(result)
    down = phases["down"]
    after = sorted(phases["after"], key=lambda r: r.started)
    first_ok = next((r.started for r in after if 200 <= r.status < 300), None)
    database_503 = [
        r.started - marks["up"] for r in after if r.problem in ("database-unavailable", "not-ready")
    ]
    return {
        "down_s": round(marks["resume"] - marks["down"], 1),
        "phases": {
            name: table(items, _span(name, marks, log.started, elapsed))
            for name, items in sorted(phases.items())
        },
        "down_not_503": sum(r.status != 503 for r in down),
        "down_not_problem_json": sum(r.status == 503 and not r.problem for r in down),
        "down_max_latency_s": round(max((r.latency_s for r in down), default=0.0), 2),
        "first_success_after_up_s": (
            round(first_ok - marks["up"], 2) if first_ok is not None else None
        ),
        "last_database_503_after_up_s": round(max(database_503, default=0.0), 2),
        "after_database_503_past_settle": sum(t > SETTLE_S for t in database_503),
        "after_server_errors": sum(r.status >= 500 and r.status != 503 for r in after),
        "after_no_answer": sum(not r.status for r in after),
        "log": log,
    }


def _span(name: str, marks: dict[str, float], started: float, elapsed: float) -> float:
    """The seconds of a phase, for its requests/s."""
    end = started + elapsed
    spans = {
        "before": marks["halt"] - started,
        "down": marks["resume"] - marks["down"],
        "after": end - marks["up"],
    }
    return max(spans.get(name, elapsed), 1e-3)


def _phase(result: Result, marks: dict[str, float]) -> str:
    """Where a request falls: wholly before the stop, wholly while the database was
    down, after it was back, or across an edge."""
    end = result.started + result.latency_s
    if end < marks["halt"]:
        return "before"
    if result.started >= marks["down"] and end <= marks["resume"]:
        return "down"
    if result.started >= marks["up"]:
        return "after"
    return "edges"


def verify(log: Log, seeds: list[Seed], data: Path, url: str, api: str) -> dict[str, Any]:
    """The checks of the module docstring; ``failures`` lists what failed."""
    failures: list[str] = []
    blobs = _check_blobs(data / "blobs", failures)
    documents = _check_documents(data, url, failures)
    finals = {}
    with httpx2.Client(base_url=api, timeout=60) as client:
        for seed in seeds:
            response = client.get(f"{API}/documents/{seed.document_id}")
            if response.status_code != 200:
                failures.append(f"{seed.document_id}: GET {response.status_code}")
                continue
            finals[seed.document_id] = response.json()
    _check_acks(log, seeds, finals, blobs, failures)
    _check_monotonic(log, failures)
    return {
        "blobs": len(blobs),
        "documents": documents,
        "acknowledged_writes": len(log.acks),
        "unknown_writes": len(log.unknown),
        "failures": failures,
    }


def _check_blobs(root: Path, failures: list[str]) -> set[str]:
    """Every blob (not the dot-named temporary files) hashes to its name."""
    names = set()
    for path in sorted(root.glob("??/*")):
        if path.name.startswith("."):
            continue
        if hashlib.sha256(path.read_bytes()).hexdigest() != path.name:
            failures.append(f"blob {path.name}: its bytes hash otherwise")
        names.add(path.name)
    return names


def _check_documents(data: Path, url: str, failures: list[str]) -> int:
    """Every document row loads and validates; its images are there and decode; every
    layer row has its shape map."""
    store = open_store(data, database_url=url)
    try:
        with psycopg.connect(url) as connection:
            ids = [row[0] for row in connection.execute("SELECT id FROM documents")]
            shapeless = connection.execute(
                "SELECT count(*) FROM layers WHERE NOT EXISTS (SELECT 1 FROM channels"
                " WHERE channels.document_id = layers.document_id"
                " AND channels.layer_id = layers.id AND kind = 'shape')"
            ).fetchone()
        if shapeless is not None and shapeless[0]:
            failures.append(f"{shapeless[0]} layer rows without a shape map")
        for document_id in ids:
            try:
                document = store.get(document_id).document
                for key in document.image_keys():
                    store.image(key)
            except Exception as error:  # any failure to load is a finding
                failures.append(f"document {document_id}: {type(error).__name__}: {error}")
        return len(ids)
    finally:
        store.close()


def _check_acks(
    log: Log, seeds: list[Seed], finals: dict[str, Any], blobs: set[str], failures: list[str]
) -> None:
    """No version acknowledged twice; versions within acknowledged + unknown writes; the
    last acknowledged value of each title and shape map there (or an unknown one)."""
    counts = Counter((ack.document_id, ack.version) for ack in log.acks)
    twice = [key for key, n in counts.items() if n > 1]
    failures.extend(f"{d} version {v} acknowledged twice (a lost update)" for d, v in twice)
    unknown: dict[tuple[str, str], set[str]] = defaultdict(set)
    for document_id, slot, value in log.unknown:
        unknown[(document_id, slot)].add(value)
    for seed in seeds:
        final = finals.get(seed.document_id)
        if final is None:
            continue
        acks = [a for a in log.acks if a.document_id == seed.document_id]
        unknowns = sum(d == seed.document_id for d, _, _ in log.unknown)
        made = final["version"] - seed.version
        if not len(acks) <= made <= len(acks) + unknowns:
            failures.append(
                f"{seed.document_id}: {made} writes made, {len(acks)} acknowledged, "
                f"{unknowns} unknown"
            )
        layers = {layer["id"]: layer for layer in final["document"]["layers"]}
        last: dict[str, Any] = {}
        for ack in sorted(acks, key=lambda a: a.version):
            last[ack.slot] = ack
            if ack.slot.startswith("layer:") and ack.value not in blobs:
                failures.append(f"{seed.document_id}: acknowledged blob {ack.value} missing")
        for slot, ack in last.items():
            if slot == "title":
                now = final["document"]["title"]
            else:
                layer = layers.get(slot.partition(":")[2])
                now = layer["channels"]["shape"] if layer else None
            if now != ack.value and now not in unknown[(seed.document_id, slot)]:
                failures.append(
                    f"{seed.document_id} {slot}: {now!r}, acknowledged {ack.value!r} "
                    f"at version {ack.version}"
                )


def _check_monotonic(log: Log, failures: list[str]) -> None:
    """The versions each client saw of each document never went back."""
    seen: dict[tuple[int, str], int] = {}
    for client, document_id, version in log.seen:
        before = seen.get((client, document_id), 0)
        if version < before:
            failures.append(f"client {client} saw {document_id} at {version} after {before}")
        seen[(client, document_id)] = max(before, version)


def _report(name: str, part: dict[str, Any], check: dict[str, Any]) -> None:
    print(f"\n== {name} ==")
    for key, value in part.items():
        if key in ("load", "by_server", "phases", "log"):
            continue
        print(f"{key}: {value}")
    for title, summary in {**part.get("by_server", {}), **part.get("phases", {})}.items():
        print(f"-- {title}")
        print_table(summary)
    print(
        f"checked: {check['blobs']} blobs, {check['documents']} documents, "
        f"{check['acknowledged_writes']} acknowledged writes, {check['unknown_writes']} of "
        f"unknown outcome; {len(check['failures'])} failures"
    )
    for failure in check["failures"][:20]:
        print(f"  FAILED {failure}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--gap-s", type=float, nargs=2, default=(0.5, 4.0))
    parser.add_argument("--before-s", type=float, default=10.0)
    parser.add_argument("--down-s", type=float, default=10.0)
    parser.add_argument("--after-s", type=float, default=15.0)
    parser.add_argument("--parts", nargs="+", choices=("kills", "database"), default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=Path(__file__).with_name("faults.json"))
    args = parser.parse_args()
    parts = args.parts or ["kills", "database"]
    if not (0 <= args.kills <= 200 and 1 <= args.clients <= 256 and 0 < args.down_s <= 120):
        parser.error("--kills 0 to 200, --clients 1 to 256, --down-s in (0, 120]")
    report: dict[str, Any] = {
        "run": {"command": " ".join(["python", "bench/faults.py", *sys.argv[1:]])},
        "request_timeout_s": REQUEST_TIMEOUT_S,
    }
    failed = False
    with tempfile.TemporaryDirectory(prefix="mock3d-faults-") as folder:
        env = server_env("auto")
        with cluster(Path(folder), "postgresql", 2, env) as (servers, database):
            assert database is not None
            seeds = seed_documents(servers[0].url, 4)
            for name in parts:
                if name == "kills":
                    part = kill_part(servers, seeds, args)
                    failed |= part["kept_failures"] > 0 or part["kills"] < args.kills
                else:
                    part = database_part(servers, seeds, database, args)
                    failed |= part["down_not_503"] + part["down_not_problem_json"] > 0
                    failed |= part["down_max_latency_s"] > REQUEST_TIMEOUT_S + 5
                    failed |= part["after_database_503_past_settle"] > 0
                    failed |= part["after_server_errors"] + part["after_no_answer"] > 0
                check = verify(
                    part.pop("log"), seeds, Path(folder) / "data", database.url(), servers[0].url
                )
                failed |= bool(check["failures"])
                _report(name, part, check)
                report[name] = {**part, "check": check}
                seeds = _advanced(seeds, servers[0].url)
    save(args.json, report)
    print(f"\nsaved {args.json}")
    return 1 if failed else 0


def _advanced(seeds: list[Seed], url: str) -> list[Seed]:
    """The seeds at their current versions (the next part counts from there)."""
    advanced = []
    with httpx2.Client(base_url=url, timeout=60) as client:
        for seed in seeds:
            version = client.get(f"{API}/documents/{seed.document_id}").json()["version"]
            advanced.append(Seed(seed.document_id, seed.token, seed.width, version))
    return advanced


if __name__ == "__main__":
    sys.exit(main())
