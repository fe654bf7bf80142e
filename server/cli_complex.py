"""``mock3d complex VERB …``: 2-complexes (DESIGN.md §7, issue 14).

The operations of ``server/scene/complex_ops.py``, each a verb writing a complex's JSON::

    mock3d complex grid --x 0 --y 0 --width W --height H --cols C --rows R --out OUT.json
    mock3d complex polygon|toroid|thicken …  --out OUT.json
    mock3d complex split-edge IN.json --edge E [--t 0.5] --out OUT.json
    mock3d complex split-face|insert-quad|remove-quad|extrude|wrinkle|insert-handle|move-points
        IN.json … --out OUT.json

Other verbs (``rasterize``) add themselves to the same group (``add_complex``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeAlias

from server.scene import complex_ops as ops
from server.scene.complex import Complex, from_json, to_json

Command = Callable[..., argparse.ArgumentParser]
Verbs: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _numbers(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected numbers separated by commas"
        ) from None


def _indices(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected integers separated by commas"
        ) from None


def _move(text: str) -> tuple[int, list[float | None]]:
    index, _, xyz = text.partition(":")
    try:
        values = [None if part in ("", "_") else float(part) for part in xyz.split(",")]
        return int(index), values
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected I:X,Y,Z (_ keeps one)") from None


def _read(path: Path) -> Any:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(
            f"cannot read {path}: {getattr(error, 'strerror', None) or error}"
        ) from None


def _graph(path: Path) -> tuple[list[list[float]], list[list[int]]]:
    try:
        data = json.loads(_read(path))
        return list(data["points"]), list(data["edges"])
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(
            f'{path}: expected {{"points": [[x, y], …], "edges": [[i, j], …]}} ({error})'
        ) from None


def run_complex(args: argparse.Namespace) -> None:
    """Apply the verb's operation and write the result."""
    result: Complex = args.operation(args)
    try:
        args.out.write_text(to_json(result), encoding="utf-8")
    except OSError as error:
        raise ValueError(f"cannot write {args.out}: {error.strerror or error}") from None
    chi = ops.euler_characteristic(result)
    sys.stdout.write(f"wrote {args.out} ({len(result.faces)} faces, χ = {chi})\n")


def _verb(
    verbs: Verbs, command: Command, name: str, summary: str, takes_in: bool
) -> argparse.ArgumentParser:
    parser = command(verbs, name, summary)
    if takes_in:
        parser.add_argument("complex_in", type=Path, metavar="IN.json", help="a 2-complex")
    parser.add_argument("--out", type=Path, required=True, metavar="OUT.json", help="result")
    parser.set_defaults(handler=run_complex)
    return parser


def _source(args: argparse.Namespace) -> Complex:
    return from_json(_read(args.complex_in))


def _add_creation(verbs: Verbs, command: Command) -> None:
    p = _verb(verbs, command, "grid", "a grid of quads over a rectangle", False)
    for name in ("x", "y", "width", "height"):
        p.add_argument(f"--{name}", type=float, required=True, help="pixels")
    p.add_argument("--cols", type=int, required=True)
    p.add_argument("--rows", type=int, required=True)
    p.set_defaults(operation=lambda a: ops.grid(a.x, a.y, a.width, a.height, a.cols, a.rows))
    p = _verb(verbs, command, "polygon", "a regular polygon of triangles round a centre", False)
    for name in ("cx", "cy", "radius"):
        p.add_argument(f"--{name}", type=float, required=True, help="pixels")
    p.add_argument("--sides", type=int, required=True)
    p.set_defaults(operation=lambda a: ops.polygon(a.cx, a.cy, a.radius, a.sides))
    p = _verb(verbs, command, "toroid", "a ring of quads", False)
    for name in ("cx", "cy", "r-outer", "r-inner"):
        p.add_argument(f"--{name}", type=float, required=True, help="pixels")
    p.add_argument("--segments", type=int, required=True)
    p.set_defaults(operation=lambda a: ops.toroid(a.cx, a.cy, a.r_outer, a.r_inner, a.segments))
    p = _verb(verbs, command, "thicken", "a drawn medial-axis graph thickened into quads", False)
    p.add_argument("graph", type=Path, metavar="GRAPH.json", help='{"points": […], "edges": […]}')
    p.add_argument("--width", type=float, required=True, help="pixels across")
    p.set_defaults(operation=lambda a: ops.thicken(*_graph(a.graph), a.width))


