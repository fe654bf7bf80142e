"""The GL renderer in a process of its own, at a lower CPU priority than its parent.

moderngl holds the GIL through every GL call, and a call that waits for llvmpipe's
rasteriser threads (a readback) holds it for the whole frame: beside a 512² render of
the demo, a thread of the same process that only slept 1 ms at a time was kept from
running for up to 1.9 s, and for 19 s of the render's 22. A web server's threads share
that GIL, so a document read waited for renders. A child process has an interpreter
and a GIL of its own; the same ticker beside a render in a child waited at most 17 ms.

:class:`RenderProcess` starts the child on first use (``python -m
server.render.process``, a fresh interpreter: forking a threaded parent is unsafe, and
multiprocessing's spawn would import the parent's ``__main__`` again) and sends it one
job at a time through a socket pair. The child makes the GL context first
(:class:`~server.render.renderer.GLRenderer`, one context on one thread) and says so,
or why it cannot (:class:`GLUnavailableError` in the parent, as is a child that ends
before: under ``auto`` the service then renders with numpy); then it answers each job
with its result or its error. Before anything else the child lowers the priority of
every thread of its own (``nice``): on Linux a nice value is a thread's own, and the GL
worker thread and llvmpipe's threads, created later, inherit it, so the parent's
threads get the CPU first when both want it. A child that dies (a crash, the OOM
killer) fails the job in flight with :class:`RenderProcessError` and is started again
for the next one; one that outlives :data:`JOB_TIMEOUT_S` on a job is killed. When the
parent dies, the child sees its pipe close and exits after the job in hand.

Images go through the pipe as pickle protocol 5 out-of-band buffers (the arrays' own
memory, not a copy of it); the frame comes back quantised to 8 bits.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import signal
import socket
import struct
import subprocess
import sys
import threading
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from server.render.context import GLUnavailableError
from server.render.mesh import build_mesh_shape
from server.render.renderer import GLRenderer
from server.scene.builders.base import Built
from server.scene.builders.mesh import MeshParams, TriangleMesh
from server.scene.model import Document, Light

__all__ = ["JOB_TIMEOUT_S", "RenderProcess", "RenderProcessError", "RenderedImage"]

log = logging.getLogger("mock3d.render")
#: a job still running after this long is taken for hung: the child is killed
JOB_TIMEOUT_S = 900.0
#: the nice value of the render process unless told (the parent runs at its own)
DEFAULT_NICE = 10
#: seconds a new render process may take to import and make its GL context
START_TIMEOUT_S = 120.0


class RenderProcessError(RuntimeError):
    """The render process died or hung during the job; the next job starts a new one."""


@dataclass(frozen=True)
class RenderedImage:
    """A frame from the render process: straight RGBA, 8 bits, row 0 = top.

    rgba : ndarray of shape (rows, cols, 4), uint8
    """

    rgba: np.ndarray


class RenderProcess:
    """GL renders and mesh builds in a child process at ``nice`` (0 to 19), one at a time.

    Thread-safe: callers wait for the job before theirs. Call :meth:`close` at the end.
    """

    def __init__(self, *, nice: int = DEFAULT_NICE, job_timeout_s: float = JOB_TIMEOUT_S) -> None:
        if not 0 <= nice <= 19:
            raise ValueError(f"nice: expected 0 to 19, got {nice}")
        self.nice = nice
        self.job_timeout_s = job_timeout_s
        self.starts = 0  # children started so far
        self.gl_info = ""  # GL_RENDERER and GL_VERSION of the last child's context
        self._lock = threading.Lock()
        self._child: subprocess.Popen[bytes] | None = None
        self._pipe: Connection | None = None
        self._closed = False

    def render(
        self,
        document: Document,
        images: Mapping[str, np.ndarray],
        *,
        lights: Sequence[Light] | None = None,
        size: tuple[int, int] | None = None,
        converged: bool = False,
    ) -> RenderedImage:
        """``GLRenderer.render`` in the child (``size = (width, height)``), quantised.

        Raises
        ------
        GLUnavailableError, GPULimitError, ValueError
            As the GL renderer raises them, in the child.
        RenderProcessError
            The child died or hung.
        """
        job = ("render", document, dict(images), lights, size, converged)
        rgba: np.ndarray = self._call(job)
        return RenderedImage(rgba)

    def build_mesh(self, mesh: TriangleMesh, params: MeshParams) -> Built:
        """``build_mesh_shape`` on the child's context (BuildError as it raises it)."""
        built: Built = self._call(("mesh", mesh, params))
        return built

    def info(self) -> str:
        """The GL renderer and version strings of the child's context."""
        text: str = self._call(("info",))
        return text

    @property
    def pid(self) -> int | None:
        """The child's process id while it runs."""
        child = self._child
        return child.pid if child is not None and child.poll() is None else None

    def _call(self, job: tuple[Any, ...]) -> Any:
        with self._lock:
            if self._closed:
                raise RenderProcessError("the render process is shut down")
            pipe = self._started()
            try:
                _send(pipe, job)
                if not pipe.poll(self.job_timeout_s):
                    self._stop()
                    raise RenderProcessError(
                        f"the render process took more than {self.job_timeout_s:g} s; stopped"
                    )
                status, value = _receive(pipe)
            except (EOFError, OSError) as error:
                code = self._child.poll() if self._child is not None else None
                self._stop()
                raise RenderProcessError(
                    f"the render process died during the job (exit code {code})"
                ) from error
        if status == "error":
            raise value
        return value

    def _started(self) -> Connection:
        pipe, child = self._pipe, self._child
        # the child never speaks unasked: an idle pipe that reads is one it closed (died)
        if pipe is not None and child is not None and child.poll() is None and not pipe.poll(0):
            return pipe
        self._stop()
        ours, theirs = socket.socketpair()
        try:
            child = subprocess.Popen(
                self._command(theirs.fileno()),
                stdin=subprocess.DEVNULL,
                pass_fds=(theirs.fileno(),),
                env=_child_env(),
            )
        except OSError:
            ours.close()
            raise
        finally:
            theirs.close()
        self._child, self._pipe = child, Connection(ours.detach())
        self.starts += 1
        self.gl_info = self._hello(self._pipe, child)
        log.info("render process %s started (nice %d): %s", child.pid, self.nice, self.gl_info)
        return self._pipe

    def _command(self, fd: int) -> list[str]:
        # a fresh interpreter on this module (see the module's docstring)
        return [sys.executable, "-m", __name__, str(fd), str(self.nice)]

    def _hello(self, pipe: Connection, child: subprocess.Popen[bytes]) -> str:
        """The child's first word: its context's renderer string, once it has made it.
        A child that cannot make one, or ends first, means no GL here."""
        try:
            if not pipe.poll(START_TIMEOUT_S):
                raise RenderProcessError(
                    f"the render process did not start in {START_TIMEOUT_S:g} s"
                )
            status, value = _receive(pipe)
        except (EOFError, OSError) as error:
            try:
                code: int | None = child.wait(5)
            except subprocess.TimeoutExpired:
                code = None
            self._stop()
            raise GLUnavailableError(
                f"the render process ended while making its GL context (exit code {code})"
            ) from error
        except RenderProcessError:
            self._stop()
            raise
        if status == "error":
            self._stop()
            raise value
        return str(value)

    def _stop(self) -> None:
        """Kill the child, if there is one still running, and forget it."""
        pipe, child = self._pipe, self._child
        self._pipe = self._child = None
        if pipe is not None:
            pipe.close()
        if child is not None and child.poll() is None:
            child.kill()
            child.wait(30)

    def close(self) -> None:
        """Let the child finish its job and end it."""
        with self._lock:
            self._closed = True
            if self._pipe is not None and self._child is not None:
                with contextlib.suppress(OSError):
                    _send(self._pipe, ("close",))
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self._child.wait(self.job_timeout_s)
            self._stop()


