"""Plans of the Python orchestrator for the JS one to match (web/tests/lockstep.test.js).

``python -m tests.lockstep OUT`` renders a set of documents × lights × every quality level
on a `RecordingFrame` (no GL context: a frame reads nothing back mid-way), and writes into
OUT:

* ``cases.json``: ``[{"name", "document", "images": {key: file}, "lights", "quality",
  "rest", "plan": file}]``; documents and lights as the API's JSON;
* each document's images as PNG files: what both renderers decode (Python renders from the
  PNGs decoded again, so both sides start from the same bytes);
* per case a plan directory (``plan.json`` and its upload files, server/render/record.py).

The JS test runs its renderer on a recording stand-in for WebGL and compares the ops.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from server.render.quality import LEVELS
from server.render.record import RecordingFrame
from server.render.relight import render
from server.scene.demo import build_demo
from server.scene.fields import constant_shape, dome_shape, ring_shape, rotational_shape
from server.scene.model import (
    Background,
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Light,
    Material,
    Placement,
    PointLight,
    RenderSettings,
    ShapeImport,
)
from server.storage.codecs import decode_png, encode_png

#: frames at rest after the first in the demo's extra case
REST_FRAMES = 2


def _bytes(image: np.ndarray, bits: int = 8) -> np.ndarray:
    top, dtype = (255, np.uint8) if bits == 8 else (65535, np.uint16)
    return np.rint(np.clip(image, 0.0, 1.0) * top).astype(dtype)


def _opaque() -> tuple[Document, dict[str, np.ndarray]]:
    """List order, nothing transmits: the "over" paint, packed surfaces and their variants;
    one layer casts (the dome: the ao_one variants)."""
    rng = np.random.default_rng(0)
    grey = rng.uniform(0.2, 0.9, (20, 30))
    images = {
        "ground": _bytes(constant_shape(48, 64, (0.0, 0.0), thickness=0.0)),
        "dome": _bytes(dome_shape(24, 30, 11.0, thickness=0.5)),
        "swirl": _bytes(rotational_shape(20, 20, 8.0, 0.7), 16),
        "albedo": _bytes(np.dstack([grey, grey[::-1], 0.5 + 0 * grey])),
        "specular": _bytes(grey),
        "backdrop": _bytes(rng.uniform(0.0, 1.0, (12, 16, 3))),
    }
    layers = [
        Layer(
            id="ground",
            channels={"shape": "ground"},
            material=Material(color=(0.7, 0.6, 0.5), casts_shadows=False),
        ),
        Layer(
            id="dome",
            placement=Placement(x=6.0, y=10.0, scale=1.25, rotation_deg=30.0, flip_x=True),
            channels={"shape": "dome", "albedo": "albedo", "specular": "specular"},
            material=Material(specular=0.6, s0=1.3),
        ),
        Layer(
            id="swirl",
            placement=Placement(x=36.0, y=4.0, rotation_deg=-75.0, flip_y=True),
            channels={"shape": "swirl"},
            material=Material(casts_shadows=False),
            shape_import=ShapeImport(convention="normal_dx", blue="nz_signed"),
        ),
    ]
    document = Document(
        id="opaque",
        canvas=Canvas(width=64, height=48),
        background=Background(image="backdrop"),
        lights=[PointLight(position=(20.0, 12.0, 30.0))],
        ambient=0.1,
        render=RenderSettings(layer_order="list", ao_radius=0.08),
        layers=layers,
    )
    return document, images


def _deep() -> tuple[Document, dict[str, np.ndarray]]:
    """Depth order: base z, tilt, a depth channel and quantised depth (the walk's variant)."""
    x = np.linspace(0.0, 1.0, 24)
    images = {
        "floor": _bytes(constant_shape(40, 56, (0.1, -0.05), thickness=0.2), 16),
        "ring": _bytes(ring_shape(28, 28, 5.0, 13.0, twist=0.3)),
        "depth": _bytes(np.tile(x, (24, 1))),
        "bump": _bytes(dome_shape(24, 24, 10.0, thickness=0.7)),
        "grey_depth": _bytes(np.tile(x[:12], (12, 1)), 16),
    }
    layers = [
        Layer(id="floor", channels={"shape": "floor"}, tilt=(0.02, -0.01)),
        Layer(
            id="ring",
            z=6.0,
            placement=Placement(x=10.0, y=4.0, scale=0.9),
            channels={"shape": "ring"},
            material=Material(specular=0.3, receives_ao=False),
        ),
        Layer(
            id="bump",
            z=2.0,
            placement=Placement(x=26.0, y=12.0),
            channels={"shape": "bump", "depth": "depth"},
        ),
        Layer(
            id="steps",
            z=1.0,
            placement=Placement(x=4.0, y=24.0, rotation_deg=90.0),
            channels={"shape": "bump", "depth": "grey_depth"},
            material=Material(n=4, casts_shadows=False),
        ),
    ]
    document = Document(
        id="deep",
        canvas=Canvas(width=56, height=40),
        lights=[DirectionalLight(direction=(0.5, 0.3, 0.6))],
        render=RenderSettings(ao="divergence"),
        layers=layers,
    )
    return document, images


def documents() -> dict[str, tuple[Document, dict[str, np.ndarray]]]:
    """The lockstep's documents: the demo (it transmits: paint atlas and compose steps), an
    opaque list-order one and a depth-ordered one."""
    return {"demo": build_demo(64), "opaque": _opaque(), "deep": _deep()}


def lights_for(document: Document) -> dict[str, list[Light]]:
    """Point over the canvas, point off it, directional, and two lights (one soft)."""
    width, height = document.canvas.width, document.canvas.height
    return {
        "over": [PointLight(position=(0.4 * width, 0.35 * height, 0.6 * width))],
        "off": [PointLight(position=(-0.5 * width, 1.2 * height, 0.4 * width))],
        "directional": [DirectionalLight(direction=(-0.6, 0.3, 0.5))],
        "two": [
            PointLight(position=(0.7 * width, 0.2 * height, 0.5 * width), radius_px=3.0),
            DirectionalLight(direction=(0.2, -0.8, 0.4), color=(0.5, 0.6, 1.0)),
        ],
    }


def write_cases(out: Path) -> list[dict[str, Any]]:
    """Write every case into ``out``; returns the cases as written to ``cases.json``."""
    out.mkdir(parents=True, exist_ok=True)
    cases = []
    for doc_name, (document, raw) in documents().items():
        files, decoded = {}, {}
        for key, array in raw.items():
            name = f"{doc_name}-{key.replace('/', '_')}.png"
            png = encode_png(array)
            (out / name).write_bytes(png)
            files[key] = name
            decoded[key] = decode_png(png)
        runs = [
            (light_name, lights, level, 0, document, "")
            for light_name, lights in lights_for(document).items()
            for level in LEVELS
        ]
        if doc_name == "demo":
            # two frames at rest: the first only adds to the means, the second makes the grid
            # of 3 phases whole and shades them
            runs.append(
                ("two", lights_for(document)["two"], LEVELS[0], REST_FRAMES, document, "-rest")
            )
        if doc_name == "opaque":
            # the document's own multi-scale AO (no level draws it)
            settings = document.render.model_copy(update={"ao": "multiscale"})
            multiscale = document.model_copy(update={"render": settings})
            lights = lights_for(document)["over"]
            runs.append(("over", lights, LEVELS[-1], 0, multiscale, "-multiscale"))
        for light_name, lights, level, rest, drawn, suffix in runs:
            name = f"{doc_name}-{light_name}-{level.name}{suffix}"
            recording = RecordingFrame()
            render(recording, drawn, decoded, lights, quality=level, rest=rest)
            plan = recording.write_plan(out / name)
            cases.append(
                {
                    "name": name,
                    "document": json.loads(drawn.model_dump_json()),
                    "images": files,
                    "lights": [json.loads(light.model_dump_json()) for light in lights],
                    "quality": level.name,
                    "rest": rest,
                    "plan": plan.relative_to(out).as_posix(),
                }
            )
    (out / "cases.json").write_text(json.dumps(cases, indent=1), encoding="utf-8")
    return cases


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        sys.stderr.write("usage: python -m tests.lockstep OUT_DIR\n")
        return 2
    cases = write_cases(Path(argv[0]))
    sys.stdout.write(f"{len(cases)} cases written to {argv[0]}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
