"""What each quality level costs on a device, measured on a :class:`Relighter` in units of
the baseline pass B, for :func:`server.render.quality.choose` (the viewer's page takes the
same measurements in slices, web/viewer/session.js)."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np

from server.render.frame import Frame
from server.render.quality import Quality
from server.render.relight import Relighter
from server.scene.model import Document, Light


def calibrate(
    frame: Frame,
    document: Document,
    images: Mapping[str, np.ndarray],
    levels: Sequence[Quality],
    lights: Sequence[Light] | None = None,
    *,
    frames: int = 3,
) -> tuple[float, dict[str, float]]:
    """Measure on ``frame``'s device what each quality level costs for ``document``: the
    baseline pass B (s) and each level's relight frame time in units of B (the median of
    ``frames`` frames after one warm-up), for :func:`server.render.quality.choose`."""
    if frames < 1:
        raise ValueError(f"frames: expected at least 1, got {frames}")
    width, height = document.canvas.width, document.canvas.height
    baseline = frame.baseline_s(width, height)
    costs = {}
    for level in levels:
        with Relighter(frame, document, images, heights="scan", quality=level) as relighter:
            relighter.relight(lights)
            times = []
            for _ in range(frames):
                start = time.perf_counter()
                relighter.relight(lights)
                times.append(time.perf_counter() - start)
        costs[level.name] = float(np.median(times)) / baseline
    return baseline, costs
