"""The error–cost table of the "faster and closer" issue: each scene at the interactive and
the refined level, on llvmpipe and SwiftShader, against the exact reference.

    python bench/quality.py [--size 1024] [--backends gl browser] [--frames 8]
                            [--levels interactive interactive-ao refined]
                            [--scenes relight-inside relight-outside relight-directional
                                      relight-4 demo] [--json OUT.json] [--crops DIR]
                            [--before bench/quality-before-512.json]
                            [--references DIR] [--rest-size 256] [--passes]
                            [--against REV [--rounds N]]

Rows: ``interactive`` is the real-time level the viewer shows while a light moves (the best
of server/render/quality.py's reduced levels that meets ρ ≤ 20 here today: ``quarter``, its
horizon AO at 4 directions of 4 samples), ``interactive-ao`` the next level up
(``quarter-horizon-ao``: 8 directions of 4 samples), and ``refined`` what it shows at rest
(``full``: the scans at full quality). Per row: B, T and ρ = T/B as bench/run.py takes them
(T the median of ``--frames`` frames with the light moving), and the error of the frame at
the document's lights against the exact reference (the GL per-pixel walk, which the tests
hold to the numpy oracle): the mean and the 99th percentile of |Δ| over every channel of
every pixel, in 8-bit steps, and where the error sits: the 64 px window with the largest
mean error (its place, and its share of the whole frame's error). ``floor`` is the error of
the reference's own low-pass at the level's scale (box-averaged to the level's size,
bilinear back up): what the reference holds finer than the level's pixels, about the least
error a level can reach where that detail comes from what it computes at its scale (a level
beats it where the detail is in the paint, shaded at full resolution; docs/conventions.md,
"What a reduced level can reach"). ``--crops`` writes, per row, that window of ours | the
reference | |Δ|×8 as a PNG. ``relight-4`` is the relight scene under four lights; its
interactive row also reports its T over the one-light frame's (the directional light's).
``--before`` prints a saved run's figures (``--json`` of an earlier run) beside this one's:
``bench/quality-before-512.json`` is the table at 512² before the issue's changes and
``bench/quality-512.json`` the latest whole run, with the convergence at rest, and
``bench/quality-1024.json`` the interactive rows at 1024² (issue 15's size; the exact walk's
reference costs about an hour for the five scenes at 1024² on 2 cores: ``--references DIR``
keeps it between runs).

``--against REV`` runs commit REV's own table first, in the same run (its bench/quality.py
from a temporary git worktree, on the GL back end, at the same size, scenes and frames) and
prints its T, ρ, err and p99 beside each row in place of ``--before``'s: ρ from another run
is no comparison on a shared machine, where B moves by 2× within minutes
(docs/conventions.md, "What a reduced level can reach"); ``--against 3b2d3e1`` is the table
before the issue's changes. ``--rounds N`` runs REV's table and this one's GL rows N times,
in turn (REV's first, this one's last, with the browser rows), and reports each row's median
B, T and ρ over them: a host whose speed drifts by ±15 % over the minutes between two tables
makes one pair of them no comparison.

``--passes`` splits each reduced level's error by pass: its frame at the document's lights
(drawn with canvas-size passes) shaded again with its heights, its visibility, its AO, and
all three, taken from the refined level (Relighter.reshade): the error left with that pass
as the refined level computes it. (At 512², issue 15: the AO holds almost all of it.)

Then the convergence at rest (``--rest-size``, 0 to leave it out): the demo's full frame
and each image the frames at rest shade (server/render/converge.py), against the dense
reference (the numpy oracle at 64 AO directions and 256 soft rays, kept in ``--references``
too): err and p99 per image, the directions and rays it has taken in, and the GL time of the
frames at rest that made it (ms and in B).

Never a test: the numbers belong to the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from run import browser_rows, gl_rows, relight_scene  # bench/run.py, beside this file

from server.render.context import create_context, renderer_string
from server.render.converge import Schedule, dense_document
from server.render.frame import Frame
from server.render.quality import LEVELS as QUALITIES
from server.render.relight import Relighter
from server.scene.demo import build_demo
from server.scene.model import DirectionalLight, PointLight
from server.scene.render import render_document
from server.storage.codecs import encode_png

SCENES = ["relight-inside", "relight-outside", "relight-directional", "relight-4", "demo"]
#: the table's levels: its row names and the bench/run.py kinds that give them
LEVELS = {"interactive": "quarter", "interactive-ao": "quarter-horizon-ao", "refined": "scan"}
WINDOW = 64
#: the geometry passes --passes takes from the refined level, one at a time, then all
PASSES = ("heights", "vis", "ao")


def scene(name: str, size: int) -> tuple[Any, dict[str, np.ndarray]]:
    """The document and images of a table scene at ``size``²."""
    if name == "demo":
        return build_demo(size)
    if name == "relight-4":
        document, images = relight_scene(size, "directional")
        lights = [
            PointLight(position=(0.42 * size, 0.38 * size, 0.5 * size)),
            PointLight(position=(-0.4 * size, 0.3 * size, 0.6 * size)),
            DirectionalLight(direction=(0.7, 0.35, 0.6)),
            PointLight(position=(0.8 * size, 0.9 * size, 0.4 * size), color=(0.6, 0.7, 1.0)),
        ]
        return document.model_copy(update={"lights": lights}), images
    return relight_scene(size, name.removeprefix("relight-"))


def _codes(rgba: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(rgba, 0.0, 1.0) * 255.0)


def error_figures(ours: np.ndarray, reference: np.ndarray) -> dict[str, Any]:
    """Mean and p99 of |Δ| (8-bit steps, every channel), and the worst 64 px window."""
    delta = np.abs(_codes(ours) - _codes(reference))
    per_pixel = delta.mean(axis=2)
    rows, cols = per_pixel.shape
    w = min(WINDOW, rows, cols)
    # window sums from the summed-area table, every 8 px
    table = np.pad(per_pixel, ((1, 0), (1, 0))).cumsum(0).cumsum(1)
    ys = np.arange(0, rows - w + 1, 8)
    xs = np.arange(0, cols - w + 1, 8)
    sums = (
        table[ys[:, None] + w, xs[None, :] + w]
        - table[ys[:, None], xs[None, :] + w]
        - table[ys[:, None] + w, xs[None, :]]
        + table[ys[:, None], xs[None, :]]
    )
    i, j = np.unravel_index(int(np.argmax(sums)), sums.shape)
    total = float(per_pixel.sum())
    return {
        "err": float(delta.mean()),
        "p99": float(np.percentile(delta, 99)),
        "worst": {
            "x": int(xs[j]),
            "y": int(ys[i]),
            "size": int(w),
            "mean": float(sums[i, j]) / (w * w),
            "share": float(sums[i, j]) / total if total > 0 else 0.0,
        },
    }


def low_pass(image: np.ndarray, scale: float) -> np.ndarray:
    """``image`` box-averaged to ``scale`` of its size and bilinear back up (per channel)."""
    rows, cols = image.shape[:2]
    small = (max(1, round(cols * scale)), max(1, round(rows * scale)))
    channels = []
    for c in range(image.shape[2]):
        plane = Image.fromarray(np.ascontiguousarray(image[..., c], dtype=np.float32))
        up = plane.resize(small, Image.Resampling.BOX).resize(
            (cols, rows), Image.Resampling.BILINEAR
        )
        channels.append(np.asarray(up))
    return np.stack(channels, axis=2)


def floor_figures(reference: np.ndarray, scale: float) -> dict[str, float]:
    """Mean and p99 of the reference's own low-pass at ``scale`` against it (0 at scale 1)."""
    if scale >= 1.0:
        return {"floor_err": 0.0, "floor_p99": 0.0}
    delta = np.abs(_codes(low_pass(reference, scale)) - _codes(reference))
    return {"floor_err": float(delta.mean()), "floor_p99": float(np.percentile(delta, 99))}


