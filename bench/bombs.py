"""Zlib bombs against a live server: COUNT clients at once each upload a SIDE² PNG of one
colour (about 150 KB that decode to 160 MB, just under the 40 MP pixel limit) as a
layer's shape map and render the document at the largest allowed size; the server's
peak resident memory (``VmHWM`` of its process) is reported against its memory budget.

    python bench/bombs.py                      # 8 bombs of 6324², renders of 2048²
    python bench/bombs.py --count 4 --side 4000 --size 1024 --budget-gib 4

Each client makes a document of SIZE² (the default render settings, or ``--fast``: soft
shadows off, ray steps of 2 px and shadow steps of 4: the buffers are sized by the render
and the images, not by the steps, so the memory is about the defaults'), uploads its
bomb and renders ``render.png?width=SIZE``. An
answer 503 (memory-busy, renderer-busy, request-timeout) is retried after its
``Retry-After``, so the admitted work runs one after another; every loop is bounded
(``--retries``, ``--deadline-s``). The table lists each client's statuses in order;
the last lines say whether the process stayed alive and its peak RSS against the
budget. A run is not a timed test: on llvmpipe a 2048² render takes minutes.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx2
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
API = "/api/v1"
COLOUR = (128, 128, 200, 255)  # flat, thickness 0.78, inside: a layer that covers its rectangle


@dataclass
class Client:
    """One client's answers: (what, status, seconds) in order."""

    index: int
    answers: list[tuple[str, int, float]] = field(default_factory=list)
    error: str | None = None


def bomb_png(side: int) -> bytes:
    """A ``side``² RGBA PNG of one colour: a zlib bomb (it compresses about 1000:1)."""
    buffer = io.BytesIO()
    Image.new("RGBA", (side, side), COLOUR).save(buffer, format="PNG", compress_level=9)
    return buffer.getvalue()


def status_kib(pid: int, key: str) -> int:
    """A ``/proc/<pid>/status`` field in KiB (VmRSS, VmHWM)."""
    text = Path(f"/proc/{pid}/status").read_text()
    match = re.search(rf"^{key}:\s+(\d+) kB", text, re.MULTILINE)
    return int(match.group(1)) if match else 0


