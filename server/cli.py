"""The ``mock3d`` command line: render documents, heights of one shape map, the demo.

Commands (``mock3d COMMAND --help`` for each)::

    mock3d render DOC.mock3d [--light SPEC]... --out OUT.png [--backend auto|gl|numpy]
    mock3d heights SHAPE.png --light SPEC --out OUT.npz [material and ray options]
    mock3d shapemap BUILDER INPUT... --out OUT.png [--PARAM VALUE]...
    mock3d demo --out DEMO.mock3d [--size 128]
    mock3d import FILE.psd|FILE.ora --out DOC.mock3d
    mock3d complex VERB [IN.json] … --out OUT.json   (2-complex operations)
    mock3d serve [--host 127.0.0.1] [--port 8000] [--data-dir PATH] [--demo-size 256]
                 [--workers 1]
    mock3d start …    (the same as serve)

A light ``SPEC`` is ``point:X,Y,Z`` or ``dir:WX,WY,WZ`` (``directional:`` too), in scene
units (DESIGN.md §1, §3). Every user error prints exactly one line
``mock3d: error: …`` to stderr and gives exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np
from pydantic import ValidationError

from server.cli_complex import add_complex
from server.cli_complex_raster import add_rasterize
from server.cli_import import add_import
from server.cli_shapemap import add_shapemap
from server.render.backend import BACKENDS, Backend, render_with
from server.render.context import GLUnavailableError
from server.render.limits import GPULimitError
from server.scene.demo import build_demo
from server.scene.heights import Heights, layer_heights
from server.scene.model import (
    MAX_CANVAS_PX,
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Light,
    Material,
    PointLight,
    RenderSettings,
    ShapeImport,
)
from server.scene.prepare import PreparedLayer, prepare_layer
from server.scene.shadows import visibility
from server.storage.bundle import read_bundle, write_bundle
from server.storage.codecs import atomic_output, read_image_file, write_png_file

PROG = "mock3d"
EXIT_USAGE = 2
LIGHT_SYNTAX = "expected point:X,Y,Z or dir:WX,WY,WZ"
LIGHT_HELP = "point:X,Y,Z or dir:WX,WY,WZ (scene px; dir needs WZ > 0)"
LIGHT_KINDS = {"point": "point", "dir": "directional", "directional": "directional"}
SHAPE_KEY = "shape"
T = TypeVar("T")
#: ``heights`` options by the model field they set, so that errors name what was typed.
HEIGHT_OPTIONS = {
    **{name: f"--{name}" for name in ("s0", "s1", "s2", "n", "convention", "blue")},
    "step_px": "--step",
    "default_ray_angle_deg": "--default-ray-angle",
}
#: ``serve`` settings by what set them; secret ones are never echoed in errors
SERVE_OPTIONS = {
    "data_dir": "--data-dir",
    "demo_size": "--demo-size",
    "database_url": "MOCK3D_DATABASE_URL",
    "database_pool_size": "MOCK3D_DATABASE_POOL_SIZE",
}
SECRET_FIELDS = ("database_url", "api_key")


class CliError(Exception):
    """A user error; its message is printed as one line after ``mock3d: error:``."""


def validation_message(error: ValidationError, options: Mapping[str, str] | None = None) -> str:
    """One line naming each invalid field (or the option that set it) and why."""
    parts = []
    for item in error.errors(include_url=False):
        field = ".".join(str(part) for part in item["loc"])
        label = (options or {}).get(field, field) or error.title
        message = item["msg"].removeprefix("Value error, ")
        got = f" (got {item['input']!r})" if field and field not in SECRET_FIELDS else ""
        parts.append(f"{label}: {message}{got}")
    return "; ".join(parts)


def _reason(error: OSError) -> str:
    return error.strerror or str(error)


@contextlib.contextmanager
def _naming(path: Path, verb: str = "read") -> Iterator[None]:
    """Turn errors of reading, decoding or writing ``path`` into a CliError naming it."""
    try:
        yield
    except ValidationError as exc:
        raise CliError(f"{path}: {validation_message(exc)}") from exc
    except ValueError as exc:
        raise CliError(f"{path}: {exc}") from exc
    except OSError as exc:
        # a read names the file the OS failed on: under a render that may be a shader file,
        # not the document (a write keeps ``path``: the OS would name the temporary file)
        name = exc.filename if verb == "read" and exc.filename is not None else path
        raise CliError(f"cannot {verb} {name}: {_reason(exc)}") from exc


def _three_numbers(text: str) -> tuple[float, float, float] | None:
    parts = text.split(",")
    if len(parts) != 3:
        return None
    try:
        x, y, z = (float(part) for part in parts)
    except ValueError:
        return None
    if not all(math.isfinite(value) for value in (x, y, z)):
        return None
    return x, y, z


def parse_light(spec: str) -> Light:
    """A light from ``point:X,Y,Z``, ``dir:WX,WY,WZ`` or ``directional:WX,WY,WZ``.

    Raises
    ------
    CliError
        If the syntax is wrong, a number is not a finite float, or the model refuses
        the light (a direction must have ``z > 0``); the message quotes ``spec``.
    """
    kind, colon, rest = spec.partition(":")
    numbers = _three_numbers(rest) if colon and kind in LIGHT_KINDS else None
    if numbers is None:
        raise CliError(f"--light {spec!r}: {LIGHT_SYNTAX}")
    try:
        if LIGHT_KINDS[kind] == "point":
            return PointLight(position=numbers)
        return DirectionalLight(direction=numbers)
    except ValidationError as exc:
        raise CliError(f"--light {spec!r}: {validation_message(exc)}") from exc


def load_bundle(path: Path) -> tuple[Document, dict[str, np.ndarray]]:
    """Read a ``.mock3d`` bundle; errors name ``path``."""
    with _naming(path):
        return read_bundle(path)


def render_png(
    document: Document,
    images: Mapping[str, np.ndarray],
    out: Path,
    lights: Sequence[Light] | None,
    source: Path,
    backend: Backend,
    width: int | None = None,
) -> tuple[float, str]:
    """Render, write an 8-bit RGBA PNG; return the seconds spent and the back end used.

    Under ``auto`` a GL failure falls back to numpy with one ``mock3d: warning:`` line.
    """
    start = time.perf_counter()
    with _naming(source):
        try:
            size = None
            if width is not None:
                height = max(1, round(document.canvas.height * width / document.canvas.width))
                size = (width, height)
            rendered = render_with(document, images, lights=lights, backend=backend, size=size)
        except (GLUnavailableError, GPULimitError) as exc:
            raise CliError(f"--backend gl: {exc}") from exc
    elapsed = time.perf_counter() - start
    if rendered.warning:
        print(f"{PROG}: warning: {rendered.warning}", file=sys.stderr)
    pixels = np.rint(np.clip(rendered.rgba, 0.0, 1.0) * 255.0).astype(np.uint8)
    with _naming(out, "write"):
        write_png_file(out, pixels)
    return elapsed, rendered.backend


def _render_line(
    out: Path, document: Document, backend: str, seconds: float, width: int | None = None
) -> str:
    canvas = document.canvas
    w = width or canvas.width
    h = max(1, round(canvas.height * w / canvas.width))
    return f"wrote {out} ({w}×{h}, {backend} render {seconds:.2f} s)"


def run_render(args: argparse.Namespace) -> None:
    """``mock3d render``: a bundle to a PNG, optionally under other lights."""
    lights = [parse_light(spec) for spec in args.light] if args.light else None
    document, images = load_bundle(args.document)
    if args.width is not None and not 1 <= args.width <= MAX_CANVAS_PX:
        raise CliError(f"--width: expected 1 to {MAX_CANVAS_PX} pixels, got {args.width}")
    seconds, used = render_png(
        document, images, args.out, lights, args.document, args.backend, args.width
    )
    print(_render_line(args.out, document, used, seconds, args.width))


def _validated(build: Callable[[], T], options: Mapping[str, str] = HEIGHT_OPTIONS) -> T:
    """``build()``, with a validation error turned into one line naming the options."""
    try:
        return build()
    except ValidationError as exc:
        raise CliError(validation_message(exc, options)) from exc


def shape_layer(args: argparse.Namespace) -> tuple[Layer, RenderSettings]:
    """The ``heights`` layer (identity placement) and march settings, from the options."""
    material = _validated(lambda: Material(s0=args.s0, s1=args.s1, s2=args.s2, n=args.n))
    shape_import = _validated(lambda: ShapeImport(convention=args.convention, blue=args.blue))
    render = _validated(lambda: RenderSettings(step_px=args.step))
    layer = Layer(
        id=SHAPE_KEY, channels={"shape": SHAPE_KEY}, material=material, shape_import=shape_import
    )
    return layer, render


def shape_document(
    args: argparse.Namespace, layer: Layer, render: RenderSettings, image: np.ndarray
) -> Document:
    """``layer`` showing ``image`` on a canvas of the image's own size (its scene frame)."""
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise CliError(f"{args.shape}: a shape map needs RGB or RGBA pixels, got {image.shape}")
    rows, cols = image.shape[:2]
    with _naming(args.shape):
        canvas = Canvas(width=cols, height=rows)
    return _validated(
        lambda: Document(
            id=SHAPE_KEY,
            canvas=canvas,
            render=render,
            default_ray_angle_deg=args.default_ray_angle,
            layers=[layer],
        )
    )