def crop_png(ours: np.ndarray, reference: np.ndarray, worst: dict[str, int]) -> bytes:
    """The worst window: ours | the reference | |Δ|×8, RGB over black, 4× enlarged."""
    y, x, w = worst["y"], worst["x"], worst["size"]
    a = _codes(ours[y : y + w, x : x + w])
    b = _codes(reference[y : y + w, x : x + w])

    def rgb(codes: np.ndarray) -> np.ndarray:
        return np.rint(codes[..., :3] * codes[..., 3:4] / 255.0)

    diff = np.clip(np.abs(a - b)[..., :3].max(axis=2, keepdims=True) * 8.0, 0, 255)
    strip = np.concatenate([rgb(a), rgb(b), np.repeat(diff, 3, axis=2)], axis=1)
    big = np.repeat(np.repeat(strip, 4, axis=0), 4, axis=1)
    return encode_png(big.astype(np.uint8))


def _commit() -> str:
    """The checkout's commit (and '+' when it has changes), or '?' outside git."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain"], cwd=root, capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        return "?"
    return f"{head}{'+' if dirty else ''}" if head else "?"


def kept(path: Path | None, make: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """The arrays ``make`` returns, from ``path`` where an earlier run left them (an npz
    with the commit they were made at), else made and left there (with ``path`` None: made).
    Delete the file to have them made again (after a change to what makes them)."""
    if path is not None and path.exists():
        with np.load(path) as saved:
            print(f"reference {path.name} (made at {saved['commit']})")
            return {key: saved[key][()] for key in saved.files if key != "commit"}
    made = make()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **made, commit=_commit())
    return made


def reference_walk(frame: Frame, case: tuple[Any, ...], folder: Path | None) -> dict[str, Any]:
    """The exact walk's frame of ``case`` (its image, B and T), kept in ``folder`` as
    ``<scene>-<size>.npz`` (minutes at 1024²)."""
    _, _, size, name = case

    def walk() -> dict[str, Any]:
        row = gl_rows(frame, case, ["gl"], 1, None)[0]
        return {key: row[key] for key in ("image", "B_ms", "T_ms")}

    return kept(folder / f"{name}-{size}.npz" if folder is not None else None, walk)


def dense_reference(size: int, folder: Path | None) -> np.ndarray:
    """The demo at ``size``² by the numpy oracle at the dense settings, kept in ``folder``
    as ``demo-dense-<size>.npz`` (minutes at 256²)."""

    def dense() -> dict[str, Any]:
        document, images = build_demo(size)
        return {"image": render_document(dense_document(document), images).rgba}

    path = folder / f"demo-dense-{size}.npz" if folder is not None else None
    return np.asarray(kept(path, dense)["image"])


def rest_rows(frame: Frame, size: int, references: Path | None) -> list[dict[str, Any]]:
    """The demo's full frame, then each image its frames at rest shade, against the
    dense reference: err, p99, what the image has taken in, and the frames' GL time."""
    dense = dense_reference(size, references)
    document, images = build_demo(size)
    settings = document.render
    rows = []
    with Relighter(frame, document, images) as relighter:
        start = time.perf_counter()
        relighter.relight()
        frame.finish()
        spent = time.perf_counter() - start
        schedule = Schedule.of(document, document.lights)
        taken = 1
        while True:
            if taken == 1 or relighter.rest_complete:
                figures = error_figures(relighter.read(), dense)
                rows.append(
                    {
                        "frames": taken,
                        "ao_directions": settings.ao_directions * min(taken, schedule.ao_frames),
                        "soft_rays": settings.soft_shadow_rays * min(taken, schedule.ray_frames),
                        "ms": 1000 * spent,
                        "err": figures["err"],
                        "p99": figures["p99"],
                    }
                )
                spent = 0.0
            start = time.perf_counter()
            more = relighter.converge()
            frame.finish()
            spent += time.perf_counter() - start
            if not more:
                break
            taken += 1
    b = frame.baseline_s(size, size)
    for row in rows:
        row["B_ms"] = 1000 * b
    return rows