def _send(pipe: Connection, message: object) -> None:
    """``message`` as pickle protocol 5: its header, then each out-of-band buffer."""
    buffers: list[pickle.PickleBuffer] = []
    header = pickle.dumps(message, protocol=5, buffer_callback=buffers.append)
    pipe.send_bytes(struct.pack("<Q", len(buffers)) + header)
    for buffer in buffers:
        pipe.send_bytes(buffer.raw())


def _receive(pipe: Connection) -> Any:
    data = pipe.recv_bytes()
    (count,) = struct.unpack_from("<Q", data)
    buffers = [pipe.recv_bytes() for _ in range(count)]
    return pickle.loads(memoryview(data)[8:], buffers=buffers)


def _child_env() -> dict[str, str]:
    # the folder holding the server package first, so that a checkout run without an
    # install (python -m server.cli from its root, elsewhere) finds it too
    root = str(Path(__file__).resolve().parents[2])
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{path}" if path else root}


def _serve(pipe: Connection, nice: int) -> None:
    """The child: jobs from ``pipe`` until it closes or says ``close``."""
    _lower_priority(nice)
    # Ctrl-C reaches the whole process group: the parent ends this process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    renderer = GLRenderer(queue_size=1)
    try:
        try:  # the context first: the parent learns at once whether there is GL here
            hello: tuple[str, object] = ("ready", renderer.info())
        except Exception as error:
            _send(pipe, ("error", _portable(error)))
            return
        _send(pipe, hello)
        while True:
            try:
                job = _receive(pipe)
            except (EOFError, OSError):
                return  # the parent is gone
            if job[0] == "close":
                return
            try:
                reply: tuple[str, object] = ("ok", _run(renderer, job))
            except Exception as error:
                reply = ("error", _portable(error))
            _send(pipe, reply)
    finally:
        renderer.close()


