"""The GL device of the GLSL pipeline: a moderngl context's programs, pooled render
targets, draws, blending, uploads and reads (DESIGN.md §8). ``web/render/frame.js`` is its
WebGL2 twin; ``record.py`` records the same calls as a plan.

It knows nothing of documents: the passes (``passes.py``, ``scan_passes.py``,
``shadow_passes.py``, ``shade_passes.py``) draw through it and ``relight.py`` orchestrates
them, so imports point one way (relight → passes → frame; tests/test_architecture.py).
The passes mirror the numpy reference pass by pass, each into a float32 atlas whose
texel rows are scene rows (row 0 = top, no flips anywhere until the present pass):

* ``prepare``  (L·W × H): field, coverage alpha, base depth of each layer;
* ``heights``  (L·W × NL·H): ``(F0, F1, alpha, domain)`` of layer ``l`` for light ``i``;
* ``visibility`` (L·W × H): visibility of lights 0–3 in the channels;
* ``ao``       (L·W × H);
* ``paint``    (3 × L·W × H): ``(FI, opacity)``, ``(EI(R), f)``, ``(T(p), LOD, coverage)``;
* ``compose``  (W × H): L back-to-front steps over the background (in list order each over
  its layer's covered rectangle: an opaque layer painted straight onto the buffer, a
  transmitting one composited over a copy of it).

This module runs on the renderer's worker thread only (it owns no thread itself).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

import moderngl
import numpy as np

from server.render.context import compile_program
from server.render.readback import read_rgba, read_texels
from server.render.shaders import registry
from server.render.uniforms import set_uniforms

#: render targets kept for reuse: at 512², full level, the demo's frames reuse 915 MB of
#: them and those of the relight scene under four lights 1.4 GB (docs/conventions.md)
POOL_BYTES = 1536 * 2**20
#: the reduced levels' AO loop bounds, (directions, samples): the ao_gradient*_dNsM variants
#: (ao.frag AO_DIRECTION_LOOP, AO_SAMPLE_LOOP; passes.ao_loops_suffix picks one)
AO_LOOPS = ((4, 4), (8, 4), (8, 8))
PROGRAMS = (
    "copy",
    "accumulate",
    "present",
    "place",
    "downsample",
    "prepare",
    "heights",
    "visibility",
    "visibility_layers1",
    "visibility_layers2",
    "visibility_layers4",
    "visibility_filtered",
    "visibility_filtered_layers1",
    "visibility_filtered_layers2",
    "visibility_filtered_layers4",
    "ao",
    "paint",
    "compose",
    "scan_warp",
    "scan_step",
    "scan_join",
    "scan_blocks",
    "scan_carry",
    "scan_corners",
    "heights_lookup",
    "heights_lookup_depth",
    "band_warp",
    "band_step",
    "band_first",
    "band_join",
    "band_query",
    "band_merge",
    "upsample",
    "compose_opaque",
    "surface",
    "paint_one_light",
    "paint_merged",
    "paint_merged_one_light",
    "paint_over",
    "paint_over_merged",
    "paint_over_packed",
    "paint_over_packed_plain",
    "paint_over_packed_matte",
    "paint_over_packed_plain_matte",
    "paint_over_merged_lights",
    "paint_over_packed_lights",
    "paint_over_packed_plain_lights",
    "paint_over_packed_matte_lights",
    "paint_over_packed_plain_matte_lights",
    "paint_two_lights",
    "paint_merged_two_lights",
    "paint_over_merged_two_lights",
    "paint_over_packed_two_lights",
    "paint_over_packed_plain_two_lights",
    "paint_over_packed_matte_two_lights",
    "paint_over_packed_plain_matte_two_lights",
    "surface_packed",
    "merge",
    "ao_envelope",
    "ao_multiscale",
    "premultiply",
    "ceilings",
    "ceilings_top",
    "ao_filtered",
    "ao_one",
    "ao_two",
    "ao_filtered_one",
    "ao_filtered_two",
    "ao_gradient",
    "ao_gradient_one",
    "ao_gradient_two",
    *(
        f"ao_gradient{casters}_d{directions}s{samples}"
        for casters in ("", "_one", "_two")
        for directions, samples in AO_LOOPS
    ),
)


def mip_layout(
    sizes: Sequence[tuple[int, int]],
) -> tuple[tuple[int, int], list[tuple[int, int]]]:
    """The lib/mips.glsl layout of levels of ``(width, height)``: the atlas size and each
    level's corner (level 0 at the origin, the others stacked in a column to its right)."""
    width, height = sizes[0]
    corners = [(0, 0)]
    y = 0
    for _, level_height in sizes[1:]:
        corners.append((width, y))
        y += level_height
    extra = sizes[1][0] if len(sizes) > 1 else 0
    # halving rounds up, so the column can be taller than level 0 (5 → 3 + 2 + 1)
    return (width + extra, max(height, y)), corners