def print_rest(rows: list[dict[str, Any]], size: int) -> None:
    """The convergence table: one row per image shown at rest."""
    print()
    print(f"demo at rest, {size}², against the dense reference (numpy, 64 AO directions, 256 rays)")
    print(f"{'frames':>7}{'AO dirs':>9}{'soft rays':>10}{'err':>8}{'p99':>6}{'ms':>9}{'rho':>8}")
    for row in rows:
        rho = row["ms"] / row["B_ms"]
        print(
            f"{row['frames']:7d}{row['ao_directions']:9d}{row['soft_rays']:10d}"
            f"{row['err']:8.3f}{row['p99']:6.0f}{row['ms']:9.0f}{rho:8.0f}"
        )


def pass_errors(
    frame: Frame, document: Any, images: dict[str, np.ndarray], label: str, reference: np.ndarray
) -> dict[str, float]:
    """The mean error of level ``label``'s frame at the document's lights (canvas-size
    passes), and with each geometry pass, then all of them, from the refined level."""
    level = next(q for q in QUALITIES if q.name == label)
    errors = {}
    with (
        Relighter(frame, document, images) as refined,
        Relighter(frame, document, images, quality=level) as reduced,
    ):
        refined.relight(full_passes=True)
        reduced.relight(full_passes=True)
        errors["none"] = error_figures(reduced.read(), reference)["err"]
        for names in [*([name] for name in PASSES), list(PASSES)]:
            reduced.reshade(refined, names)
            errors["+".join(names)] = error_figures(reduced.read(), reference)["err"]
    return errors


