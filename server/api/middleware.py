"""Whole-app limits: the request body's size, enforced while it streams in, and a
deadline per request (:class:`RequestDeadline`).

A declared ``Content-Length`` above the limit is answered 413 before a byte is read;
a body without one (chunked) is counted as it arrives and refused once it passes the
limit. A multipart body is also parsed as it arrives (python-multipart's streaming
parser, beside the one starlette runs later on the same chunks), and each part's bytes
are counted: the first part past its own limit is refused, naming it, before starlette
has spooled more than that limit of it. So no upload is read whole before its size is
checked, and none can fill the disk.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.api.errors import FieldError, StreamProblem, problem_response

log = logging.getLogger("mock3d.api")
#: longest part name quoted in an answer (a name is the client's text)
_NAME_CHARS = 64


@dataclass(frozen=True)
class BodyLimits:
    """A route's body limits: ``body`` bytes in all and, for a multipart body, ``part``
    bytes per part (``parts`` for the parts of the names listed there).

    ``lists`` names the fields sent as lists (``images``): their parts are
    ``form.<name>.<index>`` in answers, as the routes name them.
    """

    body: int
    part: int | None = None
    parts: dict[str, int] = field(default_factory=dict)
    lists: Collection[str] = ()


LimitFor = Callable[[Scope], BodyLimits]


class BodyLimit:
    """ASGI middleware: at most ``limit_for(scope)`` body bytes per request, and per
    multipart part; 413 problem+json past either."""

    def __init__(self, app: ASGIApp, limit_for: LimitFor) -> None:
        self.app = app
        self.limit_for = limit_for

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limits = self.limit_for(scope)
        declared = _content_length(scope)
        if declared is not None and declared > limits.body:
            response = problem_response(
                413,
                "too-large",
                _message(limits.body),
                instance=scope.get("path"),
                errors=[FieldError(field="header.Content-Length", detail=_message(limits.body))],
                headers={"Connection": "close"},  # else uvicorn reads the body to its end
            )
            await response(scope, receive, send)
            return
        parts = _PartCounter.of(scope, limits)
        seen = 0

        async def limited() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                chunk = message.get("body", b"")
                seen += len(chunk)
                if seen > limits.body:
                    raise StreamProblem(413, "too-large", _message(limits.body), field="body")
                if parts is not None:
                    parts.feed(chunk)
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


def _header(scope: Scope, wanted: bytes) -> bytes | None:
    for name, value in scope.get("headers", []):
        if name == wanted:
            return bytes(value)
    return None


class _PartCounter:
    """The bytes of each part of a multipart body, counted as the body streams.

    :meth:`feed` raises :class:`StreamProblem` (413 ``upload-too-large``, naming the
    part and its limit) once a part passes its limit. A body this parser cannot read is
    left to starlette's parser, which reads the same bytes and refuses them (400); the
    whole-body limit still holds meanwhile.
    """

    def __init__(self, boundary: bytes, limits: BodyLimits) -> None:
        self.limits = limits
        self._names: Counter[str] = Counter()
        self._header_name = b""
        self._header_value = b""
        self._disposition = b""
        self._label = ""
        self._limit: int | None = None
        self._count = 0
        self._broken = False
        self._parser = MultipartParser(
            boundary,
            {
                "on_part_begin": self._begin,
                "on_header_field": self._header_field,
                "on_header_value": self._header_value_part,
                "on_header_end": self._header_end,
                "on_headers_finished": self._headers_finished,
                "on_part_data": self._data,
            },
        )

    @classmethod
    def of(cls, scope: Scope, limits: BodyLimits) -> _PartCounter | None:
        """A counter for a multipart request with part limits, else None."""
        if limits.part is None and not limits.parts:
            return None
        content_type, options = parse_options_header(_header(scope, b"content-type"))
        boundary = options.get(b"boundary")
        if content_type != b"multipart/form-data" or not boundary:
            return None
        try:
            return cls(boundary, limits)
        except FormParserError:  # a boundary starlette refuses too
            return None

    def feed(self, chunk: bytes) -> None:
        if self._broken or not chunk:
            return
        try:
            self._parser.write(chunk)
        except FormParserError:
            self._broken = True

    def _begin(self) -> None:
        self._disposition, self._label, self._limit, self._count = b"", "", None, 0

    def _header_field(self, data: bytes, start: int, end: int) -> None:
        self._header_name += data[start:end]

    def _header_value_part(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]

    def _header_end(self) -> None:
        if self._header_name.lower() == b"content-disposition":
            self._disposition = self._header_value
        self._header_name, self._header_value = b"", b""

    def _headers_finished(self) -> None:
        _, options = parse_options_header(self._disposition)
        name = options.get(b"name", b"").decode("utf-8", "replace")[:_NAME_CHARS]
        index = self._names[name]
        self._names[name] += 1
        self._label = f"form.{name}.{index}" if name in self.limits.lists else f"form.{name}"
        self._limit = self.limits.parts.get(name, self.limits.part)

    def _data(self, data: bytes, start: int, end: int) -> None:
        self._count += end - start
        if self._limit is not None and self._count > self._limit:
            raise StreamProblem(
                413,
                "upload-too-large",
                f"{self._label} is larger than {self._limit} bytes",
                field=self._label,
            )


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
