"""A `Frame` that records its GL work as a plan, for another runtime to replay.

`RecordingFrame` runs the same Python as a `Frame` (``relight.render``, the passes, the bench's
copy chains), but each GL side effect becomes an op in a list instead of a call on a
context; `RecordingFrame.write_plan` writes the ops as a plan that ``bench/browser/replay.js``
replays under WebGL2: the same programs (assembled for ``webgl2``), the same passes, in the
same order, with the same uniforms.

Plan format (``plan.json``, version 1; ids are plan-wide integers, strings as JSON keys)::

    {"format": "mock3d-plan", "version": 1, "max_texture": N, "pool_bytes": N,
     "programs": {name: {"vertex": text, "fragment": text,
                         "files": {"vertex": [file, ...], "fragment": [file, ...]},
                         "uniforms": {u_x: {"type": glsl type, "array": N or null}}}},
     "textures": {id: {"size": [w, h], "origin": "target" | "upload"}},
     "framebuffers": {id: {"size": [w, h], "textures": [id, ...]}},
     "segments": [{"name": name, "ops": [op, ...]}, ...]}

Ops: ``target`` (fbo, textures, size, ``linear: true`` for bilinear filtering, ``cleared:
false`` where it need not be cleared, ``grid: true`` for a grid drawn into a rectangle of
it, which may take a larger pooled grid target: a float32 RGBA target, cleared; pooled by
size, attachment count and filter like `Frame.target`),
``upload`` (texture, size, data: a file beside the JSON of raw little-endian float32 RGBA,
texel row i = array row i), ``draw`` (program, fbo, rect, uniforms by name, samplers:
``[[name, texture], ...]`` bound to units 0, 1, …), ``clear`` (fbo, rgba, rect or null),
``blend`` (mode ``max``, ``over`` or ``none``), ``color_mask`` (fbo, mask), ``finish``,
``release`` (objects), ``read`` (read, kind ``presented`` | ``target``, fbo and
attachment, size, keep). Segments are started by `RecordingFrame.mark`; ops before the first
mark form a segment called ``main``.

A plan cannot carry data that only its replay computes, so a frame reads nothing back before
its end: what a pass needs from an earlier one stays on the GPU (the visibility march's tile
ceilings: passes.ceiling_tiles), and neither frame has a way to read a texture back.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from server.render.frame import POOL_BYTES, PROGRAMS, Frame, rounded_up
from server.render.shaders import program_source, registry

__all__ = [
    "DEFAULT_MAX_TEXTURE",
    "PLAN_VERSION",
    "Handle",
    "ReadSpec",
    "RecordingError",
    "RecordingFrame",
]

PLAN_VERSION = 1
DEFAULT_MAX_TEXTURE = 8192  # SwiftShader's MAX_TEXTURE_SIZE (WebGL2 guarantees 2048)
ALL = (True, True, True, True)


class RecordingError(RuntimeError):
    """The recorded work cannot become a plan (a mid-frame read without a live frame, a
    handle used after release, a value JSON cannot carry); the message says which."""


class Handle:
    """Stands in for a texture or framebuffer in a recording: its plan id and what the
    passes read of moderngl's objects (``size``; a framebuffer's ``color_attachments``)."""

    def __init__(
        self, ident: int, kind: str, size: tuple[int, int], attachments: tuple[Handle, ...] = ()
    ) -> None:
        self.id = ident
        self.kind = kind  # "texture" or "framebuffer"
        self.size = size
        self.color_attachments = attachments
        self.alive = True

    def __repr__(self) -> str:
        return f"<{self.kind} #{self.id} {self.size[0]}×{self.size[1]}>"


@dataclass(frozen=True)
class ReadSpec:
    """One read op; ``keep``: the replay returns its pixels (a mid-frame read's are known)."""

    id: int
    segment: int
    kind: str
    size: tuple[int, int]
    keep: bool


def _plain(value: Any, where: str) -> Any:
    """A uniform value as JSON: bools, ints, finite floats and (nested) lists of them."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise RecordingError(f"{where}: {value} is not finite; a plan carries finite floats")
        return float(value)
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v, where) for v in value]
    raise RecordingError(f"{where}: cannot record a value of type {type(value).__name__}")


class RecordingFrame(Frame):
    """A `Frame` without a GL context: every side effect is appended to a plan.

    Parameters
    ----------
    max_texture : int, optional
        The limit that `relight.render` plans for (a GL frame's ``max_texture``, to plan as
        it does); `DEFAULT_MAX_TEXTURE` by default.
    """

    def __init__(self, *, max_texture: int | None = None) -> None:
        # no Frame.__init__: it compiles programs on a context
        self.max_texture = DEFAULT_MAX_TEXTURE if max_texture is None else max_texture
        self.programs: dict[str, Any] = {name: registry().program(name) for name in PROGRAMS}
        self.reads: list[ReadSpec] = []
        self._segments: list[tuple[str, list[dict[str, Any]]]] = []
        self._flat: list[dict[str, Any]] = []  # every op in order
        self._handles: dict[int, Handle] = {}
        self._leases: dict[int, _Lease] = {}  # the target of each target part
        self._arrays: dict[int, np.ndarray] = {}
        self._programs: dict[str, dict[str, Any]] = {}  # each program drawn, as in the plan

    def __getattr__(self, name: str) -> NoReturn:
        # reached only for what __init__ never set: the GL state of Frame (ctx, vaos, …)
        raise AttributeError(
            f"RecordingFrame has no {name!r}: a Frame method used GL directly; "
            "server/render/record.py must record that method"
        )

    @property
    def segments(self) -> list[str]:
        """The name of each segment so far, in order."""
        return [name for name, _ in self._segments]

    def mark(self, name: str) -> None:
        """Start a segment called ``name`` (names may repeat: the replay times each)."""
        self._segments.append((name, []))

    def _segment(self) -> int:
        if not self._segments:
            self.mark("main")
        return len(self._segments) - 1

    def _op(self, op: dict[str, Any]) -> None:
        self._segments[self._segment()][1].append(op)
        self._flat.append(op)

    def _new(self, kind: str, size: tuple[int, int], parts: tuple[Handle, ...] = ()) -> Handle:
        handle = Handle(len(self._handles) + 1, kind, (int(size[0]), int(size[1])), parts)
        self._handles[handle.id] = handle
        return handle

    def _id(self, obj: Any, kind: str) -> int:
        if not isinstance(obj, Handle) or obj.kind != kind:
            raise RecordingError(f"expected a {kind} of this recording, got {obj!r}")
        if not obj.alive:
            raise RecordingError(f"{obj!r} is used after it was released")
        return obj.id

    def target(
        self,
        width: int,
        height: int,
        attachments: int = 1,
        *,
        round_to: int = 1,
        linear: bool = False,
        cleared: bool = True,
    ) -> tuple[list[Any], Any]:
        """Handles of a float32 RGBA target, cleared to 0 (the replay pools them by size);
        ``round_to``, ``linear`` and ``cleared`` as :meth:`Frame.target`."""
        width, height = rounded_up(width, round_to), rounded_up(height, round_to)
        textures = [self._new("texture", (width, height)) for _ in range(attachments)]
        fbo = self._new("framebuffer", (width, height), tuple(textures))
        lease = _Lease([fbo.id, *(t.id for t in textures)])
        for ident in lease.parts:
            self._leases[ident] = lease
        ids = [t.id for t in textures]
        op: dict[str, Any] = {"op": "target", "fbo": fbo.id, "textures": ids}
        op["size"] = [width, height]
        if linear:
            op["linear"] = True
        if not cleared:
            op["cleared"] = False
        if round_to > 1:
            op["grid"] = True
        self._op(op)
        return list(textures), fbo

    def upload(self, array: np.ndarray) -> Any:
        """A handle of a float32 RGBA texture of ``array`` (rows, cols, 4), kept for the plan."""
        rows, cols = array.shape[:2]
        handle = self._new("texture", (cols, rows))
        # a copy, as Frame.upload's is: the caller may change the array afterwards
        self._arrays[handle.id] = np.array(array, dtype="<f4", order="C").reshape(rows, cols, 4)
        self._op({"op": "upload", "texture": handle.id, "size": [cols, rows]})
        return handle

    def draw(
        self,
        name: str,
        fbo: Any,
        rect: tuple[int, int, int, int],
        uniforms: Mapping[str, Any],
        textures: Mapping[str, Any],
    ) -> None:
        """Record one full-screen triangle; uniforms the registry does not list are dropped
        (the compiler cannot keep them: tests/render checks the registry is complete)."""
        table = registry().program(name).uniforms  # ShaderSourceError names an unknown one
        values = {
            key: _plain(value, f"program {name!r} uniform {key}")
            for key, value in uniforms.items()
            if key in table and table[key].type != "sampler2D"
        }
        samplers = [[key, self._id(texture, "texture")] for key, texture in textures.items()]
        if name not in self._programs:
            # assembled at first use, so that the plan has the programs the draws were made for
            self._programs[name] = _program(name)
        self._op(
            {
                "op": "draw",
                "program": name,
                "fbo": self._id(fbo, "framebuffer"),
                "rect": [int(v) for v in rect],
                "uniforms": values,
                "samplers": samplers,
            }
        )

    def clear(
        self,
        fbo: Any,
        rgba: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        rect: tuple[int, int, int, int] | None = None,
    ) -> None:
        """Record a clear of ``rect`` of ``fbo`` (all of it by default)."""
        box = None if rect is None else [int(v) for v in rect]
        ident = self._id(fbo, "framebuffer")
        self._op({"op": "clear", "fbo": ident, "rgba": _plain(rgba, "clear"), "rect": box})

    @contextmanager
    def blend_max(self) -> Iterator[None]:
        """Record MAX blending for the draws inside."""
        self._op({"op": "blend", "mode": "max"})
        try:
            yield
        finally:
            self._op({"op": "blend", "mode": "none"})

    @contextmanager
    def blend_over(self) -> Iterator[None]:
        """Record premultiplied "over" blending (ONE, ONE_MINUS_SRC_ALPHA) for the draws inside."""
        self._op({"op": "blend", "mode": "over"})
        try:
            yield
        finally:
            self._op({"op": "blend", "mode": "none"})

    @contextmanager
    def color_mask(self, fbo: Any, mask: tuple[bool, bool, bool, bool]) -> Iterator[None]:
        """Record a colour mask on ``fbo`` for the draws inside."""
        ident = self._id(fbo, "framebuffer")
        self._op({"op": "color_mask", "fbo": ident, "mask": [bool(m) for m in mask]})
        try:
            yield
        finally:
            self._op({"op": "color_mask", "fbo": ident, "mask": list(ALL)})

    def finish(self) -> None:
        """Record a wait for every queued draw (the replay notes the time there)."""
        self._op({"op": "finish"})

    def release(self, *objects: Any) -> None:
        """Record handing objects back; a target is dead once all its parts are back."""
        ids = []
        for obj in objects:
            if not isinstance(obj, Handle):
                raise RecordingError(f"release: {obj!r} is not an object of this recording")
            ids.append(obj.id)
            lease = self._leases.get(obj.id)
            if lease is None:  # an upload: gone for good
                obj.alive = False
            elif obj.id in lease.outstanding:  # a part handed back twice is harmless
                lease.outstanding.discard(obj.id)
                if not lease.outstanding:  # the whole target is back: the replay lends it again
                    for ident in lease.parts:
                        self._handles[ident].alive = False
        self._op({"op": "release", "objects": ids})

    def _read(self, kind: str, size: tuple[int, int], keep: bool, **where: int) -> np.ndarray:
        spec = ReadSpec(len(self.reads), self._segment(), kind, size, keep)
        self.reads.append(spec)
        self._op({"op": "read", "read": spec.id, "kind": kind, **where, "size": list(size)})
        self._flat[-1]["keep"] = keep
        cols, rows = size
        return np.zeros((rows, cols, 4), dtype=np.float32)

    def read_presented(self, fbo: Any) -> np.ndarray:
        """Record reading a presented framebuffer; zeros stand in for the image."""
        return self._read("presented", fbo.size, True, fbo=self._id(fbo, "framebuffer"))

    def read_target(self, fbo: Any, attachment: int = 0) -> np.ndarray:
        """Record reading attachment ``attachment`` of a target; zeros stand in for it."""
        ident = self._id(fbo, "framebuffer")
        return self._read("target", fbo.size, True, fbo=ident, attachment=attachment)

    def plan(self, data: Mapping[int, str]) -> dict[str, Any]:
        """The plan as a JSON object; ``data`` names the file of each upload's texture id."""
        textures, framebuffers = {}, {}
        for op in self._flat:
            if op["op"] == "target":
                framebuffers[str(op["fbo"])] = {"size": op["size"], "textures": op["textures"]}
                for ident in op["textures"]:
                    textures[str(ident)] = {"size": op["size"], "origin": "target"}
            elif op["op"] == "upload":
                textures[str(op["texture"])] = {"size": op["size"], "origin": "upload"}
        segments = [
            {"name": name, "ops": [_with_data(op, data) for op in ops]}
            for name, ops in self._segments
        ]
        return {
            "format": "mock3d-plan",
            "version": PLAN_VERSION,
            "max_texture": self.max_texture,
            "pool_bytes": POOL_BYTES,
            "programs": dict(sorted(self._programs.items())),
            "textures": textures,
            "framebuffers": framebuffers,
            "segments": segments,
        }

    def write_plan(self, directory: Path) -> Path:
        """Write ``plan.json`` and one ``upload-<hash>.f32`` per distinct upload into
        ``directory`` (made if missing); returns the JSON's path."""
        directory.mkdir(parents=True, exist_ok=True)
        data = {}
        for ident, array in self._arrays.items():
            raw = array.tobytes()
            name = f"upload-{hashlib.sha256(raw).hexdigest()[:20]}.f32"
            if not (directory / name).exists():
                (directory / name).write_bytes(raw)
            data[ident] = name
        path = directory / "plan.json"
        text = json.dumps(self.plan(data), allow_nan=False, separators=(",", ":"))
        path.write_text(text + "\n", encoding="utf-8")
        return path


_STAGES: tuple[Any, ...] = ("vertex", "fragment")


def _program(name: str) -> dict[str, Any]:
    """A program of the plan: both stages assembled for webgl2, and its registry uniforms."""
    sources = {stage: program_source(name, stage, "webgl2") for stage in _STAGES}
    spec = registry().program(name)
    table = spec.uniforms
    return {
        **{stage: sources[stage].text for stage in _STAGES},
        "vertices": spec.vertices,
        "files": {stage: sources[stage].table for stage in _STAGES},
        "uniforms": {u: {"type": s.type, "array": s.array} for u, s in table.items()},
    }


program_entry = _program  # public: GET /api/v1/shaders serves these entries


class _Lease:
    """The parts of one recorded target, and which of them are still lent."""

    def __init__(self, parts: list[int]) -> None:
        self.parts = parts
        self.outstanding = set(parts)


def _with_data(op: dict[str, Any], data: Mapping[int, str]) -> dict[str, Any]:
    return {**op, "data": data[op["texture"]]} if op["op"] == "upload" else op