def print_passes(rows: list[dict[str, Any]]) -> None:
    """Per reduced level's row (one back end): its error, and with each pass exact."""
    shown = [row for row in rows if "passes" in row and row["backend"].startswith("gl-")]
    if not shown:
        return
    names = [*PASSES, "+".join(PASSES)]
    print()
    print("error with each pass from the refined level (canvas-size passes, mean /255)")
    print(f"{'scene':22}{'level':15}{'as is':>8}" + "".join(f"{name:>16}" for name in names))
    for row in shown:
        errors = row["passes"]
        print(
            f"{row['scene']:22}{row['level']:15}{errors['none']:8.2f}"
            + "".join(f"{errors[name]:16.2f}" for name in names)
        )


def table_rows(
    frame: Frame,
    chromium: Any,
    name: str,
    size: int,
    backends: list[str],
    frames: int,
    crops: Path | None,
    references: Path | None = None,
    levels: tuple[str, ...] = tuple(LEVELS),
    passes: bool = False,
) -> list[dict[str, Any]]:
    """The rows of one scene: per back end, the interactive and the refined level (the
    reference from ``references`` where it is kept, see reference_walk); with ``passes``,
    each reduced level's error by pass (pass_errors)."""
    document, images = scene(name, size)
    case = (document, images, size, name)
    walk = reference_walk(frame, case, references)
    reference = walk["image"]
    made: list[dict[str, Any]] = []
    labels = {LEVELS[level] for level in levels}
    if "gl" in backends:
        made += gl_rows(frame, case, ["gl-rt", "gl-scan"], frames, None, labels)
    if "browser" in backends and chromium is not None:
        kinds = ["browser-rt", "browser-scan"]
        made += browser_rows(chromium, frame, case, kinds, frames, None, labels)
    rows = []
    floors: dict[float, dict[str, float]] = {}  # the same reference for every back end
    by_pass: dict[str, dict[str, float]] = {}
    for row in made:
        label = row["backend"].split("-", 1)[1].rsplit("-", 1)[0]  # "gl-<label>-<renderer>"
        level = next(key for key, kind in LEVELS.items() if label == kind)
        figures = error_figures(row["image"], reference)
        scale = next((q.scale for q in QUALITIES if q.name == label), 1.0)
        if scale not in floors:
            floors[scale] = floor_figures(reference, scale)
        out = {
            "scene": name,
            "level": level,
            "backend": row["backend"],
            "size": size,
            "B_ms": row["B_ms"],
            "T_ms": row["T_ms"],
            "rho": row["rho"],
            "walk_rho": walk["T_ms"] / walk["B_ms"],
            **figures,
            **floors[scale],
        }
        if passes and scale < 1.0:
            if label not in by_pass:
                by_pass[label] = pass_errors(frame, document, images, label, reference)
            out["passes"] = by_pass[label]
        if crops is not None:
            crops.mkdir(parents=True, exist_ok=True)
            path = crops / f"{name}-{level}-{row['backend']}-{size}.png"
            path.write_bytes(crop_png(row["image"], reference, figures["worst"]))
        rows.append(out)
    return rows