def hard_visibility(
    prepared: PreparedLayer, heights: Heights, light: Light, step_px: float
) -> np.ndarray:
    """Hard-shadow visibility of one layer by itself, shape (rows, cols), 1 = lit."""
    solid = prepared.solid(heights)
    rows, cols = heights.alpha.shape
    return visibility(
        solid, [solid], light, receiver=0, width=cols, height=rows, step_px=step_px, rays=1
    )


def height_arrays(heights: Heights, lit: np.ndarray) -> dict[str, np.ndarray]:
    """``F0``, ``F1``, ``lit`` (NaN where alpha == 0) and ``domain`` as float32."""
    support = heights.support

    def masked(values: np.ndarray) -> np.ndarray:
        out = np.full(values.shape, np.nan, dtype=np.float32)
        out[support] = values[support]
        return out

    return {
        "F0": masked(heights.f0),
        "F1": masked(heights.f1),
        "lit": masked(lit),
        "domain": heights.domain.astype(np.float32),
    }


def save_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """``np.savez`` to ``path`` atomically (temporary file, fsync, ``os.replace``)."""
    with _naming(path, "write"), atomic_output(path) as handle:
        # numpy's stub types **kwds beside allow_pickle: bool, so mypy cannot match a mapping.
        np.savez(handle, **arrays)  # type: ignore[arg-type]


