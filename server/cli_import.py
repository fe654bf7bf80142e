"""``mock3d import FILE --out DOC.mock3d``: a layered PSD or OpenRaster file as a bundle.

One layer per visible pixel layer, back to front, at its offset, each inflated (the same
as ``POST /api/v1/documents/import``); the format is sniffed from the bytes.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from pathlib import Path

from server.scene.artwork import layered_document
from server.scene.model import Canvas
from server.storage.bundle import write_bundle
from server.storage.layered import read_layered, sniff_layered


class LayeredImportError(ValueError):
    """A user error of ``mock3d import`` (``mock3d`` prints it as one line)."""


def import_layered(source: Path, out: Path) -> str:
    """Write ``source`` (PSD or OpenRaster) as the bundle ``out``; return what was written."""
    try:
        data = source.read_bytes()
    except OSError as error:
        raise LayeredImportError(f"cannot read {source}: {error.strerror or error}") from error
    if sniff_layered(data) is None:
        raise LayeredImportError(f"{source}: not a PSD or OpenRaster file (its bytes say so)")
    try:
        layered = read_layered(data)
        canvas = Canvas(width=layered.width, height=layered.height)
        document_id = re.sub(r"[^A-Za-z0-9_-]", "-", source.stem)[:64] or "document"
        document, images = layered_document(document_id, canvas, layered.layers, title=source.stem)
    except ValueError as error:
        raise LayeredImportError(f"{source}: {error}") from error
    try:
        write_bundle(out, document, images)
    except OSError as error:
        raise LayeredImportError(f"cannot write {out}: {error.strerror or error}") from error
    count = len(document.layers)
    return f"wrote {out} ({count} layer{'s' if count != 1 else ''}, {canvas.width}×{canvas.height})"


def run_import(args: argparse.Namespace) -> None:
    """``mock3d import``."""
    print(import_layered(args.file, args.out))


def add_import(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    command: Callable[..., argparse.ArgumentParser],
) -> None:
    """Add the ``import`` subcommand."""
    parser = command(
        commands,
        "import",
        "make a .mock3d document of a layered PSD or OpenRaster file, one inflated layer "
        "per visible pixel layer",
    )
    parser.add_argument("file", type=Path, metavar="FILE", help="a .psd or .ora file")
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DOC.mock3d", help="bundle to write"
    )
    parser.set_defaults(handler=run_import)
