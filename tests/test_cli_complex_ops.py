"""``mock3d complex OPERATION … --out OUT.json``, run in process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main
from server.scene.complex import from_json
from server.scene.complex_ops import edge_faces, euler_characteristic


def _grid(tmp_path: Path) -> Path:
    out = tmp_path / "grid.json"
    argv = ["complex", "grid", "--x", "0", "--y", "0", "--width", "30", "--height", "30"]
    assert main([*argv, "--cols", "3", "--rows", "3", "--out", str(out)]) == 0
    return out


def test_grid_then_split_edge(tmp_path: Path) -> None:
    """A created grid feeds split-edge: a column of 3 faces split, 12 faces, χ = 1."""
    out = tmp_path / "split.json"
    assert (
        main(["complex", "split-edge", str(_grid(tmp_path)), "--edge", "0", "--out", str(out)]) == 0
    )
    result = from_json(out.read_text())
    assert len(result.faces) == 12 and euler_characteristic(result) == 1


@pytest.mark.parametrize(
    ("verb", "args", "faces", "chi"),
    [
        ("split-face", ["--face", "4", "--direction", "1"], 10, 1),
        ("insert-quad", ["--edge", "0", "--distance", "5"], 10, 1),
        ("remove-quad", ["--face", "4"], 8, 0),
        ("extrude", ["--faces", "4", "--offset", "0,0,5"], 13, 1),
        ("wrinkle", ["--faces", "0,1,2,3,4", "--amplitude", "2", "--waves", "1"], 9, 1),
        ("insert-handle", ["--edge", "4", "--offset", "0,-5,3"], 10, 1),
        ("move-points", ["--move", "0:_,_,3"], 9, 1),
    ],
)
def test_operations_write_their_result(
    tmp_path: Path, verb: str, args: list[str], faces: int, chi: int
) -> None:
    """Each verb writes a valid complex with the expected face count and χ."""
    out = tmp_path / "out.json"
    assert main(["complex", verb, str(_grid(tmp_path)), *args, "--out", str(out)]) == 0
    result = from_json(out.read_text())
    assert len(result.faces) == faces and euler_characteristic(result) == chi


def test_thicken_reads_a_graph(tmp_path: Path) -> None:
    """thicken takes a graph file, not a complex: a Y gives 6 faces, χ = 1."""
    graph = tmp_path / "graph.json"
    graph.write_text(
        json.dumps(
            {"points": [[0, 0], [10, 0], [20, 5], [10, -10]], "edges": [[0, 1], [1, 2], [1, 3]]}
        )
    )
    out = tmp_path / "out.json"
    assert main(["complex", "thicken", str(graph), "--width", "2", "--out", str(out)]) == 0
    result = from_json(out.read_text())
    assert len(result.faces) == 6 and euler_characteristic(result) == 1
    assert max(len(v) for v in edge_faces(result).values()) == 2


def test_an_operation_error_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """insert-handle on a boundary edge: exit 2, one line naming the edge."""
    source = _grid(tmp_path)
    capsys.readouterr()
    out = tmp_path / "out.json"
    assert (
        main(
            [
                "complex",
                "insert-handle",
                str(source),
                "--edge",
                "0",
                "--offset",
                "0,1,0",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mock3d: error: edge 0 has 1 face")
    assert not out.exists()


def test_an_invalid_complex_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A file that is not a 2-complex: exit 2, one line."""
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    assert (
        main(["complex", "remove-quad", str(bad), "--face", "0", "--out", str(tmp_path / "o.json")])
        == 2
    )
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mock3d: error: not a 2-complex")
