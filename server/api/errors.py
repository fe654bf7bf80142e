"""Errors as RFC 9457 problem details: one exception type, one set of handlers.

Every error response is ``application/problem+json`` with ``type``, ``title``,
``status`` and ``detail``, and an ``errors`` list naming each offending field as
``<where>.<name>`` (``body.title``, ``query.width``, ``header.If-Match``, ``form.shape``).
Domain exceptions of storage and rendering are mapped here, once.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, ValidationError
from starlette.exceptions import HTTPException

from server.api.admission import MemoryBudgetError, OverBudgetError
from server.api.rendering import UnrenderableError
from server.render.context import GLUnavailableError
from server.render.limits import GPULimitError
from server.render.process import RenderProcessError
from server.render.renderer import RendererBusyError
from server.storage.base import (
    BlobNotFoundError,
    DatabaseUnavailableError,
    DocumentNotFoundError,
    QuotaExceededError,
    StaleVersionError,
)

PROBLEM_JSON = "application/problem+json"
TYPE_PREFIX = "urn:mock3d:problem:"
log = logging.getLogger("mock3d.api")


class FieldError(BaseModel):
    """One offending field: where it is and what is wrong with it."""

    field: str
    detail: str


class Problem(BaseModel):
    """An RFC 9457 problem details object (``application/problem+json``)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "urn:mock3d:problem:stale-version",
                    "title": "Precondition Failed",
                    "status": 412,
                    "detail": "If-Match names version 3; the document is at version 4",
                    "instance": "/api/v1/documents/Xy3k9TqLm2bV8wRf0aZcPg",
                    "errors": [{"field": "header.If-Match", "detail": "stale version"}],
                }
            ]
        }
    )

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str | None = None
    errors: list[FieldError] = []


Responses = dict[int | str, dict[str, Any]]
PROBLEM: dict[str, Any] = {"model": Problem, "content": {PROBLEM_JSON: {}}}


def problems(*codes: int) -> Responses:
    """OpenAPI ``responses`` entries documenting problem answers with these codes."""
    return dict.fromkeys(codes, PROBLEM)


def body(media_type: str, description: str) -> Responses:
    """The OpenAPI ``responses`` entry of a 200 that is not JSON."""
    return {200: {"content": {media_type: {}}, "description": description}}


READ_ERRORS = problems(404, 422)
WRITE_ERRORS = problems(401, 403, 404, 412, 422, 428)


class ApiProblem(Exception):
    """An error the client can fix, answered as a problem details response."""

    def __init__(
        self,
        status: int,
        slug: str,
        detail: str,
        *,
        field: str | None = None,
        errors: Sequence[FieldError] = (),
        headers: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status = status
        self.slug = slug
        self.detail = detail
        self.errors = list(errors) or ([FieldError(field=field, detail=detail)] if field else [])
        self.headers = dict(headers or {})


class StreamProblem(HTTPException):
    """An :class:`ApiProblem` raised while the request body streams in (by a middleware's
    ``receive``): an ``HTTPException``, because FastAPI passes those on from its body
    parsing and answers anything else there as a bare 400.

    The answer closes the connection (``Connection: close``): without it uvicorn would
    read the rest of the body, to keep the connection for the next request.
    """

    def __init__(self, status: int, slug: str, detail: str, *, field: str) -> None:
        super().__init__(status, detail, headers={"Connection": "close"})
        self.slug = slug
        self.errors = [FieldError(field=field, detail=detail)]


_TITLES = {
    400: "Bad Request",
    401: "Unauthorized",
    403: "Forbidden",
    404: "Not Found",
    405: "Method Not Allowed",
    409: "Conflict",
    412: "Precondition Failed",
    413: "Content Too Large",
    415: "Unsupported Media Type",
    422: "Unprocessable Content",
    428: "Precondition Required",
    500: "Internal Server Error",
    503: "Service Unavailable",
}


def problem_response(
    status: int,
    slug: str | None,
    detail: str,
    *,
    instance: str | None = None,
    errors: Sequence[FieldError] = (),
    headers: Mapping[str, str] | None = None,
) -> JSONResponse:
    """A problem details response."""
    body = Problem(
        type=TYPE_PREFIX + slug if slug else "about:blank",
        title=_TITLES.get(status, "Error"),
        status=status,
        detail=detail,
        instance=instance,
        errors=list(errors),
    )
    return JSONResponse(
        body.model_dump(mode="json"), status_code=status, headers=headers, media_type=PROBLEM_JSON
    )


def field_errors(
    error: ValidationError | RequestValidationError, prefix: str = ""
) -> list[FieldError]:
    """One :class:`FieldError` per pydantic error, its location joined with dots."""
    items: Sequence[Any] = error.errors()
    out = []
    for item in items:
        loc = [str(part) for part in item.get("loc", ())]
        field = ".".join([prefix, *loc] if prefix else loc) or prefix or "body"
        out.append(FieldError(field=field, detail=str(item.get("msg", "invalid"))))
    return out


def invalid(error: ValidationError, prefix: str) -> ApiProblem:
    """A 422 problem from a model's validation error, fields under ``prefix``."""
    errors = field_errors(error, prefix)
    detail = "; ".join(f"{e.field}: {e.detail}" for e in errors)
    return ApiProblem(422, "invalid-field", detail, errors=errors)


def install_handlers(app: FastAPI) -> None:
    """Register the problem handlers on ``app``."""
    app.add_exception_handler(ApiProblem, _on_problem)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, _on_validation)  # type: ignore[arg-type]
    app.add_exception_handler(HTTPException, _on_http)  # type: ignore[arg-type]
    app.add_exception_handler(DocumentNotFoundError, _on_not_found)
    app.add_exception_handler(BlobNotFoundError, _on_not_found)
    app.add_exception_handler(StaleVersionError, _on_stale)  # type: ignore[arg-type]
    app.add_exception_handler(RendererBusyError, _on_busy)
    app.add_exception_handler(QuotaExceededError, _on_quota)  # type: ignore[arg-type]
    app.add_exception_handler(MemoryBudgetError, _on_memory)
    app.add_exception_handler(OverBudgetError, _on_over_budget)
    app.add_exception_handler(DatabaseUnavailableError, _on_no_database)
    app.add_exception_handler(GLUnavailableError, _on_no_gl)
    app.add_exception_handler(RenderProcessError, _on_render_process)
    app.add_exception_handler(GPULimitError, _on_gpu_limit)
    app.add_exception_handler(UnrenderableError, _on_unrenderable)
    app.add_exception_handler(Exception, _on_crash)