def run_heights(args: argparse.Namespace) -> None:
    """``mock3d heights``: F0, F1, hard-shadow visibility and domain of one shape map."""
    if len(args.light) != 1:
        raise CliError(f"heights takes exactly one --light, got {len(args.light)}")
    light = parse_light(args.light[0])
    layer, render = shape_layer(args)  # bad options are refused before any reading
    with _naming(args.shape):
        image = read_image_file(args.shape)
    document = shape_document(args, layer, render, image)
    canvas = document.canvas
    start = time.perf_counter()
    with _naming(args.shape):
        prepared = prepare_layer(layer, {SHAPE_KEY: image}, canvas.width, canvas.height)
    heights = layer_heights(
        prepared.geometry,
        layer.material,
        light,
        canvas.width,
        canvas.height,
        default_ray_angle_deg=document.default_ray_angle_deg,
        step_px=document.render.step_px,
    )
    lit = hard_visibility(prepared, heights, light, document.render.shadow_step_px)
    seconds = time.perf_counter() - start
    save_npz(args.out, height_arrays(heights, lit))
    print(
        f"wrote {args.out} ({canvas.width}×{canvas.height}: F0, F1, lit, domain; {seconds:.2f} s)"
    )


def write_demo(path: Path, size: int) -> None:
    """Build the demo document at ``size`` and write it as a bundle."""
    try:
        document, images = build_demo(size)
    except ValueError as exc:
        raise CliError(f"--size: {str(exc).removeprefix('size: ')}") from exc
    with _naming(path, "write"):
        write_bundle(path, document, images)


def run_demo(args: argparse.Namespace) -> None:
    """``mock3d demo``: write the demo bundle."""
    write_demo(args.out, args.size)
    print(f"wrote {args.out}")


def _say(line: str) -> None:
    print(f"{PROG}: {line}", flush=True)


def run_serve(args: argparse.Namespace) -> None:
    """``mock3d serve``: the web service, with the demo document made on first start."""
    # imported here: the other commands need no web stack
    from server.api.serve import check_workers, serve
    from server.api.settings import Settings
    from server.storage.base import StorageError
    from server.storage.migrations import SchemaTooNewError

    try:
        check_workers(args.workers)
    except ValueError as exc:
        raise CliError(f"--workers: {exc}") from exc
    overrides = {"data_dir": args.data_dir, "demo_size": args.demo_size}
    # a setting no option sets came from its environment variable: name that
    labels = {name: f"MOCK3D_{name.upper()}" for name in Settings.model_fields}
    settings = _validated(
        lambda: Settings(**{k: v for k, v in overrides.items() if v is not None}),
        {**labels, **SERVE_OPTIONS},
    )
    try:
        serve(settings, args.host, args.port, _say, workers=args.workers)
    except (StorageError, SchemaTooNewError) as exc:
        raise CliError(str(exc)) from exc
    except OSError as exc:
        raise CliError(f"cannot serve on {args.host}:{args.port}: {_reason(exc)}") from exc


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, except the ``None`` of options that have no default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def _command(
    commands: argparse._SubParsersAction[argparse.ArgumentParser], name: str, summary: str
) -> argparse.ArgumentParser:
    return commands.add_parser(
        name,
        help=summary,
        description=summary[0].upper() + summary[1:] + ".",
        formatter_class=_HelpFormatter,
    )


