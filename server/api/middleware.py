"""Whole-app limits: the request body's size, enforced while it streams in, and a
deadline per request (:class:`RequestDeadline`).

A declared ``Content-Length`` above the limit is answered 413 before a byte is read;
a body without one (chunked) is counted as it arrives and refused once it passes the
limit, so no upload can fill the disk with a spooled multipart file.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.api.errors import problem_response

LimitFor = Callable[[Scope], int]
log = logging.getLogger("mock3d.api")


class BodyLimit:
    """ASGI middleware: at most ``limit_for(scope)`` body bytes per request."""

    def __init__(self, app: ASGIApp, limit_for: LimitFor) -> None:
        self.app = app
        self.limit_for = limit_for

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limit_for(scope)
        declared = _content_length(scope)
        if declared is not None and declared > limit:
            response = problem_response(
                413, "too-large", _message(limit), instance=scope.get("path")
            )
            await response(scope, receive, send)
            return
        seen = 0

        async def limited() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise HTTPException(413, _message(limit))
            return message

        await self.app(scope, limited, send)


def _message(limit: int) -> str:
    return f"the request body is larger than {limit} bytes"


def _content_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", []):
        if name == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None


class RequestDeadline:
    """ASGI middleware: a request whose response has not started within ``timeout_s``
    is answered 503 ``request-timeout`` with ``Retry-After``.

    A thread cannot be stopped, so the work goes on to its end in the background and its
    late response is dropped: what it reserved (memory, a place in the render queue) is
    released when it really ends, not when the client is answered. Added outside
    :class:`~server.api.admission.HoldsMemory` for that reason.
    """

    def __init__(self, app: ASGIApp, timeout_s: float, retry_after_s: int) -> None:
        self.app = app
        self.timeout_s = timeout_s
        self.retry_after_s = retry_after_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = {"started": False, "answered": False}

        async def guarded(message: Message) -> None:
            if state["answered"]:
                return  # the deadline's answer went out: this one is too late
            state["started"] = True
            await send(message)

        task = asyncio.ensure_future(self.app(scope, receive, guarded))
        done, _ = await asyncio.wait({task}, timeout=self.timeout_s)
        if done or state["started"]:
            await task  # finished, or streaming its answer: let it end
            return
        state["answered"] = True
        task.add_done_callback(_log_late_failure)
        response = problem_response(
            503,
            "request-timeout",
            f"the request took longer than {self.timeout_s:g} s "
            f"(MOCK3D_REQUEST_TIMEOUT_S); retry in {self.retry_after_s} s",
            instance=scope.get("path"),
            headers={"Retry-After": str(self.retry_after_s)},
        )
        await response(scope, receive, send)


def _log_late_failure(task: asyncio.Future[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("a request past its deadline failed", exc_info=task.exception())
