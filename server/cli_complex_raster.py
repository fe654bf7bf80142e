"""``mock3d complex rasterize COMPLEX.json --size W,H --out SHAPE.png [--depth-out DEPTH.png]``.

The shape map is written as 16-bit RGBA (``normal_gl``, blue = thickness). The depth PNG is
16-bit grey in the layer's depth-channel convention (docs/conventions.md "Placement"):
``Z = value·D`` pixels with ``D = max(W, H)``, the ``D_layer`` of a layer of this size at
scale 1; so a layer with both channels renders the patch's ``z``. Heights use only
differences of ``Z`` along a ray, so when ``z`` leaves ``[0, D]`` the PNG holds
``z − z_min`` (the offset is printed) and renders the same.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeAlias

import numpy as np

from server.scene.complex import from_json
from server.scene.complex_raster import depth_png, rasterize
from server.storage.codecs import write_png_file

Command = Callable[..., argparse.ArgumentParser]
Verbs: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
MAX_SIDE = 16384


def parse_size(text: str) -> tuple[int, int]:
    """``W,H`` → ``(W, H)``, each an integer in [1, 16384].

    Raises
    ------
    ValueError
        Naming ``--size`` (``mock3d`` prints it as one error line).
    """
    parts = text.split(",")
    try:
        width, height = (int(part) for part in parts)
    except ValueError:
        raise ValueError(f"--size {text!r}: expected W,H (two integers)") from None
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise ValueError(f"--size {text!r}: each side must be in [1, {MAX_SIDE}]")
    return width, height


def _write(path: Path, array: np.ndarray) -> None:
    try:
        write_png_file(path, array)
    except OSError as error:
        raise ValueError(f"cannot write {path}: {error.strerror or error}") from None
    sys.stdout.write(f"wrote {path}\n")


def run_rasterize(args: argparse.Namespace) -> None:
    """Rasterise the complex and write the PNGs."""
    width, height = parse_size(args.size)  # here, so a bad size is one `mock3d: error:` line
    try:
        text = args.complex_in.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or error
        raise ValueError(f"cannot read {args.complex_in}: {reason}") from None
    try:
        complex_ = from_json(text)
    except ValueError as error:
        raise ValueError(f"{args.complex_in}: {error}") from None
    shape, depth = rasterize(complex_, width, height)
    codes = np.rint(shape.astype(np.float64) * 65535.0).astype(np.uint16)
    depth_codes, offset = depth_png(depth, shape[..., 3])  # checked before writing anything
    _write(args.out, codes)
    if args.depth_out is not None:
        _write(args.depth_out, depth_codes)
        sys.stdout.write(f"depth: Z = value·{max(width, height)} px, offset {offset:g} px\n")


def add_rasterize(verbs: Verbs, command: Command) -> None:
    """The ``rasterize`` verb of ``mock3d complex``."""
    p = command(verbs, "rasterize", "a 2-complex as a shape map (and depth) PNG")
    p.add_argument("complex_in", type=Path, metavar="COMPLEX.json", help="a 2-complex")
    p.add_argument("--size", required=True, metavar="W,H", help="canvas size in pixels")
    p.add_argument(
        "--out", type=Path, required=True, metavar="SHAPE.png", help="16-bit RGBA shape map"
    )
    p.add_argument(
        "--depth-out",
        type=Path,
        metavar="DEPTH.png",
        help="16-bit grey depth channel: Z = value·max(W, H) px",
    )
    p.set_defaults(handler=run_rasterize)