def against_rows(
    rev: str,
    size: int,
    scenes: list[str],
    frames: int,
    references: Path | None,
    levels: list[str] | None = None,
) -> list[dict[str, Any]]:
    """The table of commit ``rev`` on the GL back end, run now by its own bench/quality.py
    from a temporary git worktree with this interpreter (the options it has of
    ``--rest-size 0``, ``--references`` and ``--levels`` passed on)."""
    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        tree, out = Path(tmp) / "tree", Path(tmp) / "rows.json"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(tree), rev],
            cwd=root, check=True, capture_output=True,
        )  # fmt: skip
        try:
            source = (tree / "bench" / "quality.py").read_text(encoding="utf-8")
            command = [sys.executable, "bench/quality.py", "--size", str(size)]
            command += ["--backends", "gl", "--frames", str(frames), "--scenes", *scenes]
            command += ["--json", str(out)]
            if "--rest-size" in source:
                command += ["--rest-size", "0"]
            if "--references" in source and references is not None:
                command += ["--references", str(references.resolve())]
            if "--levels" in source and levels:
                command += ["--levels", *levels]
            print(f"the table at {rev}:", flush=True)
            env = {**os.environ, "PYTHONPATH": str(tree)}
            subprocess.run(command, cwd=tree, env=env, check=True)
            rows = json.loads(out.read_text(encoding="utf-8"))
        finally:
            subprocess.run(
                ["git", "worktree", "remove", "--force", str(tree)],
                cwd=root, check=True, capture_output=True,
            )  # fmt: skip
    return [row for row in rows if "scene" in row]