def _add_local(verbs: Verbs, command: Command) -> None:
    p = _verb(verbs, command, "split-edge", "split an edge, boundary to boundary", True)
    p.add_argument("--edge", type=int, required=True)
    p.add_argument("--t", type=float, default=0.5, help="where on the edge, in (0, 1)")
    p.set_defaults(operation=lambda a: ops.split_edge(_source(a), a.edge, a.t))
    p = _verb(verbs, command, "split-face", "split a face along a diagonal", True)
    p.add_argument("--face", type=int, required=True)
    p.add_argument("--direction", type=int, default=0, help="0: corner 0 to 2; 1: corner 1 to 3")
    p.set_defaults(operation=lambda a: ops.split_face(_source(a), a.face, a.direction))
    p = _verb(verbs, command, "insert-quad", "a new quad on a boundary edge", True)
    p.add_argument("--edge", type=int, required=True)
    p.add_argument("--distance", type=float, required=True, help="pixels outward")
    p.set_defaults(operation=lambda a: ops.insert_quad(_source(a), a.edge, a.distance))
    p = _verb(verbs, command, "remove-quad", "remove a face and what only it used", True)
    p.add_argument("--face", type=int, required=True)
    p.set_defaults(operation=lambda a: ops.remove_quad(_source(a), a.face))
    p = _verb(verbs, command, "insert-handle", "a third face on an edge with two", True)
    p.add_argument("--edge", type=int, required=True)
    p.add_argument("--offset", type=_numbers, required=True, metavar="DX,DY,DZ")
    p.set_defaults(operation=lambda a: ops.insert_handle(_source(a), a.edge, a.offset))
    p = _verb(verbs, command, "move-points", "set points' x, y, z", True)
    p.add_argument("--move", type=_move, action="append", required=True, metavar="I:X,Y,Z")
    p.set_defaults(operation=lambda a: ops.move_points(_source(a), dict(a.move)))


def _add_group(verbs: Verbs, command: Command) -> None:
    p = _verb(verbs, command, "extrude", "move a group of faces, new quads round it", True)
    p.add_argument("--faces", type=_indices, required=True, metavar="F,F,…")
    p.add_argument("--offset", type=_numbers, required=True, metavar="DX,DY,DZ")
    p.set_defaults(operation=lambda a: ops.extrude(_source(a), a.faces, a.offset))
    p = _verb(verbs, command, "wrinkle", "waves in z inside a group of faces", True)
    p.add_argument("--faces", type=_indices, required=True, metavar="F,F,…")
    p.add_argument("--amplitude", type=float, required=True, help="pixels in z")
    p.add_argument("--waves", type=float, required=True, help="periods across the group")
    p.add_argument("--angle-deg", type=float, default=0.0, help="wave direction (0 = +x)")
    p.set_defaults(
        operation=lambda a: ops.wrinkle(_source(a), a.faces, a.amplitude, a.waves, a.angle_deg)
    )


def add_complex(commands: Verbs, command: Command) -> Verbs:
    """Add the ``complex`` group and its operation verbs; return the group's verbs."""
    group = command(commands, "complex", "2-complexes: create, edit and rasterise")
    verbs = group.add_subparsers(dest="verb", required=True, metavar="VERB")
    _add_creation(verbs, command)
    _add_local(verbs, command)
    _add_group(verbs, command)
    return verbs