def _add_render(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = _command(commands, "render", "render a .mock3d document to a PNG")
    parser.add_argument("document", type=Path, metavar="DOC.mock3d")
    parser.add_argument(
        "--light",
        action="append",
        metavar="SPEC",
        help=f"{LIGHT_HELP}; repeatable; replaces the document's lights (none: its own)",
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="OUT.png", help="8-bit RGBA PNG to write"
    )
    parser.add_argument(
        "--width",
        type=int,
        metavar="PX",
        help="render the same scene this many pixels wide (height keeps the aspect ratio)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="renderer: gl (GLSL on headless EGL), numpy (the reference), or auto: gl when "
        "EGL works, else numpy with a warning",
    )
    parser.set_defaults(handler=run_render)


def _add_heights(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = _command(
        commands, "heights", "F0, F1, hard shadow and domain of one shape map, as .npz"
    )
    parser.add_argument("shape", type=Path, metavar="SHAPE.png", help="shape map (PNG/JPEG/WebP)")
    parser.add_argument(
        "--light", action="append", required=True, metavar="SPEC", help=f"{LIGHT_HELP}; once"
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="OUT.npz", help="float32 F0, F1, lit, domain"
    )
    for name, role in (("s0", "field"), ("s1", "depth"), ("s2", "thickness")):
        default = getattr(Material(), name)
        parser.add_argument(f"--{name}", type=float, default=default, help=f"{role} scale")
    parser.add_argument("--n", type=int, default=0, help="quantisation of dZ/ds (0 = none)")
    parser.add_argument(
        "--convention",
        choices=("normal_gl", "normal_dx", "painted_lit_left"),
        default="normal_gl",
        help="how red and green encode the field",
    )
    parser.add_argument(
        "--blue",
        choices=("thickness", "nz_signed", "nz_unsigned"),
        default="thickness",
        help="what blue holds",
    )
    parser.add_argument("--step", type=float, default=0.25, help="ray march step in pixels")
    parser.add_argument(
        "--default-ray-angle",
        type=float,
        default=90.0,
        metavar="DEG",
        help="ray direction where the light gives none (90 = down)",
    )
    parser.set_defaults(handler=run_heights)


def _add_demo(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    demo = _command(commands, "demo", "write the demo document")
    demo.add_argument("--out", type=Path, required=True, metavar="DEMO.mock3d", help="bundle")
    demo.add_argument("--size", type=int, default=128, help="canvas side in pixels")
    demo.set_defaults(handler=run_demo)


def _add_serve(
    commands: argparse._SubParsersAction[argparse.ArgumentParser], name: str, summary: str
) -> None:
    serve = _command(commands, name, summary)
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on")
    serve.add_argument("--port", type=int, default=8000, help="TCP port (0: any free port)")
    serve.add_argument(
        "--data-dir", type=Path, help="database and images (default: $MOCK3D_DATA_DIR or ./data)"
    )
    serve.add_argument("--demo-size", type=int, help="canvas side of the demo made on first start")
    serve.add_argument(
        "--workers",
        type=int,
        default=1,
        help="server processes on the one port (SQLite: on this machine; PostgreSQL: "
        "MOCK3D_DATABASE_URL)",
    )
    serve.set_defaults(handler=run_serve)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with its subcommands."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Mock-3D documents: render, heights, shape maps, demo, import, serve.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_render(commands)
    _add_heights(commands)
    add_shapemap(commands, _command)
    _add_demo(commands)
    add_import(commands, _command)
    add_rasterize(add_complex(commands, _command), _command)
    _add_serve(commands, "serve", "run the web service (the demo document on first start)")
    _add_serve(commands, "start", "the same as serve (what run.sh starts)")
    return parser


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (0, or 2 for any user error)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # argparse has printed usage or help already
        return exit_.code if isinstance(exit_.code, int) else EXIT_USAGE
    try:
        args.handler(args)
    except CliError as exc:
        message = str(exc)
    except ValidationError as exc:
        message = validation_message(exc)
    except (ValueError, OSError) as exc:
        message = str(exc)
    else:
        return 0
    print(f"{PROG}: error: {_one_line(message)}", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
