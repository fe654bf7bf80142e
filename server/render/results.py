"""What a frame of a :class:`~server.render.relight.Relighter` gives back: its image and
the wall times of its passes (:class:`FrameResult`, timed by :class:`Clock`), and its
intermediate passes read back from their atlases (:class:`FramePasses`,
:func:`read_passes`)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from server.render.frame import Frame
from server.render.passes import split_atlas
from server.render.resolution import Resolution, Target


@dataclass(frozen=True)
class FramePasses:
    """Intermediate passes read back as numpy arrays (scene rows, row 0 = top)."""

    prepared: np.ndarray  # (L, H, W, 4): field.x, field.y, alpha, base
    heights: np.ndarray  # (NL, L, H, W, 4): F0, F1, alpha, domain
    visibility: np.ndarray  # (L, H, W, 4): lights 0..3
    ao: np.ndarray  # (L, H, W)
    paint: np.ndarray | None  # (3, L, H, W, 4); None: layers went straight onto the composite


@dataclass(frozen=True)
class FrameResult:
    rgba: np.ndarray
    passes: FramePasses | None
    timings_s: dict[str, float]


class Clock:
    """Wall time of each pass (the GL queue is drained first, so a lap is the pass's)."""

    def __init__(self, frame: Frame) -> None:
        self.frame = frame
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        self.frame.finish()
        now = time.perf_counter()
        self.laps[name] = now - self._last
        self._last = now


def read_passes(
    frame: Frame, atlases: Mapping[str, Target], canvas: Resolution, light_rows: int
) -> FramePasses:
    """The passes of a frame drawn at ``canvas``'s size, read back from its ``atlases``
    (``prepared``, ``heights`` with ``light_rows`` rows, ``vis``, ``ao`` and, where the
    frame has one, ``paint``)."""
    count, width, height = canvas.columns, canvas.width, canvas.height

    def split(name: str, rows: int = 1, attachment: int = 0) -> np.ndarray:
        textures, fbo = atlases[name]
        # vis and AO may share a framebuffer with the heights (the upsample's outputs)
        if attachment == 0 and len(fbo.color_attachments) > 1:
            attachment = [id(t) for t in fbo.color_attachments].index(id(textures[0]))
        data = frame.read_target(fbo, attachment)[: rows * height]
        return split_atlas(data, count, rows, width, height)

    return FramePasses(
        prepared=split("prepared")[0],
        heights=split("heights", rows=light_rows),
        visibility=split("vis")[0],
        ao=split("ao")[0][..., 0],
        paint=(
            np.stack([split("paint", attachment=k)[0] for k in range(3)])
            if "paint" in atlases
            else None
        ),
    )
