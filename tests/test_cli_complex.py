"""``mock3d complex rasterize``, run in process."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from server.cli import main
from server.scene.complex import from_json
from server.scene.complex_raster import rasterize
from server.scene.geometry import layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.model import DirectionalLight, Layer, Material
from server.scene.shapemap import decode_shape_map
from server.storage.codecs import read_image_file

DOCS = Path(__file__).resolve().parents[1] / "docs" / "complex.md"


def _patch(z: float = 0.0) -> dict[str, Any]:
    """A square [8, 40]² with straight edges; the right side raised by z."""
    points = [[8, 8, 0], [40, 8, z], [40, 40, z], [8, 40, 0]]
    edges = []
    for k in range(4):
        a, b = np.array(points[k], float), np.array(points[(k + 1) % 4], float)
        points += [list((2 * a + b) / 3), list((a + 2 * b) / 3)]
        edges.append({"points": [k, len(points) - 2, len(points) - 1, (k + 1) % 4]})
    corners = [{"vector": [0.3, -0.2], "thickness": 0.5}] * 4
    return {
        "format": "mock3d-complex",
        "version": 1,
        "points": [[float(c) for c in p] for p in points],
        "edges": edges,
        "faces": [{"edges": [0, 1, 2, 3], "corners": corners}],
    }


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_rasterize_writes_the_shape_and_a_depth_that_renders_the_patch_z(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "patch.json"
    source.write_text(json.dumps(_patch(z=16.0)))
    shape_png, depth_png = tmp_path / "shape.png", tmp_path / "depth.png"
    argv = ["complex", "rasterize", str(source), "--size", "48,48", "--out", str(shape_png)]
    assert main([*argv, "--depth-out", str(depth_png)]) == 0
    assert "wrote" in capsys.readouterr().out
    shape, depth = read_image_file(shape_png), read_image_file(depth_png)
    assert shape.dtype == np.uint16 and shape.shape == (48, 48, 4)
    assert depth.dtype == np.uint16 and depth.shape == (48, 48)
    want, _ = rasterize(from_json(_patch(z=16.0)), 48, 48)
    decoded = decode_shape_map(shape)
    assert_allclose(decoded.field, decode_shape_map(want).field, atol=1e-4)
    assert_array_equal(decoded.alpha, want[..., 3])
    # a layer with both channels: F0 = z(p) − z(p0) along rays running in +x
    layer = Layer(id="a", channels={"shape": "s", "depth": "d"})
    geometry = layer_geometry(layer, {"s": shape, "d": depth})
    flat = layer_geometry(Layer(id="b", channels={"shape": "s"}), {"s": shape})
    light = DirectionalLight(direction=(-1.0, 0.0, 1.0))
    with_depth = layer_heights(geometry, Material(), light, 48, 48)
    without = layer_heights(flat, Material(), light, 48, 48)
    x, _ = canvas_grid(48, 48)
    inside = with_depth.domain
    want_z = 16.0 * (x - 8.5) / 32.0  # the channel is clamped from the outermost pixel centre
    assert_allclose((with_depth.f0 - without.f0)[inside], want_z[inside], atol=0.01)


def test_docs_example_rasterizes(tmp_path: Path) -> None:
    text = DOCS.read_text(encoding="utf-8")
    example = text.split("```json", 1)[1].split("```", 1)[0]
    source = tmp_path / "example.json"
    source.write_text(example)
    out = tmp_path / "shape.png"
    assert main(["complex", "rasterize", str(source), "--size", "64,64", "--out", str(out)]) == 0
    assert read_image_file(out)[..., 3].max() == 65535


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"size": "48x48"}, "--size '48x48': expected W,H"),
        ({"size": "0,10"}, "--size '0,10': each side must be in [1, 16384]"),
        ({"faces": [{"edges": [0, 1, 2, 9]}]}, "faces[0].edges[3]: edge 9 does not exist"),
        ({"text": "{not json"}, "not JSON"),
        ({"missing": True}, "cannot read"),
    ],
)
def test_rasterize_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict[str, Any], words: str
) -> None:
    data = _patch()
    if "faces" in change:
        data["faces"] = change["faces"]
    source = tmp_path / "patch.json"
    if not change.get("missing"):
        source.write_text(change.get("text", json.dumps(data)))
    out = tmp_path / "shape.png"
    size = change.get("size", "48,48")
    assert main(["complex", "rasterize", str(source), "--size", size, "--out", str(out)]) == 2
    line = _error(capsys)
    assert line.startswith("mock3d: error: ") and words in line, line
    assert not out.exists()


def test_a_depth_range_beyond_the_channel_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = tmp_path / "patch.json"
    source.write_text(json.dumps(_patch(z=-200.0)))
    out, depth = tmp_path / "shape.png", tmp_path / "depth.png"
    argv = ["complex", "rasterize", str(source), "--size", "48,48", "--out", str(out)]
    assert main([*argv, "--depth-out", str(depth)]) == 2
    assert "more than the depth channel holds (D = max(W, H) = 48 px)" in _error(capsys)
    assert not out.exists() and not depth.exists()
