"""The server's GL renderer: one context, owned by one worker thread, with a bounded queue.

A moderngl context is current on the thread that made it (glcontext), while a web server
calls from many threads. So ``GLRenderer`` keeps a single-thread executor that creates the
context on first use and runs every frame; callers submit jobs and wait. At most
``queue_size`` jobs may wait or run at once: one more is refused at once with
:class:`RendererBusyError` (the web service answers 503 with Retry-After), never queued
without bound.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

from server.render.context import create_context, renderer_string
from server.render.converge import ALL_FRAMES
from server.render.frame import Frame
from server.render.relight import render
from server.render.results import FrameResult
from server.scene.model import Document, Light
from server.scene.resize import resized

T = TypeVar("T")


class RendererBusyError(RuntimeError):
    """The render queue is full; try again later."""


class GLRenderer:
    """Render documents through the GLSL pipeline on a private worker thread.

    Parameters
    ----------
    queue_size : int
        Jobs that may be waiting or running at once.
    """

    def __init__(self, queue_size: int = 4) -> None:
        if queue_size < 1:
            raise ValueError(f"queue_size: expected at least 1, got {queue_size}")
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mock3d-gl")
        self._slots = threading.BoundedSemaphore(queue_size)
        self._frame: Frame | None = None

    def _frame_on_worker(self) -> Frame:
        if self._frame is None:
            self._frame = Frame(create_context())
        return self._frame

    def _submit(self, job: Callable[[Frame], T]) -> T:
        if not self._slots.acquire(blocking=False):
            raise RendererBusyError("the GL render queue is full")

        def run() -> T:
            try:
                return job(self._frame_on_worker())
            finally:
                self._slots.release()

        try:
            return self._executor.submit(run).result()
        except RuntimeError as error:
            if "shutdown" in str(error):
                self._slots.release()
                raise RendererBusyError("the GL renderer is shut down") from error
            raise

    def run(self, job: Callable[[Frame], T]) -> T:
        """Run ``job`` on the worker's frame (its context is current there), within the
        queue bound; RendererBusyError when the queue is full."""
        return self._submit(job)

    def render(
        self,
        document: Document,
        images: Mapping[str, np.ndarray],
        *,
        lights: Sequence[Light] | None = None,
        size: tuple[int, int] | None = None,
        passes: bool = False,
        heights: str = "scan",
        converged: bool = False,
    ) -> FrameResult:
        """Render ``document`` (straight RGBA float64, row 0 = top) and, if asked, its passes.

        ``size = (width, height)`` renders the same scene on a canvas of that size
        (``scene.resize``), e.g. for thumbnails; ``heights`` as in ``relight.render``;
        ``converged``: the image at rest, every frame at rest drawn (``converge.py``).

        Raises
        ------
        RendererBusyError
            When ``queue_size`` jobs are already waiting or running.
        GLUnavailableError
            When no EGL context can be created.
        GPULimitError
            When the document needs more layers, lights or rays than the GPU path has.
        """
        if size is not None:
            document, lights = resized(document, images, lights, size)
        rest = ALL_FRAMES if converged else 0
        return self._submit(
            lambda frame: render(
                frame, document, images, lights, passes=passes, heights=heights, rest=rest
            )
        )

    def info(self) -> str:
        """The GL renderer and version strings of the worker's context."""
        return self._submit(lambda frame: renderer_string(frame.ctx))

    def close(self) -> None:
        """Finish running jobs and release the context."""

        def release() -> None:
            if self._frame is not None:
                self._frame.ctx.release()
                self._frame = None

        self._executor.submit(release).result()
        self._executor.shutdown(wait=True)

    def __enter__(self) -> GLRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