class Frame:
    """Programs and an empty vertex array on one context, and its pooled render targets."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.programs = {name: compile_program(ctx, name) for name in PROGRAMS}
        self.vaos = {name: ctx.vertex_array(program, []) for name, program in self.programs.items()}
        self.vertices = {name: registry().program(name).vertices for name in self.programs}
        self.max_texture = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        # bound while others are released: releasing the bound framebuffer makes moderngl
        # rebind a dead one on its next call (GL_INVALID_OPERATION)
        self._idle = ctx.simple_framebuffer((1, 1))
        # render targets handed back by release(), kept for the next frame: allocating a
        # float32 target costs llvmpipe far more than drawing into it (fresh pages)
        # oldest handed back first; a grid (round_to > 1) may take a larger free grid target
        self._pool: list[_Target] = []
        self._owners: dict[int, _Target] = {}  # id of each part of every target made
        self._pooled_bytes = 0

    def release(self, *objects: Any) -> None:
        """Hand back targets made by :meth:`target` (a target is kept for reuse once its
        framebuffer and all its textures are handed back; handing a part back twice is
        harmless) and release every other GL object (the idle framebuffer is bound first)."""
        self._idle.use()
        for obj in objects:
            owner = self._owners.get(id(obj))
            if owner is None:
                obj.release()
                continue
            if owner.outstanding:
                owner.outstanding.discard(id(obj))
                if not owner.outstanding:
                    self._keep(owner)

    def _keep(self, kept: _Target) -> None:
        self._pool.append(kept)
        self._pooled_bytes += kept.nbytes
        while self._pooled_bytes > POOL_BYTES:
            dropped = self._pool.pop(0)
            self._pooled_bytes -= dropped.nbytes
            for part in dropped.parts:
                del self._owners[id(part)]
                part.release()

    def _pooled(self, key: tuple[int, int, int, bool], grid: bool) -> _Target | None:
        """The free target of ``key`` handed back last, or for a ``grid`` the smallest free
        grid target at least as wide and as high, with the same attachments and filter."""
        exact = [i for i, free in enumerate(self._pool) if free.key == key]
        if exact:
            return self._pool.pop(exact[-1])
        if not grid:
            return None
        width, height, *kind = key
        fits = [
            i
            for i, free in enumerate(self._pool)
            if free.grid
            and list(free.key[2:]) == kind
            and free.key[0] >= width
            and free.key[1] >= height
        ]
        if not fits:
            return None
        return self._pool.pop(min(fits, key=lambda i: self._pool[i].nbytes))

    def target(
        self,
        width: int,
        height: int,
        attachments: int = 1,
        *,
        round_to: int = 1,
        linear: bool = False,
        cleared: bool = True,
    ) -> tuple[list[moderngl.Texture], moderngl.Framebuffer]:
        """Float32 RGBA textures (nearest, or with ``linear`` bilinear filtering) and a
        framebuffer drawing into them, cleared to 0 (not with ``cleared=False``, for targets
        a pass overwrites wherever they are read: a clear of 1024² costs llvmpipe about one
        baseline pass). Hand both back with :meth:`release`: targets are reused across
        frames. ``round_to``: the size is rounded up to a multiple of it (for grids whose
        size moves with the light, drawn into a rectangle of the target: one pooled target
        serves them all), and a larger free grid target may serve it: the smallest that
        fits (each layer and light has its own grid size, and a frame that allocated each
        anew cost llvmpipe more than it drew; docs/conventions.md)."""
        width, height = rounded_up(width, round_to), rounded_up(height, round_to)
        key = (width, height, attachments, linear)
        made = self._pooled(key, round_to > 1)
        if made is not None:
            self._pooled_bytes -= made.nbytes
            if cleared:
                # a larger grid target: only the rectangle asked for is read, and cleared
                rect = None if made.key[:2] == (width, height) else (0, 0, width, height)
                made.fbo.clear(0.0, 0.0, 0.0, 0.0, viewport=rect)
        else:
            textures = [
                self.ctx.texture((width, height), 4, dtype="f4") for _ in range(attachments)
            ]
            mode = moderngl.LINEAR if linear else moderngl.NEAREST
            for texture in textures:
                texture.filter = (mode, mode)
            fbo = self.ctx.framebuffer(color_attachments=textures)
            made = _Target(key, textures, fbo, grid=round_to > 1)
            for part in made.parts:
                self._owners[id(part)] = made
        made.outstanding = {id(part) for part in made.parts}
        return list(made.textures), made.fbo

    def clear(
        self,
        fbo: moderngl.Framebuffer,
        rgba: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        rect: tuple[int, int, int, int] | None = None,
    ) -> None:
        """Clear ``rect`` of ``fbo`` (all of it by default) to ``rgba``."""
        fbo.clear(*rgba, viewport=rect)

    @contextmanager
    def blend_max(self) -> Iterator[None]:
        """Draws inside combine with what is there by MAX (per channel)."""
        self.ctx.enable(moderngl.BLEND)
        # moderngl's stub types blend_equation as a pair; one value sets both
        self.ctx.blend_equation = moderngl.MAX  # type: ignore[assignment]
        try:
            yield
        finally:
            self.ctx.blend_equation = moderngl.FUNC_ADD  # type: ignore[assignment]
            self.ctx.disable(moderngl.BLEND)

    @contextmanager
    def blend_over(self) -> Iterator[None]:
        """Draws inside go over what is there, premultiplied: dst = src + (1 − src.a)·dst."""
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        try:
            yield
        finally:
            self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            self.ctx.disable(moderngl.BLEND)

    @contextmanager
    def color_mask(
        self, fbo: moderngl.Framebuffer, mask: tuple[bool, bool, bool, bool]
    ) -> Iterator[None]:
        """Draws into ``fbo`` inside write only the channels of ``mask``."""
        fbo.color_mask = mask
        try:
            yield
        finally:
            fbo.color_mask = (True, True, True, True)

    def finish(self) -> None:
        """Wait for every queued draw."""
        self.ctx.finish()

    def mark(self, name: str) -> None:
        """Start a segment called ``name``: a no-op here; a recording (server/render/record.py)
        starts a named segment of its plan."""

    def read_presented(self, fbo: moderngl.Framebuffer) -> np.ndarray:
        """A framebuffer written by ``present``, as an image (row 0 = top; readback.py)."""
        return read_rgba(fbo)

    def read_target(self, fbo: moderngl.Framebuffer, attachment: int = 0) -> np.ndarray:
        """A render target as stored (texel row i = scene row i; readback.read_texels)."""
        return read_texels(fbo, attachment)

    def upload(self, array: np.ndarray) -> moderngl.Texture:
        """A float32 RGBA texture of ``array`` (rows, cols, 4): texel row i = array row i."""
        rows, cols = array.shape[:2]
        # the array itself (its buffer), not a bytes copy of it
        data = np.ascontiguousarray(array, dtype=np.float32)
        texture = self.ctx.texture((cols, rows), 4, data=data, dtype="f4")
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return texture

    def draw(
        self,
        name: str,
        fbo: moderngl.Framebuffer,
        rect: tuple[int, int, int, int],
        uniforms: Mapping[str, Any],
        textures: Mapping[str, moderngl.Texture],
    ) -> None:
        """Program ``name`` into ``rect`` of ``fbo``: one full-screen triangle, or (rows.vert)
        the drawn part of a ray grid, as ``uniforms`` say (lib/rows.glsl). Nothing where
        ``rect`` is empty (moderngl would take a viewport of no width or height for the
        whole framebuffer, as WebGL does not)."""
        if rect[2] <= 0 or rect[3] <= 0:
            return
        program = self.programs[name]
        for unit, (sampler, texture) in enumerate(textures.items()):
            texture.use(location=unit)
            set_uniforms(program, {sampler: unit})
        set_uniforms(program, uniforms)
        fbo.viewport = rect
        fbo.use()
        self.vaos[name].render(moderngl.TRIANGLES, vertices=self.vertices[name])

    def mip_atlas(
        self, source: moderngl.Texture, max_levels: int | None = None
    ) -> tuple[moderngl.Texture, int]:
        """A mip atlas of ``source`` (lib/mips.glsl layout) and its level count (at most
        ``max_levels``: the levels past it are not made). Its targets are not cleared: each
        level is drawn whole, and the atlas is read only within its levels (gridTexel
        clamps), never in the gaps of its layout."""
        width, height = source.size
        levels = [source]
        made = []
        while max(levels[-1].size) > 1 and (max_levels is None or len(levels) < max_levels):
            w, h = levels[-1].size
            size = max((w + 1) // 2, 1), max((h + 1) // 2, 1)
            textures, fbo = self.target(*size, cleared=False)
            self.draw("downsample", fbo, (0, 0, *textures[0].size), {}, {"u_source": levels[-1]})
            self.release(fbo)
            levels.append(textures[0])
            made.append(textures[0])
        (atlas_w, atlas_h), corners = mip_layout([level.size for level in levels])
        textures, fbo = self.target(atlas_w, atlas_h, cleared=False)
        for (x, y), level in zip(corners, levels, strict=True):
            self.draw("place", fbo, (x, y, *level.size), {"u_offset": (x, y)}, {"u_source": level})
        self.release(fbo, *made)
        return textures[0], len(levels)

    def mip_atlas_of(self, pyramid: list[np.ndarray]) -> tuple[moderngl.Texture, int]:
        """Pack a numpy mip chain (RGB, from scene.sampling.mip_pyramid) into a mip atlas."""
        (atlas_w, atlas_h), corners = mip_layout([(lv.shape[1], lv.shape[0]) for lv in pyramid])
        atlas = np.zeros((atlas_h, atlas_w, 4), dtype=np.float32)
        for (x, y), level in zip(corners, pyramid, strict=True):
            rows, cols = level.shape[:2]
            atlas[y : y + rows, x : x + cols, :3] = level
            atlas[y : y + rows, x : x + cols, 3] = 1.0
        return self.upload(atlas), len(pyramid)

    def baseline_s(self, width: int, height: int, chain: int = 16, runs: int = 3) -> float:
        """The baseline pass B of DESIGN.md §9 at ``width × height``: one full-canvas texel
        copy, timed as a dependent ping-pong chain of ``chain`` copies ending in a finish
        (llvmpipe batches repeated draws into one target), best of ``runs``, per copy (s)."""
        pair = [self.target(width, height) for _ in range(2)]
        try:
            self.copy_chain(pair, chain)  # warm up
            times = []
            for _ in range(runs):
                start = time.perf_counter()
                self.copy_chain(pair, chain)
                times.append(time.perf_counter() - start)
            return min(times) / chain
        finally:
            self.release(*(part for textures, fbo in pair for part in (*textures, fbo)))

    def copy_chain(
        self, pair: Sequence[tuple[list[moderngl.Texture], moderngl.Framebuffer]], chain: int
    ) -> None:
        """The baseline's work: ``chain`` texel copies ping-ponging between the two targets
        of ``pair`` (each copy reads what the one before wrote), then a finish."""
        width, height = pair[0][1].size
        for k in range(chain):
            source, target = pair[k % 2][0][0], pair[1 - k % 2][1]
            self.draw("copy", target, (0, 0, width, height), {}, {"u_source": source})
        self.finish()


def rounded_up(size: int, step: int) -> int:
    """``size`` rounded up to a multiple of ``step`` (Frame.target's ``round_to``)."""
    return -(-size // step) * step


class _Target:
    """A render target of :meth:`Frame.target` and which of its parts are still lent."""

    def __init__(
        self,
        key: tuple[int, int, int, bool],
        textures: list[moderngl.Texture],
        fbo: moderngl.Framebuffer,
        *,
        grid: bool = False,
    ) -> None:
        self.key = key  # width, height, attachments, linear
        self.grid = grid  # made for a grid drawn into a rectangle of it (round_to > 1)
        self.textures = textures
        self.fbo = fbo
        self.parts: list[Any] = [*textures, fbo]
        self.outstanding: set[int] = set()

    @property
    def nbytes(self) -> int:
        width, height, attachments, _ = self.key
        return 16 * width * height * attachments
