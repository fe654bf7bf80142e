"""The ``mock3d`` command line, run in process (and once as ``python -m server.cli``)."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from server.cli import build_parser, main, run_serve
from server.scene.fields import dome_shape
from server.scene.model import Canvas, Document, Layer, PointLight, RenderSettings
from server.storage.bundle import write_bundle
from server.storage.codecs import read_image_file, write_png_file

SIZE = 48
RADIUS = 18.0
LOW_LIGHT = "point:-20,24,4"


def _quantised(image: np.ndarray) -> np.ndarray:
    return np.rint(image * 255.0).astype(np.uint8)


@pytest.fixture
def dome_png(tmp_path: Path) -> Path:
    """A 48×48 8-bit dome shape map of radius 18, centred."""
    path = tmp_path / "dome.png"
    write_png_file(path, _quantised(dome_shape(SIZE, SIZE, RADIUS)))
    return path


@pytest.fixture
def dome_bundle(tmp_path: Path) -> Path:
    """A 48×48 document with one dome layer lit from the top left (AO off, for speed)."""
    document = Document(
        id="dome",
        canvas=Canvas(width=SIZE, height=SIZE),
        lights=[PointLight(position=(4.0, 4.0, 30.0))],
        render=RenderSettings(ao="off"),
        layers=[Layer(id="dome", channels={"shape": "dome"})],
    )
    path = tmp_path / "dome.mock3d"
    write_bundle(path, document, {"dome": _quantised(dome_shape(SIZE, SIZE, RADIUS))})
    return path


def _error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The single stderr line of a failed command (asserts there is exactly one)."""
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("mock3d: error: "), lines[0]
    return lines[0]


def _heights(dome_png: Path, out: Path, *options: str) -> dict[str, np.ndarray]:
    assert main(["heights", str(dome_png), "--out", str(out), *options]) == 0
    with np.load(out) as data:
        return {name: data[name] for name in data.files}


def test_heights_dome_centre_is_half_the_radius(dome_png: Path, tmp_path: Path) -> None:
    """F0 at the dome's centre is R/2 (the disk oracle) within 0.5 px."""
    arrays = _heights(dome_png, tmp_path / "h.npz", "--light", "point:40,10,30")
    centre = SIZE // 2 - 1  # pixel centre (23.5, 23.5), 0.7 px from the dome centre
    assert abs(arrays["F0"][centre, centre] - RADIUS / 2) < 0.5


def test_heights_reads_16_bit_shape_maps(tmp_path: Path) -> None:
    """A 16-bit PNG shape map gives the dome as well (and a tighter one than 8 bits)."""
    path = tmp_path / "dome16.png"
    write_png_file(path, np.rint(dome_shape(SIZE, SIZE, RADIUS) * 65535.0).astype(np.uint16))
    arrays = _heights(path, tmp_path / "h.npz", "--light", "point:40,10,30")
    x, y = np.meshgrid(np.arange(SIZE) + 0.5, np.arange(SIZE) + 0.5)
    rho2 = (x - SIZE / 2) ** 2 + (y - SIZE / 2) ** 2
    inner = rho2 < (RADIUS - 2.0) ** 2
    error = np.abs(arrays["F0"] - (RADIUS**2 - rho2) / (2 * RADIUS))[inner]
    assert error.max() < 0.25


def test_heights_arrays_are_float32_of_image_shape(dome_png: Path, tmp_path: Path) -> None:
    """F0, F1, lit and domain are float32 arrays of the image's (rows, cols)."""
    arrays = _heights(dome_png, tmp_path / "h.npz", "--light", "dir:1,0,1")
    assert sorted(arrays) == ["F0", "F1", "domain", "lit"]
    for values in arrays.values():
        assert values.dtype == np.float32
        assert values.shape == (SIZE, SIZE)


