"""A real ``mock3d serve`` in a subprocess on 127.0.0.1 and an ephemeral port.

Several may share one data folder and database (``database_url``), as several server
processes of one deployment do.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import httpx2

ROOT = Path(__file__).resolve().parents[2]
STARTUP_S = 60.0


class LiveServer:
    """``python [launcher] -m server.cli serve --port PORT [args]`` on ``data_dir`` (and
    PostgreSQL at ``database_url``); the port (0: a free one) is read from its first line
    of output, and :meth:`start` returns once ``/ready`` says 200. Use as a context
    manager; :meth:`kill` sends SIGKILL. :meth:`start` again after :meth:`kill` restarts
    it on the same port, its output appended to the same log."""

    def __init__(
        self,
        data_dir: Path,
        *,
        launcher: Path | None = None,
        demo: bool = False,
        env: dict[str, str] | None = None,
        database_url: str | None = None,
        args: Sequence[str] = (),
        port: int = 0,
        log_name: str | None = None,
        root: Path = ROOT,
    ) -> None:
        self.data_dir = data_dir
        self.launcher = launcher
        self.demo = demo
        self.args = list(args)
        database = {"MOCK3D_DATABASE_URL": database_url} if database_url else {}
        self.env = {**database, **(env or {})}  # overrides of the settings below
        self.port = port
        self.root = root  # the checkout whose server runs (cwd: `-m server.cli` finds it first)
        self.process: subprocess.Popen[bytes] | None = None
        self.url = ""
        # a file, not a pipe: nobody drains a pipe once the server runs, and a full pipe
        # would block the server's access log
        name = log_name or f"server-{os.getpid()}-{time.monotonic_ns()}.log"
        self.log = data_dir.parent / name
        self._log_start = 0

    def start(self) -> LiveServer:
        entry = [str(self.launcher)] if self.launcher else ["-m", "server.cli"]
        port = str(self.port)
        command = [sys.executable, *entry, "serve", "--host", "127.0.0.1", "--port", port]
        env = {
            **os.environ,
            "MOCK3D_RENDER_BACKEND": "numpy",
            "MOCK3D_DEMO": "true" if self.demo else "false",
            "MOCK3D_DEMO_SIZE": "32",
            "MOCK3D_MAX_RENDER_PX": "64",  # numpy renders stay in milliseconds
            "PYTHONUNBUFFERED": "1",
            **self.env,
        }
        self.log.parent.mkdir(parents=True, exist_ok=True)
        self._log_start = self.log.stat().st_size if self.log.exists() else 0
        with self.log.open("ab") as output:
            self.process = subprocess.Popen(
                [*command, "--data-dir", str(self.data_dir), *self.args],
                cwd=self.root,
                env=env,
                stdout=output,
                stderr=subprocess.STDOUT,
            )
        self.url = self._wait_for_url()
        self.port = int(self.url.rpartition(":")[2])  # a restart keeps the port
        self._wait_ready()
        return self

    def output(self) -> str:
        """The output of the last start."""
        with self.log.open("rb") as handle:
            handle.seek(self._log_start)
            return handle.read().decode("utf-8", errors="replace")

    def _wait_for_url(self) -> str:
        deadline = time.time() + STARTUP_S
        assert self.process is not None
        while time.time() < deadline and self.process.poll() is None:
            text = self.output()
            match = re.search(r"serving (http://127\.0\.0\.1:\d+)/api/v1", text)
            if match:
                return match.group(1)
            time.sleep(0.02)
        raise AssertionError(f"server did not start: {self.output()}")

    def _wait_ready(self) -> None:
        deadline = time.time() + STARTUP_S
        while time.time() < deadline:
            try:
                if httpx2.get(f"{self.url}/api/v1/ready", timeout=5).status_code == 200:
                    return
            except httpx2.TransportError:
                pass
            time.sleep(0.05)
        raise AssertionError(f"server never became ready: {self.output()}")

    def client(self, **options: object) -> httpx2.Client:
        """An HTTP client on the server's base URL."""
        return httpx2.Client(base_url=self.url, timeout=60, **options)  # type: ignore[arg-type]

    def wait(self, timeout_s: float = 30.0) -> int:
        """Wait for the process to end; its exit status (-9 after SIGKILL)."""
        assert self.process is not None
        return self.process.wait(timeout_s)

    def kill(self) -> None:
        """SIGKILL: no shutdown code runs."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
        self.process.wait(30)

    def stop(self) -> None:
        """SIGTERM (uvicorn's graceful shutdown), then SIGKILL if it lingers."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
