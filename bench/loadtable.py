"""The table of a load run (bench/load.py, bench/faults.py): requests/s and, per kind,
count, p50 / p99 latency, the 503 share and the statuses."""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from loadgen import KINDS, Result  # bench/loadgen.py, beside this file


def _percentile(values: Sequence[float], q: float) -> float:
    if not values:
        return float("nan")
    if len(values) == 1:
        return values[0]
    return statistics.quantiles(values, n=100, method="inclusive")[q - 1]


def table(results: Sequence[Result], elapsed_s: float) -> dict[str, Any]:
    """requests/s (the requests over ``elapsed_s``, the seconds they were started in),
    per kind count / p50 / p99 (ms) / 503 share / statuses, and the count of answers
    ≥ 500 other than 503 and of requests with no answer."""
    kinds: dict[str, Any] = {}
    for kind in sorted({r.kind for r in results}, key=lambda k: (k not in KINDS, k)):
        mine = [r for r in results if r.kind == kind]
        answered = [r.latency_s * 1000 for r in mine if r.status]
        ok = [r.latency_s * 1000 for r in mine if 200 <= r.status < 300]
        statuses: dict[str, int] = {}
        for r in mine:
            name = str(r.status) if r.status else r.error
            if r.problem and r.status >= 500:
                name = f"{r.status} {r.problem}"
            statuses[name] = statuses.get(name, 0) + 1
        kinds[kind] = {
            "count": len(mine),
            "p50_ms": round(_percentile(answered, 50), 1),
            "p99_ms": round(_percentile(answered, 99), 1),
            "ok_p50_ms": round(_percentile(ok, 50), 1),
            "ok_p99_ms": round(_percentile(ok, 99), 1),
            "share_503": round(sum(r.status == 503 for r in mine) / max(1, len(mine)), 3),
            "statuses": dict(sorted(statuses.items())),
        }
    return {
        "requests": len(results),
        "seconds": round(elapsed_s, 1),
        "requests_per_s": round(len(results) / elapsed_s, 1),
        "kinds": kinds,
        "server_errors": sum(r.status >= 500 and r.status != 503 for r in results),
        "no_answer": sum(r.status == 0 for r in results),
    }


def print_table(summary: dict[str, Any]) -> None:
    """The table of :func:`table`, for a terminal."""
    print(
        f"{summary['requests']} requests started in {summary['seconds']} s: "
        f"{summary['requests_per_s']} requests/s"
    )
    print(f"{'kind':8} {'count':>6} {'p50 ms':>8} {'p99 ms':>8} {'503':>6}  statuses")
    for kind, row in summary["kinds"].items():
        statuses = ", ".join(f"{k}: {v}" for k, v in row["statuses"].items())
        print(
            f"{kind:8} {row['count']:6d} {row['p50_ms']:8.1f} {row['p99_ms']:8.1f} "
            f"{row['share_503']:6.1%}  {statuses}"
        )
    print(f"answers ≥ 500 other than 503: {summary['server_errors']}")
    print(f"requests without an answer: {summary['no_answer']}")


def save(path: Path, summary: dict[str, Any]) -> None:
    """Write ``summary`` as JSON (indent 2)."""
    path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