def test_heights_nan_outside_coverage(dome_png: Path, tmp_path: Path) -> None:
    """F0, F1 and lit are NaN exactly where alpha is 0; domain is 0 or 1 and 0 there."""
    arrays = _heights(dome_png, tmp_path / "h.npz", "--light", "point:40,10,30")
    alpha = read_image_file(dome_png)[..., 3]
    for name in ("F0", "F1", "lit"):
        np.testing.assert_array_equal(np.isnan(arrays[name]), alpha == 0)
    assert set(np.unique(arrays["domain"])) == {0.0, 1.0}
    assert np.all(arrays["domain"][alpha == 0] == 0.0)


def test_heights_low_light_casts_self_shadow(dome_png: Path, tmp_path: Path) -> None:
    """A light low beside the dome leaves both lit and shadowed pixels on it."""
    arrays = _heights(dome_png, tmp_path / "h.npz", "--light", LOW_LIGHT)
    lit = arrays["lit"][arrays["domain"] == 1.0]
    assert np.any(lit == 1.0)
    assert np.any(lit == 0.0)


def test_heights_s2_scales_the_back_surface(dome_png: Path, tmp_path: Path) -> None:
    """--s2 0 puts the back surface on the front one (F1 == F0)."""
    arrays = _heights(dome_png, tmp_path / "h.npz", "--light", "dir:0,1,1", "--s2", "0")
    covered = ~np.isnan(arrays["F0"])
    np.testing.assert_array_equal(arrays["F1"][covered], arrays["F0"][covered])


def test_heights_prints_where_it_wrote(
    dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One stdout line names the output file."""
    out = tmp_path / "h.npz"
    _heights(dome_png, out, "--light", "point:40,10,30")
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and str(out) in lines[0]


def test_render_writes_rgba_png_of_canvas_size(dome_bundle: Path, tmp_path: Path) -> None:
    """render writes an 8-bit RGBA PNG of the canvas size."""
    out = tmp_path / "doc.png"
    assert main(["render", str(dome_bundle), "--out", str(out)]) == 0
    image = read_image_file(out)
    assert image.dtype == np.uint8
    assert image.shape == (SIZE, SIZE, 4)


def test_render_light_override_changes_output(dome_bundle: Path, tmp_path: Path) -> None:
    """--light replaces the document's light, so the picture changes."""
    own, other = tmp_path / "own.png", tmp_path / "other.png"
    assert main(["render", str(dome_bundle), "--out", str(own)]) == 0
    args = ["render", str(dome_bundle), "--light", "point:44,44,30", "--out", str(other)]
    assert main(args) == 0
    assert not np.array_equal(read_image_file(own), read_image_file(other))


def test_render_prints_path_and_time(
    dome_bundle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One stdout line names the PNG and the render time in seconds."""
    out = tmp_path / "doc.png"
    assert main(["render", str(dome_bundle), "--out", str(out), "--backend", "numpy"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and lines[0].endswith(" s)")


def test_demo_then_render_round_trip(tmp_path: Path) -> None:
    """demo writes a bundle that render reads and renders at the demo's size."""
    bundle, out = tmp_path / "demo.mock3d", tmp_path / "demo.png"
    assert main(["demo", "--out", str(bundle), "--size", "32"]) == 0
    assert main(["render", str(bundle), "--out", str(out)]) == 0
    assert read_image_file(out).shape == (32, 32, 4)


def test_start_is_serve() -> None:
    """start parses to the serve command with the same options (what run.sh used to start)."""
    parser = build_parser()
    options = ["--port", "0", "--data-dir", "d", "--demo-size", "32"]
    serve, start = parser.parse_args(["serve", *options]), parser.parse_args(["start", *options])
    assert start.handler is serve.handler is run_serve
    assert (start.port, start.data_dir, start.demo_size) == (0, Path("d"), 32)


def test_serve_bad_demo_size_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """serve refuses a demo size out of range before binding or writing anything."""
    folder = tmp_path / "data"
    assert main(["serve", "--data-dir", str(folder), "--demo-size", "8", "--port", "0"]) == 2
    assert "--demo-size" in _error_line(capsys)
    assert not folder.exists()


@pytest.mark.parametrize("workers", ["0", "-3", "65"])
def test_serve_bad_workers_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], workers: str
) -> None:
    """serve --workers outside 1..64 is refused, naming the option, before anything is made."""
    folder = tmp_path / "data"
    assert main(["serve", "--data-dir", str(folder), "--workers", workers, "--port", "0"]) == 2
    assert f"--workers: must be from 1 to 64 (got {workers})" in _error_line(capsys)
    assert not folder.exists()


