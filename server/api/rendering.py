"""Renders for the web service: the bounded GL worker, the numpy fallback, a PNG cache.

Every render goes through :class:`RenderService`. Under ``auto`` the GL renderer
(one context on one worker thread, ``render_queue`` jobs at most) is tried first; if no
EGL context can be made the service says so once in the log and renders with numpy from
then on, and a document beyond the GPU limits is rendered with numpy alone. The numpy
path is bounded by the same queue size. A full queue raises ``RendererBusyError``,
which the API answers with 503 and ``Retry-After``. Finished PNGs are cached by
document id, version and parameters (a version never changes, so no entry goes stale).
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Hashable, Mapping, Sequence
from typing import Literal

import numpy as np

from server.render.backend import render_with
from server.render.context import GLUnavailableError
from server.render.limits import GPULimitError
from server.render.mesh import build_mesh_shape
from server.render.renderer import GLRenderer, RendererBusyError
from server.scene.builders.base import Built, Progress
from server.scene.builders.mesh import MeshParams, TriangleMesh
from server.scene.model import Document, Light
from server.storage.codecs import encode_png

log = logging.getLogger("mock3d.render")
Backend = Literal["auto", "gl", "numpy"]


class UnrenderableError(ValueError):
    """A valid document the renderers cannot draw (a degenerate placement, say)."""


class RenderService:
    """Renders documents to 8-bit RGBA PNG bytes, bounded and cached."""

    def __init__(self, backend: Backend, queue_size: int, cache_bytes: int) -> None:
        self.backend = backend
        self._gl = GLRenderer(queue_size) if backend != "numpy" else None
        self._gl_failure: str | None = None
        self._slots = threading.BoundedSemaphore(queue_size)
        self._cache = _PngCache(cache_bytes)
        self.last_backend: Literal["gl", "numpy", "not yet used"] = "not yet used"

    def render_png(
        self,
        key: Hashable,
        document: Document,
        images: Mapping[str, np.ndarray],
        lights: Sequence[Light] | None,
        size: tuple[int, int],
        *,
        converged: bool = False,
    ) -> bytes:
        """The PNG of ``document`` at ``size = (width, height)``, from the cache if there;
        ``converged``: the image at rest (server/render/converge.py).

        ``key`` must identify the document version and every parameter.
        """
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        try:
            rgba = self._render(document, images, lights, size, converged)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as error:
            # valid models can still be degenerate (a placement scale of 1e-320 is > 0)
            raise UnrenderableError(f"{type(error).__name__}: {error}") from error
        png = encode_png(np.rint(np.clip(rgba, 0.0, 1.0) * 255.0).astype(np.uint8))
        self._cache.put(key, png)
        return png

    def _render(
        self,
        document: Document,
        images: Mapping[str, np.ndarray],
        lights: Sequence[Light] | None,
        size: tuple[int, int],
        converged: bool,
    ) -> np.ndarray:
        if self._gl is not None and self._gl_failure is None:
            try:
                rgba = self._gl.render(
                    document, images, lights=lights, size=size, converged=converged
                ).rgba
                self.last_backend = "gl"
                return rgba
            except GLUnavailableError as error:
                if self.backend == "gl":
                    raise
                self._gl_failure = str(error)
                log.warning("GL renderer unavailable (%s); rendering with numpy", error)
            except GPULimitError as error:
                if self.backend == "gl":
                    raise
                log.info("document %s beyond the GPU path (%s); numpy", document.id, error)
        return self._render_numpy(document, images, lights, size, converged)

    def _render_numpy(
        self,
        document: Document,
        images: Mapping[str, np.ndarray],
        lights: Sequence[Light] | None,
        size: tuple[int, int],
        converged: bool,
    ) -> np.ndarray:
        if not self._slots.acquire(blocking=False):
            raise RendererBusyError("the numpy render queue is full")
        try:
            rendered = render_with(
                document, images, lights=lights, backend="numpy", size=size, converged=converged
            )
        finally:
            self._slots.release()
        self.last_backend = "numpy"
        return rendered.rgba

    def build_mesh(
        self, mesh: TriangleMesh, params: MeshParams, progress: Progress | None = None
    ) -> Built:
        """A shape map from a decoded mesh, rendered on the GL worker (there is no numpy
        path: GLUnavailableError where the service has no GL)."""
        if self._gl is None or self._gl_failure is not None:
            reason = self._gl_failure or "the service renders with numpy only (render_backend)"
            raise GLUnavailableError(f"the mesh builder renders with OpenGL: {reason}")
        return self._gl.run(lambda frame: build_mesh_shape(mesh, params, frame.ctx, progress))

    def close(self) -> None:
        """Finish running renders and release the GL context."""
        if self._gl is not None:
            self._gl.close()


class _PngCache:
    """A thread-safe LRU of PNG bytes, bounded in bytes."""

    def __init__(self, max_bytes: int) -> None:
        self._max_bytes = max_bytes
        self._items: OrderedDict[Hashable, bytes] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> bytes | None:
        with self._lock:
            data = self._items.get(key)
            if data is not None:
                self._items.move_to_end(key)
            return data

    def put(self, key: Hashable, data: bytes) -> None:
        if len(data) > self._max_bytes:
            return
        with self._lock:
            if key not in self._items:
                self._items[key] = data
                self._bytes += len(data)
            while self._bytes > self._max_bytes:
                _, dropped = self._items.popitem(last=False)
                self._bytes -= len(dropped)
