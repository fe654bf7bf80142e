"""Choosing a renderer: the GLSL path when EGL works, the numpy reference otherwise.

``auto`` tries the GL path and falls back to numpy with one warning naming the cause
(no EGL context, or a document beyond the GPU path's limits); ``gl`` and ``numpy`` are
exact requests, and a GL failure under ``gl`` is an error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from server.render.context import GLUnavailableError
from server.render.converge import dense_document
from server.render.limits import GPULimitError
from server.render.renderer import GLRenderer
from server.scene.model import Document, Light
from server.scene.render import render_document
from server.scene.resize import resized

Backend = Literal["auto", "gl", "numpy"]
BACKENDS: tuple[str, ...] = ("auto", "gl", "numpy")


@dataclass(frozen=True)
class Rendered:
    """A render, the back end that made it, and why ``auto`` fell back (if it did)."""

    rgba: np.ndarray
    backend: Literal["gl", "numpy"]
    warning: str | None = None


def render_with(
    document: Document,
    images: Mapping[str, np.ndarray],
    *,
    lights: Sequence[Light] | None = None,
    backend: Backend = "auto",
    renderer: GLRenderer | None = None,
    size: tuple[int, int] | None = None,
    converged: bool = False,
) -> Rendered:
    """Render ``document`` with the requested back end (straight RGBA, row 0 = top).

    Parameters
    ----------
    renderer : GLRenderer, optional
        A long-lived GL renderer to use; without one a renderer is made for this call.
    size : (width, height), optional
        Render the same scene on a canvas of this size (``scene.resize``): a sharp
        thumbnail, not a resampled picture.
    converged : bool
        The image at rest (``converge.py``): the GL path's frames at rest, numpy's render at
        the dense reference's settings.

    Raises
    ------
    GLUnavailableError, GPULimitError
        Under ``backend="gl"`` when the GL path cannot render the document.
    ValueError
        If ``backend`` is unknown, or the document's images are missing or malformed.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if size is not None:
        document, lights = resized(document, images, lights, size)
    # numpy's image at rest: one frame at the dense settings
    oracle = dense_document(document) if converged else document
    if backend == "numpy":
        return Rendered(render_document(oracle, images, lights=lights).rgba, "numpy")
    try:
        if renderer is not None:
            rgba = renderer.render(document, images, lights=lights, converged=converged).rgba
        else:
            with GLRenderer(queue_size=1) as own:
                rgba = own.render(document, images, lights=lights, converged=converged).rgba
        return Rendered(rgba, "gl")
    except (GLUnavailableError, GPULimitError) as error:
        if backend == "gl":
            raise
        reference = render_document(oracle, images, lights=lights).rgba
        return Rendered(reference, "numpy", f"GL renderer not used ({error}); rendered with numpy")