def medians(runs: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The rows of the last of ``runs`` (tables of the same rows), each with the median of
    its B, T and ρ over the runs where it appears (its errors do not change between runs)."""
    seen: dict[tuple[str, str, str, int], list[dict[str, Any]]] = {}
    for run in runs:
        for row in run:
            seen.setdefault(_key(row), []).append(row)
    out = []
    for row in runs[-1]:
        same = seen[_key(row)]
        middle = {
            name: statistics.median(r[name] for r in same) for name in ("B_ms", "T_ms", "rho")
        }
        out.append({**row, **middle, "rounds": len(same)})
    return out


def _key(row: dict[str, Any]) -> tuple[str, str, str, int]:
    word = row["backend"].rsplit("-", 1)[-1]
    return row["scene"], row["level"], word, row["size"]


def print_table(rows: list[dict[str, Any]], before: list[dict[str, Any]]) -> None:
    """The table, with an earlier table's T, ρ, err and p99 beside each row where it has
    one (``--against``'s, run now, or ``--before``'s, saved)."""
    saved = {_key(row): row for row in before}
    one_light = {
        (r["backend"], r["size"]): r["T_ms"]
        for r in rows
        if r["scene"] == "relight-directional" and r["level"].startswith("interactive")
    }
    print(
        f"{'scene':22}{'level':15}{'backend':42}{'size':>5}{'B ms':>8}{'T ms':>9}{'rho':>8}"
        f"{'err':>7}{'p99':>6}{'floor':>12}  worst window (share)"
        "     before: T ms / rho / err / p99"
    )
    for row in rows:
        w = row["worst"]
        extra = ""
        if row["scene"] == "relight-4" and row["level"].startswith("interactive"):
            base = one_light.get((row["backend"], row["size"]))
            if base:
                extra = f"  ×{row['T_ms'] / base:.2f} the one-light frame"
        old = saved.get(_key(row))
        floor = f"{row['floor_err']:.2f} / {row['floor_p99']:.0f}" if "floor_err" in row else "-"
        then = (
            f"{old['T_ms']:8.0f} / {old['rho']:.0f} / {old['err']:.2f} / {old['p99']:.0f}"
            if old
            else "        -"
        )
        print(
            f"{row['scene']:22}{row['level']:15}{row['backend']:42}{row['size']:5d}"
            f"{row['B_ms']:8.2f}{row['T_ms']:9.0f}{row['rho']:8.0f}{row['err']:7.2f}"
            f"{row['p99']:6.0f}{floor:>12}  ({w['x']:4d},{w['y']:4d}) {w['mean']:5.1f}/255 "
            f"{100 * w['share']:4.1f} %{then}{extra}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--scenes", nargs="+", default=SCENES, choices=SCENES)
    parser.add_argument(
        "--backends", nargs="+", default=["gl", "browser"], choices=["gl", "browser"]
    )
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--levels", nargs="+", default=list(LEVELS), choices=list(LEVELS))
    parser.add_argument("--json", type=Path)
    parser.add_argument("--crops", type=Path)
    parser.add_argument("--before", type=Path)
    parser.add_argument(
        "--rest-size", type=int, default=256, help="the convergence at rest's size (0: none)"
    )
    parser.add_argument("--passes", action="store_true", help="each reduced level's error by pass")
    parser.add_argument("--against", metavar="REV", help="commit REV's table, run first")
    parser.add_argument(
        "--rounds",
        type=int,
        default=1,
        help="with --against: REV's table and this one's GL rows this many times, in turn, "
        "each row's median B, T and rho (the host's speed drifts between runs)",
    )
    parser.add_argument(
        "--references",
        type=Path,
        help="a folder keeping the exact walk's frames between runs (see reference_walk)",
    )
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds: expected at least 1, got {args.rounds}")
    saved = json.loads(args.before.read_text(encoding="utf-8")) if args.before else []
    before = [row for row in saved if "scene" in row]
    frame = Frame(create_context())
    earlier: list[list[dict[str, Any]]] = []  # this table's GL rows of the rounds before the last
    if args.against:
        befores = []
        for round_ in range(args.rounds):
            befores.append(
                against_rows(
                    args.against, args.size, args.scenes, args.frames, args.references, args.levels
                )
            )
            if round_ < args.rounds - 1:
                print(f"this table's GL rows, round {round_ + 1} of {args.rounds}:", flush=True)
                earlier.append(
                    [
                        row
                        for name in args.scenes
                        for row in table_rows(
                            frame, None, name, args.size, ["gl"], args.frames, None,
                            args.references, tuple(args.levels),
                        )
                    ]
                )  # fmt: skip
        before = medians(befores)
    print(f"GL: {renderer_string(frame.ctx)}")
    rows: list[dict[str, Any]] = []
    with ExitStack() as stack:
        chromium = None
        if "browser" in args.backends:
            from browser import Chromium  # bench/browser.py, beside this file

            chromium = stack.enter_context(Chromium())
        for name in args.scenes:
            rows += table_rows(
                frame,
                chromium,
                name,
                args.size,
                args.backends,
                args.frames,
                args.crops,
                args.references,
                tuple(args.levels),
                args.passes,
            )
            shown = len(args.levels) * (2 if "browser" in args.backends else 1)
            print_table(rows[-shown:], before)
    if earlier:
        gl = [row for row in rows if row["backend"].startswith("gl-")]
        middle = {_key(row): row for row in medians([*earlier, gl])}
        rows = [middle.get(_key(row), row) for row in rows]
        print(f"\nmedians of {args.rounds} rounds (B, T and rho; the browser rows: the last)")
    print()
    print_table(rows, before)
    print_passes(rows)
    rest = rest_rows(frame, args.rest_size, args.references) if args.rest_size else []
    if rest:
        print_rest(rest, args.rest_size)
    if args.json:
        out = [*rows, *({"rest": row, "size": args.rest_size} for row in rest)]
        args.json.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
