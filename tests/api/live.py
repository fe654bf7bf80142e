"""A real ``mock3d serve`` in a subprocess on 127.0.0.1 and an ephemeral port."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx2

ROOT = Path(__file__).resolve().parents[2]
STARTUP_S = 60.0


class LiveServer:
    """``python [launcher] -m server.cli serve --port 0`` on ``data_dir``; the port is read
    from its first line of output. Use as a context manager; :meth:`kill` sends SIGKILL."""

    def __init__(self, data_dir: Path, *, launcher: Path | None = None, demo: bool = False) -> None:
        self.data_dir = data_dir
        self.launcher = launcher
        self.demo = demo
        self.process: subprocess.Popen[str] | None = None
        self.url = ""
        self.lines: list[str] = []

    def start(self) -> LiveServer:
        entry = [str(self.launcher)] if self.launcher else ["-m", "server.cli"]
        command = [sys.executable, *entry, "serve", "--host", "127.0.0.1", "--port", "0"]
        env = {
            **os.environ,
            "MOCK3D_RENDER_BACKEND": "numpy",
            "MOCK3D_DEMO": "true" if self.demo else "false",
            "MOCK3D_DEMO_SIZE": "32",
            "PYTHONUNBUFFERED": "1",
        }
        self.process = subprocess.Popen(
            [*command, "--data-dir", str(self.data_dir)],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.url = self._wait_for_url()
        self._wait_healthy()
        return self

    def _readline(self, deadline: float) -> str:
        assert self.process is not None and self.process.stdout is not None
        ready, _, _ = select.select([self.process.stdout], [], [], max(0.0, deadline - time.time()))
        line = self.process.stdout.readline() if ready else ""
        self.lines.append(line)
        return line

    def _wait_for_url(self) -> str:
        deadline = time.time() + STARTUP_S
        while time.time() < deadline:
            match = re.search(r"serving (http://127\.0\.0\.1:\d+)/api/v1", self._readline(deadline))
            if match:
                return match.group(1)
            assert self.process is not None
            if self.process.poll() is not None:
                break
        raise AssertionError(f"server did not start: {''.join(self.lines)}")

    def _wait_healthy(self) -> None:
        deadline = time.time() + STARTUP_S
        while time.time() < deadline:
            try:
                if httpx2.get(f"{self.url}/api/v1/health", timeout=5).status_code == 200:
                    return
            except httpx2.TransportError:
                time.sleep(0.05)
        raise AssertionError("server never became healthy")

    def client(self, **options: object) -> httpx2.Client:
        """An HTTP client on the server's base URL."""
        return httpx2.Client(base_url=self.url, timeout=60, **options)  # type: ignore[arg-type]

    def wait(self, timeout_s: float = 30.0) -> int:
        """Wait for the process to end; its exit status (-9 after SIGKILL)."""
        assert self.process is not None
        status = self.process.wait(timeout_s)
        self._close()
        return status

    def kill(self) -> None:
        """SIGKILL: no shutdown code runs."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
        self.process.wait(30)
        self._close()

    def _close(self) -> None:
        assert self.process is not None
        if self.process.stdout is not None:
            self.process.stdout.close()

    def stop(self) -> None:
        """SIGTERM (uvicorn's graceful shutdown), then SIGKILL if it lingers."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()
        self._close()

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
