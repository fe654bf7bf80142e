"""The image at rest, past one frame's sampling: AO directions and soft-shadow rays added
frame after frame while the light rests (issue 15; docs/conventions.md "Converging at
rest").

A frame traces the horizon AO in ``ao_directions`` directions, at ``2π (k + ½) / D``, and a
soft light with ``soft_shadow_rays`` rays, at offsets ``(m + ½) / R`` across its diameter.
Frame ``i`` at rest moves both by a phase, ``(j_i + ½) / n`` of one step for a permutation
``j`` of ``0 … n − 1`` (``n`` a power of three), and keeps the running mean of the frames'
visibility and AO. After ``n`` frames the mean is that of ``n · D`` directions and ``n · R``
rays evenly spaced, exactly as one frame with that many would trace them (up to the AO's
clamp to [0, 1], taken per frame). The order takes the phases grid by grid (the middle,
then the grid of 3, of 9, …: each a refinement of the one before), and the image is shaded
again only when the frames so far make a whole grid: each image shown is a finer
quadrature of the same integrals than the last, so the image closes in on the dense one
without the flicker of a part-filled grid (tests/render/test_converge.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import moderngl

from server.render.frame import Frame
from server.scene.model import Document, Light, PointLight

#: what the mean at rest reaches at least: the dense reference of issue 15
DENSE_AO_DIRECTIONS = 64
DENSE_SOFT_RAYS = 256

#: ``rest`` frames (relight.render) that are sure to reach the dense image
ALL_FRAMES = 1 << 30

Target = tuple[list[moderngl.Texture], moderngl.Framebuffer]


def dense_document(document: Document) -> Document:
    """``document`` at the dense reference's settings (the numpy oracle's image at rest)."""
    settings = document.render
    dense = {
        "ao_directions": max(settings.ao_directions, DENSE_AO_DIRECTIONS),
        "soft_shadow_rays": max(settings.soft_shadow_rays, DENSE_SOFT_RAYS),
    }
    return document.model_copy(update={"render": settings.model_copy(update=dense)})


def frames_needed(per_frame: int, dense: int) -> int:
    """Frames of ``per_frame`` samples that make at least ``dense``: a power of three."""
    n = 1
    while n * per_frame < dense:
        n *= 3
    return n


def phase_order(n: int) -> list[int]:
    """The slots ``(j + ½) / n`` of one step (``n`` a power of three) level by level: the
    middle (the grid of 1), then what the grid of 3 adds, then that of 9, …: after 1, 3, 9, …
    frames the phases taken are a whole grid, each the one before refined three times."""
    order = [(n - 1) // 2]
    size = 1
    while size < n:
        size *= 3
        stride = n // size
        grid = [((2 * i + 1) * stride - 1) // 2 for i in range(size)]
        order += [j for j in grid if j not in order]
    return order


def complete(frames: int) -> bool:
    """Whether the mean of the first ``frames`` phases is that of a whole grid (a power of
    three: phase_order)."""
    while frames % 3 == 0:
        frames //= 3
    return frames == 1


def _soft(light: Light) -> bool:
    if isinstance(light, PointLight):
        return light.radius_px > 0.0
    return light.angular_radius_deg > 0.0


@dataclass(frozen=True)
class Schedule:
    """How many frames at rest each of AO and soft shadows takes (1: nothing to add)."""

    ao_frames: int
    ray_frames: int

    @classmethod
    def of(cls, document: Document, lights: Sequence[Light]) -> Schedule:
        settings = document.render
        ao = 1
        if settings.ao == "horizon":
            ao = frames_needed(settings.ao_directions, DENSE_AO_DIRECTIONS)
        rays = 1
        if settings.shadows and settings.soft_shadows and any(_soft(light) for light in lights):
            rays = frames_needed(settings.soft_shadow_rays, DENSE_SOFT_RAYS)
        return cls(ao, rays)

    @property
    def frames(self) -> int:
        """Frames at rest to the dense image, the ordinary frame (frame 0) included."""
        return max(self.ao_frames, self.ray_frames)

    def phase(self, pass_frames: int, step: int) -> float | None:
        """Frame ``step``'s phase of a pass converging over ``pass_frames`` frames (None
        once it has converged)."""
        if step >= pass_frames:
            return None
        return (phase_order(pass_frames)[step] + 0.5) / pass_frames


def accumulate(frame: Frame, mean: Target, sample: Target, samples: int) -> Target:
    """A new target holding ``mean`` (of ``samples`` frames) moved to take ``sample`` in."""
    texture = mean[0][0]
    width, height = texture.size
    made = frame.target(width, height)
    rect = (0, 0, width, height)
    textures = {"u_mean": texture, "u_sample": sample[0][0]}
    frame.draw("accumulate", made[1], rect, {"u_weight": 1.0 / (samples + 1)}, textures)
    return made


class Rest:
    """The running means of visibility and AO while the light rests: frame 0 is the
    ordinary frame's (``vis``, ``ao``, not owned here), each :meth:`advance` adds one."""

    def __init__(self, schedule: Schedule, vis: Target, ao: Target) -> None:
        self.schedule = schedule
        self.step = 0
        self.means: dict[str, Target] = {"vis": vis, "ao": ao}
        self._owned: list[str] = []  # in the order taken (the release order is recorded)

    def advance(self, frame: Frame, sample: Callable[[str, float], Target]) -> bool:
        """Frame ``step + 1``: each pass not yet converged drawn at its next phase by
        ``sample(name, phase)`` and taken into its mean; False once every pass has."""
        step = self.step + 1
        if step >= self.schedule.frames:
            return False
        passes = (("vis", self.schedule.ray_frames), ("ao", self.schedule.ao_frames))
        for name, frames in passes:
            phase = self.schedule.phase(frames, step)
            if phase is None:
                continue
            drawn = sample(name, phase)
            mean = accumulate(frame, self.means[name], drawn, step)
            frame.release(*drawn[0], drawn[1])
            self._drop(frame, name)
            self.means[name] = mean
            self._owned.append(name)
        self.step = step
        return True

    @property
    def complete(self) -> bool:
        """Whether the frames so far make whole grids of phases (phase_order): the means
        are then worth shading."""
        return complete(self.step + 1)

    def _drop(self, frame: Frame, name: str) -> None:
        if name in self._owned:
            textures, fbo = self.means[name]
            frame.release(*textures, fbo)
            self._owned.remove(name)

    def release(self, frame: Frame) -> None:
        for name in list(self._owned):
            self._drop(frame, name)
