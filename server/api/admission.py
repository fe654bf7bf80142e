"""Admission of heavy work: a bounded render queue and a per-process memory budget.

A render, a decode or a build is admitted before it starts, from what is known before
the work (the render's size, an image header's pixel count), or refused at once with
:class:`BusyError` (the API answers 503 with ``Retry-After``). Refusing early is the
point: a request that waits for memory holds a thread, and a request that starts
without it can take the whole process down.
"""

from __future__ import annotations

import contextlib
import contextvars
import threading
from collections.abc import Iterator

from starlette.types import ASGIApp, Receive, Scope, Send

from server.render.renderer import RendererBusyError


class MemoryBudgetError(RuntimeError):
    """The work would take the process past its memory budget; try again later."""


class OverBudgetError(RuntimeError):
    """The work needs more memory than the whole budget: retrying cannot help."""


class RenderQueue:
    """At most ``workers`` renders run at once and ``waiting`` more wait for a worker;
    one past that raises :class:`RendererBusyError` at once."""

    def __init__(self, workers: int, waiting: int) -> None:
        if workers < 1 or waiting < 0:
            raise ValueError(f"workers ≥ 1 and waiting ≥ 0, got {workers}, {waiting}")
        self.workers, self.waiting = workers, waiting
        self._admitted = 0
        self._lock = threading.Lock()
        self._running = threading.Semaphore(workers)

    @contextlib.contextmanager
    def admit(self) -> Iterator[None]:
        """Hold a worker for the block (waiting for one if all are busy)."""
        with self._lock:
            if self._admitted >= self.workers + self.waiting:
                raise RendererBusyError(
                    f"the render queue is full ({self.workers} running, {self.waiting} waiting)"
                )
            self._admitted += 1
        try:
            self._running.acquire()
            try:
                yield
            finally:
                self._running.release()
        finally:
            with self._lock:
                self._admitted -= 1

    @property
    def admitted(self) -> int:
        """Renders running or waiting now."""
        with self._lock:
            return self._admitted


class MemoryBudget:
    """Bytes reserved by work in progress, at most ``total_bytes`` at once."""

    def __init__(self, total_bytes: int) -> None:
        if total_bytes < 1:
            raise ValueError(f"total_bytes: expected at least 1, got {total_bytes}")
        self.total_bytes = total_bytes
        self._reserved = 0
        self._lock = threading.Lock()

    @contextlib.contextmanager
    def reserve(self, nbytes: int, what: str) -> Iterator[None]:
        """Reserve ``nbytes`` for the block, or raise: :class:`OverBudgetError` if they
        exceed the whole budget, :class:`MemoryBudgetError` if other work holds too much
        now. ``what`` names the work in the message."""
        nbytes = max(0, int(nbytes))
        if nbytes > self.total_bytes:
            raise OverBudgetError(
                f"{what} needs about {nbytes} bytes; the memory budget is {self.total_bytes}"
            )
        with self._lock:
            if self._reserved + nbytes > self.total_bytes:
                raise MemoryBudgetError(
                    f"{what} needs about {nbytes} bytes and {self._reserved} of the "
                    f"{self.total_bytes}-byte memory budget are in use"
                )
            self._reserved += nbytes
        try:
            yield
        finally:
            with self._lock:
                self._reserved -= nbytes

    @property
    def reserved(self) -> int:
        """Bytes reserved now."""
        with self._lock:
            return self._reserved


_scope: contextvars.ContextVar[_RequestHold | None] = contextvars.ContextVar(
    "mock3d_memory_scope", default=None
)


class _RequestHold:
    """The bytes one request holds against the budget until it ends."""

    def __init__(self, budget: MemoryBudget) -> None:
        self.budget = budget
        self.stack = contextlib.ExitStack()


def hold(nbytes: int, what: str) -> None:
    """Reserve ``nbytes`` for the rest of the current request (raising as
    :meth:`MemoryBudget.reserve`); outside a request (the command line) nothing is held.

    For what a request keeps once made: a decoded upload lives until the request ends.
    """
    scope = _scope.get()
    if scope is not None:
        scope.stack.enter_context(scope.budget.reserve(nbytes, what))


class HoldsMemory:
    """ASGI middleware: what a request :func:`hold` s is released when it ends."""

    def __init__(self, app: ASGIApp, budget: MemoryBudget) -> None:
        self.app = app
        self.budget = budget

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request_hold = _RequestHold(self.budget)
        token = _scope.set(request_hold)
        try:
            with request_hold.stack:
                await self.app(scope, receive, send)
        finally:
            _scope.reset(token)