@pytest.mark.parametrize(
    ("variable", "value"),
    [
        ("MOCK3D_RENDER_WORKERS", "0"),
        ("MOCK3D_RENDER_QUEUE", "-1"),
        ("MOCK3D_MEMORY_BUDGET_BYTES", "1000"),
        ("MOCK3D_MAX_DOCUMENTS_PER_TOKEN", "0"),
        ("MOCK3D_MAX_LAYERS", "65"),
        ("MOCK3D_REQUEST_TIMEOUT_S", "0"),
    ],
)
def test_serve_bad_limit_is_one_error_line_naming_it(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    variable: str,
    value: str,
) -> None:
    """A limit out of range in the environment is refused, naming the variable, before
    anything is made."""
    monkeypatch.setenv(variable, value)
    folder = tmp_path / "data"
    assert main(["serve", "--data-dir", str(folder), "--port", "0"]) == 2
    assert f"{variable}:" in _error_line(capsys)
    assert not folder.exists()


def test_serve_malformed_database_url_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A MOCK3D_DATABASE_URL that is no PostgreSQL URL is refused, naming the variable and
    the problem, never echoing the URL (it may hold a password)."""
    monkeypatch.setenv("MOCK3D_DATABASE_URL", "mysql://admin:hunter2@db.example/mock3d")
    folder = tmp_path / "data"
    assert main(["serve", "--data-dir", str(folder), "--port", "0"]) == 2
    line = _error_line(capsys)
    assert "MOCK3D_DATABASE_URL: must start with postgresql://" in line
    assert "hunter2" not in line and not folder.exists()


def test_serve_unreachable_database_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A PostgreSQL URL nothing answers on stops serve before it listens, naming the
    database and why, not the password."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))  # bound, not listening: connections are refused
        port = sock.getsockname()[1]
        url = f"postgresql://mock3d:hunter2@127.0.0.1:{port}/mock3d"
        monkeypatch.setenv("MOCK3D_DATABASE_URL", url)
        folder = tmp_path / "data"
        assert main(["serve", "--data-dir", str(folder), "--port", "0"]) == 2
    line = _error_line(capsys)
    assert f"cannot use PostgreSQL at 127.0.0.1:{port}, database 'mock3d'" in line
    assert "refused" in line and "hunter2" not in line and not folder.exists()


def test_module_help_runs_as_a_subprocess() -> None:
    """`python -m server.cli --help` exits 0 and lists the commands."""
    result = subprocess.run(
        [sys.executable, "-m", "server.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    for command in ("render", "heights", "demo", "serve", "start"):
        assert command in result.stdout


def test_usage_error_returns_2(capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown command is argparse's usage error: status 2, no traceback."""
    assert main(["paint"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_heights_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing shape image is one error line naming the path."""
    missing = tmp_path / "missing.png"
    args = ["heights", str(missing), "--light", LOW_LIGHT, "--out", str(tmp_path / "h.npz")]
    assert main(args) == 2
    assert str(missing) in _error_line(capsys)


def test_render_missing_bundle(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing bundle is one error line naming the path."""
    missing = tmp_path / "missing.mock3d"
    assert main(["render", str(missing), "--out", str(tmp_path / "o.png")]) == 2
    assert str(missing) in _error_line(capsys)


def test_heights_text_file_is_not_an_image(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A text file given as the shape image is one error line naming it."""
    text = tmp_path / "notes.txt"
    text.write_text("not an image\n")
    args = ["heights", str(text), "--light", LOW_LIGHT, "--out", str(tmp_path / "h.npz")]
    assert main(args) == 2
    assert str(text) in _error_line(capsys)


def test_render_png_is_not_a_bundle(
    dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A PNG given as the document is one error line naming it."""
    assert main(["render", str(dome_png), "--out", str(tmp_path / "o.png")]) == 2
    line = _error_line(capsys)
    assert str(dome_png) in line and "bundle" in line


def test_render_unwritable_output(
    dome_bundle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An output in a missing folder is one error line naming the output path."""
    out = tmp_path / "no-such-folder" / "o.png"
    assert main(["render", str(dome_bundle), "--out", str(out)]) == 2
    assert str(out) in _error_line(capsys)


def test_render_missing_shader_names_the_shader(
    dome_bundle: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A file the renderer cannot read (a shader) is named in the error, not the document."""
    shader = tmp_path / "web" / "shaders" / "programs.json"

    def missing_shaders(*args: object, **kwargs: object) -> None:
        shader.read_text()  # what server.render.shaders does when the folder is not there

    monkeypatch.setattr("server.cli.render_with", missing_shaders)
    assert main(["render", str(dome_bundle), "--out", str(tmp_path / "o.png")]) == 2
    line = _error_line(capsys)
    assert f"cannot read {shader}: " in line and str(dome_bundle) not in line


@pytest.mark.parametrize(
    "spec", ["pont:1,2,3", "point:1,2", "point:a,b,c", "point:1,2,nan", "dir:0,0,-1", "dir:0,0,0"]
)
def test_bad_light_spec(
    spec: str, dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A malformed or invalid light is one error line quoting the spec."""
    args = ["heights", str(dome_png), "--light", spec, "--out", str(tmp_path / "h.npz")]
    assert main(args) == 2
    assert f"--light {spec!r}" in _error_line(capsys)


def test_bad_light_spec_names_the_syntax(
    dome_bundle: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A light of unknown kind on render gets the expected syntax in the message."""
    args = ["render", str(dome_bundle), "--light", "pont:1,2,3", "--out", str(tmp_path / "o.png")]
    assert main(args) == 2
    assert _error_line(capsys) == (
        "mock3d: error: --light 'pont:1,2,3': expected point:X,Y,Z or dir:WX,WY,WZ"
    )


def test_heights_out_of_range_parameter(
    dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--s2 -1 is refused by the material model, and the message names s2."""
    args = ["heights", str(dome_png), "--light", LOW_LIGHT, "--out", str(tmp_path / "h.npz")]
    assert main([*args, "--s2", "-1"]) == 2
    assert "s2" in _error_line(capsys)
    assert not (tmp_path / "h.npz").exists()


def test_heights_bad_step_names_the_option(
    dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--step 0 is refused by the render settings, and the message names --step."""
    args = ["heights", str(dome_png), "--light", LOW_LIGHT, "--out", str(tmp_path / "h.npz")]
    assert main([*args, "--step", "0"]) == 2
    assert "--step" in _error_line(capsys)


def test_heights_two_lights(
    dome_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """heights takes exactly one --light."""
    args = ["heights", str(dome_png), "--light", LOW_LIGHT, "--light", "dir:1,0,1"]
    assert main([*args, "--out", str(tmp_path / "h.npz")]) == 2
    assert "--light" in _error_line(capsys)


def test_demo_size_too_small(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A demo size the builder refuses is one error line naming --size."""
    assert main(["demo", "--out", str(tmp_path / "d.mock3d"), "--size", "4"]) == 2
    assert "--size" in _error_line(capsys)


def test_heights_grey_image_is_not_a_shape_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A grey image has no field channels: one error line naming the file."""
    grey = tmp_path / "grey.png"
    write_png_file(grey, np.zeros((4, 4), dtype=np.uint8))
    args = ["heights", str(grey), "--light", LOW_LIGHT, "--out", str(tmp_path / "h.npz")]
    assert main(args) == 2
    assert str(grey) in _error_line(capsys)