def start_server(
    data_dir: Path, env: dict[str, str], log: Path
) -> tuple[subprocess.Popen[bytes], str]:
    """``mock3d serve`` on a free port; its process and base URL once it is ready."""
    command = [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1", "--port", "0"]
    with log.open("wb") as output:
        process = subprocess.Popen(
            [*command, "--data-dir", str(data_dir)],
            cwd=ROOT,
            env={**os.environ, "MOCK3D_DEMO": "false", "PYTHONUNBUFFERED": "1", **env},
            stdout=output,
            stderr=subprocess.STDOUT,
        )
    deadline = time.monotonic() + 120
    url = ""
    while time.monotonic() < deadline and process.poll() is None:
        found = re.search(
            r"serving (http://127\.0\.0\.1:\d+)/api/v1", log.read_text(errors="replace")
        )
        if found:
            url = found.group(1)
            try:
                if httpx2.get(f"{url}{API}/ready", timeout=5).status_code == 200:
                    return process, url
            except httpx2.TransportError:
                pass
        time.sleep(0.1)
    process.kill()
    raise SystemExit(f"the server did not start:\n{log.read_text(errors='replace')}")


def _retried(client: Client, what: str, send: Any, args: argparse.Namespace, end: float) -> Any:
    """``send()`` until it is not 503, at most ``args.retries`` times and until ``end``."""
    for _ in range(args.retries + 1):
        started = time.monotonic()
        answer = send()
        client.answers.append((what, answer.status_code, time.monotonic() - started))
        if answer.status_code != 503 or time.monotonic() > end:
            return answer
        time.sleep(
            min(float(answer.headers.get("retry-after", "5")), max(0.0, end - time.monotonic()))
        )
    return answer


def run_client(client: Client, url: str, bomb: bytes, args: argparse.Namespace, end: float) -> None:
    """Create a document, upload the bomb as its layer's shape, render it at ``args.size``."""
    fast = {"soft_shadows": False, "step_px": 2.0, "shadow_step_px": 4.0}
    render = {"render": fast} if args.fast else {}
    try:
        with httpx2.Client(base_url=url, timeout=args.deadline_s) as http:
            created = http.post(
                f"{API}/documents",
                json={"canvas": {"width": args.size, "height": args.size}, **render},
            )
            client.answers.append(("create", created.status_code, 0.0))
            document_id, token = created.json()["id"], created.json()["edit_token"]
            headers = {"Authorization": f"Bearer {token}", "If-Match": '"1"'}
            files = {"shape": ("bomb.png", bomb)}
            upload = _retried(
                client,
                "upload",
                lambda: http.post(
                    f"{API}/documents/{document_id}/layers", headers=headers, files=files
                ),
                args,
                end,
            )
            if upload.status_code != 201:
                return
            _retried(
                client,
                "render",
                lambda: http.get(f"{API}/documents/{document_id}/render.png?width={args.size}"),
                args,
                end,
            )
    except (httpx2.HTTPError, KeyError, ValueError) as error:
        client.error = f"{type(error).__name__}: {error}"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--count", type=int, default=8, help="bombs at once (8)")
    parser.add_argument("--side", type=int, default=6324, help="each bomb's side (6324: 39.99 MP)")
    parser.add_argument(
        "--size",
        type=int,
        default=2048,
        help="render width and height (2048, the default max_render_px)",
    )
    parser.add_argument(
        "--budget-gib", type=float, default=6.0, help="MOCK3D_MEMORY_BUDGET_BYTES in GiB (6)"
    )
    parser.add_argument("--backend", default="auto", choices=("auto", "gl", "numpy"))
    parser.add_argument("--fast", action="store_true", help="soft shadows off, coarse ray steps")
    parser.add_argument("--retries", type=int, default=200, help="503s retried per request (200)")
    parser.add_argument(
        "--deadline-s", type=float, default=7200.0, help="the whole run's bound (2 h)"
    )
    args = parser.parse_args()
    budget = int(args.budget_gib * (1 << 30))
    bomb = bomb_png(args.side)
    env = {
        "MOCK3D_MEMORY_BUDGET_BYTES": str(budget),
        "MOCK3D_RENDER_BACKEND": args.backend,
        "MOCK3D_MAX_RENDER_PX": str(args.size),
        # a request past it is answered 503 while its render goes on: retried, the PNG is
        # then served from the cache; 3600 is the setting's largest value
        "MOCK3D_REQUEST_TIMEOUT_S": str(min(3600, int(args.deadline_s))),
        "MOCK3D_RENDER_QUEUE": str(max(8, args.count)),
    }
    with tempfile.TemporaryDirectory(prefix="mock3d-bombs-") as folder:
        process, url = start_server(Path(folder) / "data", env, Path(folder) / "server.log")
        try:
            idle = status_kib(process.pid, "VmRSS")
            print(
                f"{args.count} bombs of {args.side}² ({len(bomb) / 1e3:.0f} KB each, "
                f"{args.side**2 * 4 / 1e6:.0f} MB decoded), renders of {args.size}² "
                f"({args.backend}{', fast' if args.fast else ''}); budget {budget / 1e9:.2f} GB; "
                f"idle server {idle / 1e6 * 1024:.0f} MB",
                flush=True,
            )
            end = time.monotonic() + args.deadline_s
            clients = [Client(i) for i in range(args.count)]
            threads = [
                threading.Thread(target=run_client, args=(c, url, bomb, args, end)) for c in clients
            ]
            started = time.monotonic()
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join(max(1.0, end - time.monotonic()))
            wall = time.monotonic() - started
            alive = process.poll() is None
            peak = status_kib(process.pid, "VmHWM") * 1024 if alive else 0
            health = httpx2.get(f"{url}{API}/health", timeout=30).json() if alive else {}
        finally:
            process.terminate()
            process.wait(30)
    return _report(clients, wall, alive, peak, idle * 1024, budget, health)


def _report(
    clients: list[Client],
    wall: float,
    alive: bool,
    peak: int,
    idle: int,
    budget: int,
    health: dict[str, Any],
) -> int:
    print(f"\n{'client':>6}  answers (what status seconds)")
    for client in clients:
        shown = ", ".join(
            f"{what} {status} {seconds:.1f}s" for what, status, seconds in client.answers
        )
        print(f"{client.index:>6}  {shown}{'  ERROR ' + client.error if client.error else ''}")
    statuses = [status for client in clients for _, status, _ in client.answers]
    errors = sum(1 for s in statuses if s >= 500 and s != 503)
    rendered = sum(1 for c in clients if c.answers and c.answers[-1][:2] == ("render", 200))
    print(
        f"\nwall {wall:.0f} s; rendered {rendered} of {len(clients)}; "
        f"503s {statuses.count(503)}; other 5xx {errors}"
    )
    reserved = health.get("memory", {})
    print(f"server alive: {'yes' if alive else 'NO'}; memory at the end: {reserved}")
    verdict = "under" if alive and peak < budget else "OVER"
    print(
        f"peak RSS (VmHWM) {peak / 1e6:.0f} MB, {verdict} the budget of {budget / 1e6:.0f} MB "
        f"({peak / budget:.0%}); growth over the idle server {(peak - idle) / 1e6:.0f} MB"
    )
    return 0 if alive and peak < budget and errors == 0 and rendered == len(clients) else 1


if __name__ == "__main__":
    raise SystemExit(main())
