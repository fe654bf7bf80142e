"""A document set up once on a :class:`Frame` and relit many times (DESIGN.md §8–9).

Everything that does not depend on the lights is done once, when the document is set
up: uploads, the prepared layers (canvas-frame field, coverage, base depth), the
environment's mip atlas and the background. Each frame then runs only the passes that
depend on the lights: heights, visibility, AO, paint, compose, present. With a reduced
:class:`Quality` the first three run on the document scaled by ``k = quality.scale``
(``scene/resize.py``) and ``upsample.frag`` brings them back to the canvas (edge-aware:
values never cross a layer's rim, and coverage comes from the full canvas). With
``quality.extra_lights_scale`` the lights past the first run on a third, smaller canvas in
the frames whose paint reads the reduced passes itself (lib/upsample.glsl
``upsampleMergedExtra``).

:func:`render` is one set-up and one frame. The viewer and the benchmark keep a
:class:`Relighter` and call :meth:`Relighter.relight` as the light moves. Each resolution
is a :class:`~server.render.resolution.Resolution` (``resolution.py``, its geometry passes
there too); ``reduced.py`` readies a reduced level's passes for shading, ``results.py``
holds what a frame gives back, and ``calibrate.py`` measures the levels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import moderngl
import numpy as np

from server.render.converge import Rest, Schedule
from server.render.frame import Frame
from server.render.limits import check_limits
from server.render.quality import FULL, Quality
from server.render.reduced import Reduced, merged, upsample
from server.render.resolution import Resolution, Target
from server.render.results import Clock, FramePasses, FrameResult, read_passes
from server.render.shade_passes import (
    Painter,
    compose_pass,
    layer_order,
    paint_pass,
    surface_pass,
    transmits,
)
from server.scene.compose import background_plane, environment_pyramid, unpremultiply
from server.scene.lights import OVERHEAD
from server.scene.model import Document, Light
from server.scene.resize import resized, scale_lights

HEIGHTS_METHODS = ("walk", "scan")


class Relighter:
    """``document`` set up on ``frame`` for frames under changing lights.

    heights : ``walk`` or ``scan``
        How heights (and hard shadows, where the band scan applies) are computed.
    quality : Quality
        The resolution of heights, shadows and AO (``quality.py``).
    """

    def __init__(
        self,
        frame: Frame,
        document: Document,
        images: Mapping[str, np.ndarray],
        *,
        heights: str = "scan",
        quality: Quality = FULL,
    ) -> None:
        if heights not in HEIGHTS_METHODS:
            raise ValueError(f"heights: expected 'walk' or 'scan', got {heights!r}")
        check_limits(document, document.lights, frame.max_texture)
        self.frame = frame
        self.document = document
        self.method = heights
        self.quality = quality
        self._setup: list[Any] = []
        self._last: list[Any] = []
        self._shaded: list[Any] = []
        self._rest: Rest | None = None
        self._atlases: dict[str, Target] = {}
        self._lights: list[Light] = []
        self._full_passes = True
        try:
            self._set_up(images)
        except BaseException:
            self.close()
            raise

    def _set_up(self, images: Mapping[str, np.ndarray]) -> None:
        frame, document = self.frame, self.document
        geometry_doc = self.quality.apply(document)  # paint keeps the document's own settings
        self.full = Resolution(frame, geometry_doc, images, self._setup)
        self.uploads = [{k: frame.upload(v) for k, v in i.images.items()} for i in self.full.layers]
        self._setup.extend(t for u in self.uploads for t in u.values())
        self.full.prepare(frame, self.uploads)
        full = self.full
        self.surface = self._surface(attachments=4)
        # nothing transmits and the order is the list's: each layer is painted straight
        # onto the composite with "over" blending (no paint atlas, no compositing steps)
        listed = layer_order(document, full.layers) == "list"
        self.over = not transmits(full.layers) and listed
        # at a reduced level, paint reads the merged small atlas wherever compositing needs
        # no canvas-size heights (list order): no upsample
        self.merged_paint = listed
        # the real-time paint's surface in one texel per pixel (surface_packed), for the
        # layers painted straight onto the composite (list order, letting nothing through)
        self.packed = (
            self._surface(packed=True) if self.merged_paint and self.quality.scale < 1.0 else None
        )
        self.small = self._scaled(geometry_doc, images, self.quality.scale)
        self.k = self.small.width / self.full.width
        # the lights past the first on a smaller canvas, where paint reads the merged atlases
        extra = self.quality.extra_lights_scale
        self.extra: Resolution | None = None
        reduced = self.small is not self.full
        if reduced and self.merged_paint and extra is not None and extra < self.quality.scale:
            self.extra = self._scaled(geometry_doc, images, extra)
        self.k_extra = self.k if self.extra is None else self.extra.width / self.full.width
        pyramid = environment_pyramid(document, images, for_render=True)
        env, levels = frame.mip_atlas_of(pyramid)
        self._setup.append(env)
        self.env = (env, levels, (pyramid[0].shape[1], pyramid[0].shape[0]))
        plane = background_plane(document, images, for_render=True)
        self.background = frame.upload(plane)
        self._setup.append(self.background)
        self.plain_background = (
            (plane[0, 0, 0], plane[0, 0, 1], plane[0, 0, 2], plane[0, 0, 3])
            if document.background.image is None
            else None
        )

    def _scaled(
        self, geometry_doc: Document, images: Mapping[str, np.ndarray], scale: float
    ) -> Resolution:
        """The canvas of ``geometry_doc`` scaled by ``scale``, prepared (the full one at 1)."""
        if scale >= 1.0:
            return self.full
        width, height = self.full.width, self.full.height
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        scaled_doc, _ = resized(geometry_doc, images, None, size)
        canvas = Resolution(self.frame, scaled_doc, images, self._setup)
        canvas.prepare(self.frame, self.uploads)
        return canvas

    def _surface(self, *, attachments: int = 1, packed: bool = False) -> Target:
        """The set-up's surface atlas (surface.frag; ``packed``: surface_packed)."""
        full = self.full
        made = self.frame.target(full.columns * full.width, full.height, attachments=attachments)
        self._setup.extend([*made[0], made[1]])
        surface_pass(
            self.frame,
            self.document,
            full.layers,
            self.uploads,
            full.prepared[0][0],
            made[1],
            full.width,
            full.height,
            packed=packed,
        )
        return made

    def close(self) -> None:
        """Release every GL object of the document (the relighter is unusable after)."""
        self._release_frame()
        self.frame.release(*self._setup)
        self._setup = []

    def __enter__(self) -> Relighter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def relight(
        self, lights: Sequence[Light] | None = None, *, full_passes: bool = False
    ) -> dict[str, float]:
        """Draw one frame under ``lights`` (the document's by default) and keep it for
        :meth:`read` (and, with ``full_passes``, :meth:`passes`); the passes' wall times (s).

        At a reduced quality, layers painted straight onto the composite read the small
        heights, visibility and AO themselves (lib/upsample.glsl); ``full_passes`` upsamples
        them into canvas-sized atlases first, as the other documents need anyway."""
        lamps = list(self.document.lights if lights is None else lights)
        check_limits(self.document, lamps, self.frame.max_texture)
        self._release_frame()
        self._lights = lamps
        clock = Clock(self.frame)
        ray_lights = lamps or [OVERHEAD]
        # the lights past the first on the extra canvas (paint reads the merged atlases)
        split = self.extra is not None and len(lamps) > 1 and not full_passes
        first = lamps[:1] if split else lamps
        geometry = self._geometry(self.small, scale_lights(first, self.k), clock)
        small = extra = None
        if split:
            assert self.extra is not None
            more = self._geometry(
                self.extra, scale_lights(lamps[1:], self.k_extra), clock, extra=True
            )
            extra = {name: target[0][0] for name, target in more.items()}
        if self.small is not self.full:
            if full_passes or not self.merged_paint:
                geometry = upsample(
                    self.frame, self.full, self.small, self.k, geometry, len(ray_lights), self._last
                )
                clock.lap("upsample")
            else:
                small = {name: target[0][0] for name, target in geometry.items()}
        self._full_passes = small is None
        self._atlases = {"prepared": self.full.prepared, **geometry}
        # at a reduced level the full one replaces AO and shadows at rest: nothing to add
        full = self.small is self.full
        schedule = Schedule.of(self.small.document, lamps) if full else Schedule(1, 1)
        self._rest = Rest(schedule, geometry["vis"], geometry["ao"])
        self._shade(lamps, small, extra)
        clock.lap("shading+composite")
        return clock.laps

    def converge(self) -> bool:
        """One more frame at rest under the last frame's lights (converge.py): AO and soft
        shadows at their next phase, into their running means, and the frame shaded again
        with them (:meth:`read` then has it); False, drawing nothing, once the image is the
        dense one, or at a reduced level (the viewer shows the full one at rest). The frame
        is shaded again only where the frames so far make whole grids of phases
        (:attr:`rest_complete`); the others only add to the means."""
        if self._rest is None:
            raise RuntimeError("converge: no frame has been drawn yet (call relight first)")
        if not self._rest.advance(self.frame, self._rest_sample):
            return False
        if self._rest.complete:
            self._atlases.update(self._rest.means)
            self._shade(self._lights, None)
        return True

    @property
    def rest_complete(self) -> bool:
        """Whether the last :meth:`converge` shaded a new image."""
        return self._rest is not None and self._rest.complete

    @property
    def rest_frames(self) -> int:
        """Frames to the dense image at rest (1: the last frame is), see :meth:`converge`."""
        return 1 if self._rest is None else self._rest.schedule.frames

    def _rest_sample(self, name: str, phase: float) -> Target:
        """The visibility or AO of the last frame's lights at ``phase`` (converge.py)."""
        heights = self._atlases["heights"][0][0]
        return self.full.rest_sample(
            self.frame, name, phase, self._lights, heights, method=self.method, quality=self.quality
        )

    def _release_frame(self) -> None:
        if self._rest is not None:
            self._rest.release(self.frame)
            self._rest = None
        self.frame.release(*self._last, *self._shaded)
        self._last = []
        self._shaded = []

    def _geometry(
        self, canvas: Resolution, lamps: list[Light], clock: Clock, *, extra: bool = False
    ) -> dict[str, Target]:
        """:meth:`Resolution.geometry_passes` of ``canvas`` under ``lamps`` (``extra``: the
        canvas of the lights past the first), its targets kept for the frame."""
        return canvas.geometry_passes(
            self.frame,
            self.uploads,
            lamps,
            clock.lap,
            self._last,
            method=self.method,
            quality=self.quality,
            reduced=canvas is not self.full,
            extra=extra,
        )

    def _merged(
        self,
        lamps: list[Light],
        small: Mapping[str, moderngl.Texture],
        extra: Mapping[str, moderngl.Texture] | None,
    ) -> tuple[dict[str, moderngl.Texture], dict[str, Any]]:
        """The merged atlases of a frame whose paint reads them, and their uniforms
        (reduced.py: ``extra``, the extra lights' passes where they are apart)."""
        apart: Reduced | None = None
        if extra is not None:
            assert self.extra is not None
            apart = (self.extra, self.k_extra, extra)
        first = (self.small, self.k, small)
        return merged(self.frame, max(1, len(lamps)), first, apart, self._last)

    def _shading_inputs(
        self,
        lamps: list[Light],
        atlases: Mapping[str, moderngl.Texture],
        small: Mapping[str, moderngl.Texture] | None,
        extra: Mapping[str, moderngl.Texture] | None,
    ) -> tuple[dict[str, moderngl.Texture], dict[str, Any]]:
        """Paint's samplers (the frame's atlases, the surface, and where paint reads the
        reduced passes itself, the merged atlases and the packed surface) and the reduced
        levels' uniforms."""
        dark, light, normal, specular = self.surface[0]
        reduced: dict[str, Any] = {
            "u_small_size": (self.small.width, self.small.height),
            "u_k": self.k,
        }
        samplers: dict[str, moderngl.Texture] = {}
        if small is not None:
            samplers, extra_uniforms = self._merged(lamps, small, extra)
            reduced.update(extra_uniforms)
            if self.packed:
                samplers["u_surface_packed"] = self.packed[0][0]
        samplers.update(
            {
                "u_prepared": atlases["prepared"],
                "u_heights": atlases["heights"],
                "u_vis": atlases["vis"],
                "u_ao": atlases["ao"],
                "u_surface_dark": dark,
                "u_surface_light": light,
                "u_surface_normal": normal,
                "u_surface_specular": specular,
            }
        )
        return samplers, reduced

    def _shade(
        self,
        lamps: list[Light],
        small: dict[str, moderngl.Texture] | None,
        extra: dict[str, moderngl.Texture] | None = None,
    ) -> None:
        frame, full = self.frame, self.full
        width, height = full.width, full.height
        atlases = {name: target[0][0] for name, target in self._atlases.items()}
        merged = small is not None
        shading, reduced = self._shading_inputs(lamps, atlases, small, extra)
        # the over path's bottom layer, and present, write every pixel
        frame.release(*self._shaded)
        self._shaded = []
        out = frame.target(width, height, cleared=False)
        self._shaded.extend([*out[0], out[1]])
        self._atlases["presented"] = out
        rect = (0, 0, width, height)
        if self.over and not full.layers:
            frame.draw("present", out[1], rect, {}, {"u_source": self.background})
            return
        painter = Painter(
            frame,
            self.document,
            full.layers,
            lamps,
            shading,
            self.env,
            width,
            height,
            background=self.background,
            extra=reduced,
            merged=merged,
            plain_background=self.plain_background,
        )
        if self.over:
            # each layer painted over the background in the rows the present pass would
            # give (no composite target, no present of it)
            paint_pass(painter, out[1], over=True)
            return
        # in list order the layers that let nothing through are painted onto the
        # compositing buffer by compose_pass, not here. Compositing reads a layer's paint
        # only where the layer covers, which its paint writes whole, so the atlas is cleared
        # (about a baseline pass a column and output) only in frames whose passes may be
        # read back
        paint = frame.target(full.columns * width, height, 3, cleared=self._full_passes)
        self._shaded.extend([*paint[0], paint[1]])
        self._atlases["paint"] = paint
        paint_pass(painter, paint[1])
        composed = {
            "u_prepared": atlases["prepared"],
            "u_heights": atlases["heights"],
            "u_paint_color": paint[0][0],
            "u_paint_reflect": paint[0][1],
            "u_paint_refract": paint[0][2],
        }
        final, made = compose_pass(
            frame, self.document, full.layers, self.background, composed, width, height, painter
        )
        self._shaded.extend(made)
        frame.draw("present", out[1], rect, {}, {"u_source": final})

    def reshade(self, donor: Relighter, names: Sequence[str]) -> None:
        """Shade the last frame again with its canvas-size ``names`` atlases (of
        ``heights``, ``vis``, ``ao``) taken from ``donor``'s last frame: the image this
        frame would be with those passes computed as ``donor`` computes them (another
        level, the same document and lights, on the same frame). Both frames must have been
        drawn with ``full_passes=True``. For finding which pass an error comes from
        (bench/quality.py ``--passes``)."""
        unknown = sorted(set(names) - {"heights", "vis", "ao"})
        if unknown:
            raise ValueError(f"names: expected heights, vis or ao, got {unknown}")
        if not (self._full_passes and donor._full_passes) or "presented" not in donor._atlases:
            raise RuntimeError("reshade: both frames must be drawn with full_passes=True")
        if donor.frame is not self.frame or donor.document != self.document:
            raise ValueError("reshade: the donor must hold the same document on the same frame")
        if donor._lights != self._lights:
            raise ValueError("reshade: the donor's last frame is under other lights")
        own = {name: self._atlases[name] for name in names}
        self._atlases.update({name: donor._atlases[name] for name in names})
        try:
            self._shade(self._lights, None)
        finally:
            self._atlases.update(own)

    def read(self) -> np.ndarray:
        """The last frame: straight RGBA floats, row 0 = top."""
        if "presented" not in self._atlases:
            raise RuntimeError("read: no frame has been drawn yet (call relight first)")
        presented = self.frame.read_presented(self._atlases["presented"][1])
        return unpremultiply(presented.astype(np.float64))

    def passes(self) -> FramePasses:
        """The last frame's intermediate passes, read back."""
        if "presented" not in self._atlases:
            raise RuntimeError("passes: no frame has been drawn yet (call relight first)")
        if not self._full_passes:
            raise RuntimeError(
                "passes: this frame's heights, visibility and AO are at the reduced size "
                "(call relight with full_passes=True)"
            )
        rows = len(self._lights or [OVERHEAD])
        return read_passes(self.frame, self._atlases, self.full, rows)

    def frame_result(
        self, lights: Sequence[Light] | None = None, *, passes: bool = False, rest: int = 0
    ) -> FrameResult:
        """One frame drawn and read back (with its passes if asked), after ``rest`` frames
        at rest (:meth:`converge`; ``rest_frames - 1`` makes the dense image)."""
        timings = self.relight(lights, full_passes=passes)
        for _ in range(rest):
            if not self.converge():
                break
        rgba = self.read()
        return FrameResult(rgba=rgba, passes=self.passes() if passes else None, timings_s=timings)


def render(
    frame: Frame,
    document: Document,
    images: Mapping[str, np.ndarray],
    lights: Sequence[Light] | None = None,
    *,
    passes: bool = False,
    heights: str = "scan",
    quality: Quality = FULL,
    rest: int = 0,
) -> FrameResult:
    """Render ``document`` on ``frame``; with ``passes`` also read every intermediate pass back.

    ``heights``: ``scan`` (scans along rays, the default: within 1e-3 of the walk and
    held to the renderer tests' bounds) or ``walk`` (the reference's per-pixel march).
    ``quality``: the resolution of the light-dependent passes (``quality.py``). ``rest``:
    frames at rest after the first (:meth:`Relighter.converge`).
    One set-up and one frame of a :class:`Relighter`.
    """
    with Relighter(frame, document, images, heights=heights, quality=quality) as relighter:
        return relighter.frame_result(lights, passes=passes, rest=rest)