def _lower_priority(nice: int) -> None:
    """Every thread of this process at ``nice`` (or the parent's, if higher: raising a
    priority needs privileges). On Linux a nice value is a thread's own: the threads made
    at import (OpenBLAS's) are set one by one, those made later (the GL worker,
    llvmpipe's) inherit it."""
    target = max(nice, os.getpriority(os.PRIO_PROCESS, 0))
    tasks = Path("/proc/self/task")
    threads = [int(name) for name in os.listdir(tasks)] if tasks.is_dir() else [0]
    for thread in threads:  # elsewhere who = 0 is the whole process
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            os.setpriority(os.PRIO_PROCESS, thread, target)


def _run(renderer: GLRenderer, job: tuple[Any, ...]) -> object:
    kind = job[0]
    if kind == "render":
        _, document, images, lights, size, converged = job
        rgba = renderer.render(document, images, lights=lights, size=size, converged=converged).rgba
        return np.rint(np.clip(rgba, 0.0, 1.0) * 255.0).astype(np.uint8)
    if kind == "mesh":
        _, mesh, params = job
        return renderer.run(lambda frame: build_mesh_shape(mesh, params, frame.ctx))
    if kind == "info":
        return renderer.info()
    raise ValueError(f"unknown job {kind!r}")


def _portable(error: Exception) -> Exception:
    """``error`` if it survives pickling as itself, else a RuntimeError with its text."""
    try:
        copy = pickle.loads(pickle.dumps(error))
        if type(copy) is type(error) and str(copy) == str(error):
            return error
    except Exception:  # an exception class whose arguments do not round-trip
        pass
    trace = "".join(traceback.format_exception(error))
    return RuntimeError(f"{type(error).__name__} in the render process: {error}\n{trace}")


if __name__ == "__main__":  # python -m server.render.process FD NICE: the child
    _serve(Connection(int(sys.argv[1])), int(sys.argv[2]))