async def _on_problem(request: Request, exc: ApiProblem) -> JSONResponse:
    return problem_response(
        exc.status,
        exc.slug,
        exc.detail,
        instance=request.url.path,
        errors=exc.errors,
        headers=exc.headers,
    )


async def _on_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = field_errors(exc)
    malformed = any(item.get("type") == "json_invalid" for item in exc.errors())
    status, slug = (400, "malformed-json") if malformed else (422, "invalid-field")
    detail = "; ".join(f"{e.field}: {e.detail}" for e in errors) or "invalid request"
    return problem_response(status, slug, detail, instance=request.url.path, errors=errors)


async def _on_http(request: Request, exc: HTTPException) -> JSONResponse:
    if isinstance(exc, StreamProblem):
        slug: str | None = exc.slug
        errors = exc.errors
    else:
        slug = {404: "not-found", 405: "method-not-allowed", 413: "too-large"}.get(exc.status_code)
        errors = []
    return problem_response(
        exc.status_code,
        slug,
        str(exc.detail),
        instance=request.url.path,
        errors=errors,
        headers=exc.headers,
    )


async def _on_not_found(request: Request, exc: Exception) -> JSONResponse:
    return problem_response(
        404, "not-found", "no such document or image", instance=request.url.path
    )


async def _on_stale(request: Request, exc: StaleVersionError) -> JSONResponse:
    detail = f"If-Match names version {exc.expected}; the document is at version {exc.current}"
    return problem_response(
        412,
        "stale-version",
        detail,
        instance=request.url.path,
        errors=[FieldError(field="header.If-Match", detail=detail)],
        headers={"ETag": f'"{exc.current}"'},
    )


def _retry_later(request: Request, kind: str, detail: str) -> JSONResponse:
    """503 ``kind`` with the instance's ``Retry-After`` (settings.retry_after_s)."""
    retry = str(getattr(request.app.state, "retry_after_s", 5))
    return problem_response(
        503,
        kind,
        f"{detail}; retry in {retry} s",
        instance=request.url.path,
        headers={"Retry-After": retry},
    )


async def _on_busy(request: Request, exc: Exception) -> JSONResponse:
    return _retry_later(request, "renderer-busy", "the render queue is full")


async def _on_quota(request: Request, exc: QuotaExceededError) -> JSONResponse:
    # bytes: the content is too large (413); a count: the caller may not have more (403)
    status = 413 if exc.quota == "max_document_bytes" else 403
    setting = f"MOCK3D_{exc.quota.upper()}"
    return problem_response(
        status,
        "quota-exceeded",
        f"{exc} ({setting}={exc.limit})",
        instance=request.url.path,
        errors=[FieldError(field=f"quota.{exc.quota}", detail=f"at most {exc.limit}")],
    )


async def _on_memory(request: Request, exc: Exception) -> JSONResponse:
    return _retry_later(request, "memory-busy", f"{exc} (MOCK3D_MEMORY_BUDGET_BYTES)")


async def _on_over_budget(request: Request, exc: Exception) -> JSONResponse:
    return problem_response(
        413,
        "over-memory-budget",
        f"{exc} (MOCK3D_MEMORY_BUDGET_BYTES): a smaller image or render fits",
        instance=request.url.path,
    )


async def _on_no_database(request: Request, exc: Exception) -> JSONResponse:
    log.warning("database unavailable: %s", exc)
    return _retry_later(request, "database-unavailable", str(exc))


async def _on_no_gl(request: Request, exc: Exception) -> JSONResponse:
    return problem_response(
        503,
        "renderer-unavailable",
        f"the GL renderer is unavailable: {exc}",
        instance=request.url.path,
        headers={"Retry-After": "60"},
    )


async def _on_render_process(request: Request, exc: Exception) -> JSONResponse:
    log.error("render failed: %s", exc)  # the next render starts a new render process
    return _retry_later(request, "renderer-failed", str(exc))


async def _on_gpu_limit(request: Request, exc: Exception) -> JSONResponse:
    return problem_response(
        422,
        "beyond-gpu-limits",
        f"the document exceeds the GPU renderer: {exc}",
        instance=request.url.path,
    )


async def _on_unrenderable(request: Request, exc: Exception) -> JSONResponse:
    return problem_response(
        422,
        "unrenderable",
        f"the document cannot be rendered: {exc}",
        instance=request.url.path,
    )


async def _on_crash(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(
        500, "internal", "internal server error (logged on the server)", instance=request.url.path
    )
