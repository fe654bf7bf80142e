"""``mock3d shapemap BUILDER INPUT... --out OUT.png [params]``: the shape-map builders.

Every builder of ``server/scene/builders/registry.py`` is a subcommand whose options are
its parameter model's fields (``--strength PX`` sets ``strength``); ``mesh`` renders a
mesh file through the GL path. Option values: a number or a word as it is; a vector as
numbers separated by commas (``--key-color 0,1,0``); several vectors separated by spaces
(``--light-dirs "1,0,1 0,1,1 -1,0,1"``); anything else as JSON. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from server.scene.builders.base import BuildError, Built, as_rgba, output_image
from server.scene.builders.mesh import MeshParams
from server.scene.builders.registry import BUILDERS, ImageBuilder
from server.storage.codecs import read_image_file, write_png_file
from server.storage.meshes import MeshError, decode_mesh

M = TypeVar("M", bound=BaseModel)


class ShapemapError(ValueError):
    """A user error of ``mock3d shapemap``: ``mock3d`` prints it as one line after
    ``mock3d: error:`` (it catches ValueError)."""


def option_value(text: str) -> object:
    """A command-line value as the parameter model takes it (see the module's docstring)."""
    stripped = text.strip()
    if stripped[:1] in ("{", "[", '"'):
        try:
            return json.loads(stripped)
        except json.JSONDecodeError as error:
            raise ShapemapError(f"{text!r} is not JSON: {error.msg}") from error
    if "," in stripped:
        groups = [group.split(",") for group in stripped.split()]
        try:
            vectors = [[float(part) for part in group] for group in groups]
        except ValueError as error:
            raise ShapemapError(f"{text!r}: expected numbers separated by commas") from error
        return vectors if len(vectors) > 1 else vectors[0]
    return stripped


def option_name(field: str) -> str:
    return "--" + field.replace("_", "-")


def _add_params(parser: argparse.ArgumentParser, params: type[BaseModel]) -> None:
    for name, info in params.model_fields.items():
        default = "required" if info.is_required() else f"default {info.get_default()!r}"
        parser.add_argument(
            option_name(name),
            dest=f"param_{name}",
            metavar="VALUE",
            help=f"{info.description or name} ({default})",
        )


def parse_params(args: argparse.Namespace, params: type[M]) -> M:
    """The parameter model from the ``--field`` options given; errors name the options."""
    values = {
        name: option_value(getattr(args, f"param_{name}"))
        for name in params.model_fields
        if getattr(args, f"param_{name}") is not None
    }
    try:
        return params.model_validate(values)
    except ValidationError as error:
        parts = []
        for item in error.errors(include_url=False):
            loc = [str(part) for part in item["loc"]]
            where = option_name(loc[0]) + "".join(f"[{part}]" for part in loc[1:]) if loc else ""
            parts.append(f"{where or params.__name__}: {item['msg'].removeprefix('Value error, ')}")
        raise ShapemapError("; ".join(parts)) from error


def _progress(name: str) -> Callable[[float, str], None]:
    def report(fraction: float, what: str) -> None:
        print(f"mock3d: {name}: {100 * fraction:3.0f}% {what}", file=sys.stderr, flush=True)

    return report


def read_inputs(paths: list[Path]) -> list[np.ndarray]:
    """The input images as float64 RGBA; errors name the file."""
    images = []
    for path in paths:
        try:
            images.append(as_rgba(read_image_file(path)))
        except (ValueError, OSError) as error:
            reason = getattr(error, "strerror", None) or str(error)
            raise ShapemapError(f"{path}: {reason}") from error
    return images


def write_outputs(built: Built, outputs: Mapping[str, Path | None]) -> None:
    """Write each requested output (``shape`` 16-bit, paintings 8-bit RGBA), saying where,
    then the build's report."""
    for kind, path in outputs.items():
        if path is None:
            continue
        array = output_image(built, kind)
        try:
            write_png_file(path, array)
        except OSError as error:
            raise ShapemapError(f"cannot write {path}: {error.strerror or error}") from error
        print(f"wrote {path}")
    for key, value in built.report.items():
        print(f"{key}: {value:g}")


def _run_images(builder: ImageBuilder) -> Callable[[argparse.Namespace], None]:
    def run(args: argparse.Namespace) -> None:
        params = parse_params(args, builder.params)
        images = read_inputs(args.inputs)
        try:
            built = builder.build(images, params, _progress(builder.name))
        except BuildError as error:
            # name the file, not its index
            names = {f"images[{i}]": str(path) for i, path in enumerate(args.inputs)}
            where = names.get(error.where, error.where)
            raise ShapemapError(str(error).replace(error.where, where, 1)) from error
        outputs = {builder.gives[0]: args.out}
        outputs.update({kind: getattr(args, f"{kind}_out") for kind in builder.gives[1:]})
        write_outputs(built, outputs)

    return run


def _run_mesh(args: argparse.Namespace) -> None:
    # the GL stack only for this verb
    from server.render.context import GLUnavailableError, create_context
    from server.render.mesh import build_mesh_shape

    params = parse_params(args, MeshParams)
    try:
        data = args.inputs[0].read_bytes()
    except OSError as error:
        raise ShapemapError(f"{args.inputs[0]}: {error.strerror or error}") from error
    try:
        mesh = decode_mesh(
            data, allow_open=params.open_surfaces == "front_only", crease_deg=params.crease_deg
        )
    except MeshError as error:
        raise ShapemapError(f"{args.inputs[0]}: {error}") from error
    try:
        ctx = create_context()
    except GLUnavailableError as error:
        raise ShapemapError(f"the mesh builder renders with OpenGL: {error}") from error
    try:
        built = build_mesh_shape(mesh, params, ctx, _progress("mesh"))
    except BuildError as error:
        raise ShapemapError(f"{args.inputs[0]}: {error}") from error
    finally:
        ctx.release()
    write_outputs(built, {"shape": args.out})


def add_shapemap(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
    command: Callable[..., argparse.ArgumentParser],
) -> None:
    """The ``shapemap`` command and one subcommand per builder."""
    parser = command(commands, "shapemap", "build a shape map from images (or a mesh)")
    builders = parser.add_subparsers(dest="builder", required=True, metavar="BUILDER")
    for builder in BUILDERS.values():
        sub = command(builders, builder.name, builder.summary)
        count: Any = builder.at_least if builder.at_most == builder.at_least else "+"
        sub.add_argument(
            "inputs", nargs=count, type=Path, metavar=builder.inputs[0], help=builder.usage()
        )
        main = builder.gives[0]
        sub.add_argument(
            "--out", type=Path, required=True, metavar="OUT.png", help=f"the {main} to write"
        )
        for kind in builder.gives[1:]:
            sub.add_argument(
                f"--{kind}-out",
                type=Path,
                metavar=f"{kind.upper()}.png",
                help=f"the {kind} painting to write",
            )
        _add_params(sub, builder.params)
        sub.set_defaults(handler=_run_images(builder))
    mesh = command(builders, "mesh", "a shape map from an OBJ, glTF or GLB mesh, rendered")
    mesh.add_argument("inputs", nargs=1, type=Path, metavar="MESH", help="OBJ, glTF or GLB")
    mesh.add_argument(
        "--out", type=Path, required=True, metavar="OUT.png", help="the shape map to write"
    )
    _add_params(mesh, MeshParams)
    mesh.set_defaults(handler=_run_mesh)
