"""Renders for the web service: the bounded GL worker, the numpy fallback, a PNG cache.

Every render goes through :class:`RenderService`. A render not in the cache is admitted
by the process's :class:`~server.api.admission.RenderQueue` (``render_workers`` running,
``render_queue`` waiting; one more raises ``RendererBusyError``, which the API answers
with 503 and ``Retry-After``) and, where a memory budget is given, reserves its estimated
bytes (:func:`render_bytes`) first. Under ``auto`` the GL renderer is tried first, in a
process of its own at a lower priority (:class:`~server.render.process.RenderProcess`:
moderngl holds the GIL while llvmpipe draws, which would stall this process's other
requests); if no EGL context can be made the service says so once in the log and
renders with numpy (here: numpy releases the GIL in its loops) from then on, and a
document beyond the GPU limits is rendered with numpy alone. Finished PNGs are cached
by document id, version and parameters (a version never changes, so no entry goes
stale); a cached PNG is served without queueing.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections import OrderedDict
from collections.abc import Hashable, Iterator, Mapping, Sequence
from typing import Literal

import numpy as np

from server.api.admission import MemoryBudget, RenderQueue
from server.render.backend import render_with
from server.render.context import GLUnavailableError
from server.render.limits import GPULimitError
from server.render.process import DEFAULT_NICE, RenderProcess
from server.scene.builders.base import Built
from server.scene.builders.mesh import MeshParams, TriangleMesh
from server.scene.model import Document, Light
from server.storage.codecs import encode_png

log = logging.getLogger("mock3d.render")
Backend = Literal["auto", "gl", "numpy"]
GLState = Literal["off", "not started", "ready", "unavailable"]
#: bytes a render holds per pixel of its size, and per pixel and visible layer more
#: (measured: the GL path on llvmpipe about 400 and 130 at 512², numpy about 300 a layer)
RENDER_PX_BYTES = 400
LAYER_PX_BYTES = 200
#: bytes per sample of each source image while rendering (measured through the API, the
#: stored blob's decode included: 13 on the GL path, 9 on numpy; renders hold uploads in
#: float32, server/scene/_validate.py; it was 27 with float64 copies)
SOURCE_SAMPLE_BYTES = 16


def render_bytes(
    document: Document, images: Mapping[str, np.ndarray], size: tuple[int, int]
) -> int:
    """The bytes a render of ``document`` at ``size = (width, height)`` is estimated to
    hold at its peak, from its size, its visible layers and its images' sizes."""
    layers = sum(1 for layer in document.layers if layer.visible)
    pixels = size[0] * size[1]
    samples = sum(int(image.size) for image in images.values())
    return pixels * (RENDER_PX_BYTES + LAYER_PX_BYTES * layers) + samples * SOURCE_SAMPLE_BYTES


class UnrenderableError(ValueError):
    """A valid document the renderers cannot draw (a degenerate placement, say)."""


class RenderService:
    """Renders documents to 8-bit RGBA PNG bytes, bounded and cached."""

    def __init__(
        self,
        backend: Backend,
        queue: RenderQueue,
        cache_bytes: int,
        budget: MemoryBudget | None = None,
        *,
        nice: int = DEFAULT_NICE,
    ) -> None:
        self.backend = backend
        self.queue = queue
        self.budget = budget
        # started on the first GL render; the queue admits first, so it never refuses
        self._gl = RenderProcess(nice=nice) if backend != "numpy" else None
        self._gl_failure: str | None = None
        self._gl_ready = False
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
            with self._admitted(document, images, size):
                rgba = self._render(document, images, lights, size, converged)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as error:
            # valid models can still be degenerate (a placement scale of 1e-320 is > 0)
            raise UnrenderableError(f"{type(error).__name__}: {error}") from error
        png = encode_png(_quantised(rgba))
        self._cache.put(key, png)
        return png

    @contextlib.contextmanager
    def _admitted(
        self, document: Document, images: Mapping[str, np.ndarray], size: tuple[int, int]
    ) -> Iterator[None]:
        """Reserve the render's memory (refused at once past the budget), then a place in
        the queue (refused at once when full), for the block."""
        reserved: contextlib.AbstractContextManager[None] = contextlib.nullcontext()
        if self.budget is not None:
            estimate = render_bytes(document, images, size)
            reserved = self.budget.reserve(estimate, f"a {size[0]}×{size[1]} render")
        with reserved, self.queue.admit():
            yield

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
                self.last_backend, self._gl_ready = "gl", True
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
        rendered = render_with(
            document, images, lights=lights, backend="numpy", size=size, converged=converged
        )
        self.last_backend = "numpy"
        return rendered.rgba

    def build_mesh(self, mesh: TriangleMesh, params: MeshParams) -> Built:
        """A shape map from a decoded mesh, rendered in the render process (there is no
        numpy path: GLUnavailableError where the service has no GL)."""
        if self._gl is None or self._gl_failure is not None:
            reason = self._gl_failure or "the service renders with numpy only (render_backend)"
            raise GLUnavailableError(f"the mesh builder renders with OpenGL: {reason}")
        return self._gl.build_mesh(mesh, params)

    def gl_worker(self) -> tuple[GLState, str | None]:
        """The GL worker's state and, if unavailable, why. ``ready``: a GL render ran, so
        its context exists; ``not started``: the context is made by the first GL render
        (a health check never makes one); ``off``: the service renders with numpy only."""
        if self._gl is None:
            return "off", None
        if self._gl_failure is not None:
            return "unavailable", self._gl_failure
        return ("ready" if self._gl_ready else "not started"), None

    def close(self) -> None:
        """Finish running renders and release the GL context."""
        if self._gl is not None:
            self._gl.close()


def _quantised(rgba: np.ndarray) -> np.ndarray:
    """8-bit RGBA: the render process's frames already are; numpy's are floats in [0, 1]."""
    if rgba.dtype == np.uint8:
        return rgba
    quantised: np.ndarray = np.rint(np.clip(rgba, 0.0, 1.0) * 255.0).astype(np.uint8)
    return quantised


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
