"""``mock3d shapemap BUILDER INPUT... --out OUT.png [params]``, run in process."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.cli import main
from server.cli_shapemap import option_value
from server.scene.builders.base import as_rgba
from server.scene.builders.registry import BUILDERS
from server.scene.fields import disk_alpha
from server.scene.shapemap import decode_shape_map, encode_shape_map
from server.storage.codecs import read_image_file, write_png_file

SIZE = 40


@pytest.fixture
def bump_png(tmp_path: Path) -> Path:
    """A 16-bit grey height map: a smooth bump, 0 at the border."""
    y, x = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    r2 = ((x - SIZE / 2) ** 2 + (y - SIZE / 2) ** 2) / (0.35 * SIZE) ** 2
    path = tmp_path / "bump.png"
    write_png_file(path, np.rint(np.clip(1.0 - r2, 0.0, 1.0) ** 2 * 65535).astype(np.uint16))
    return path


@pytest.fixture
def silhouette_png(tmp_path: Path) -> Path:
    alpha = disk_alpha(SIZE, SIZE, (SIZE / 2, SIZE / 2), 0.4 * SIZE)
    rgba = np.concatenate([np.full((SIZE, SIZE, 3), 0.5), alpha[..., None]], axis=2)
    path = tmp_path / "art.png"
    write_png_file(path, np.rint(rgba * 255).astype(np.uint8))
    return path


def _last_error(capsys: pytest.CaptureFixture[str]) -> str:
    lines = capsys.readouterr().err.splitlines()
    assert lines and lines[-1].startswith("mock3d: error: "), lines
    return lines[-1]


def test_option_values() -> None:
    assert option_value("1.5") == "1.5"
    assert option_value("0,1,0") == [0.0, 1.0, 0.0]
    assert option_value("1,0,1 0,1,1 -1,0,1") == [
        [1.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [-1.0, 0.0, 1.0],
    ]
    assert option_value('{"a": 1}') == {"a": 1}


def test_height_writes_what_the_builder_builds(
    bump_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "shape.png"
    assert main(["shapemap", "height", str(bump_png), "--out", str(out), "--strength", "5"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    builder = BUILDERS["height"]
    built = builder.build(
        [as_rgba(read_image_file(bump_png))], builder.params.model_validate({"strength": 5.0})
    ).shape
    expected = encode_shape_map(built.field, built.thickness, built.alpha, bits=16)
    np.testing.assert_array_equal(read_image_file(out), expected)


def test_inflate_reports_progress_and_keeps_the_size(
    silhouette_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "shape.png"
    assert main(["shapemap", "inflate", str(silhouette_png), "--out", str(out)]) == 0
    assert "mock3d: inflate:" in capsys.readouterr().err
    shape = decode_shape_map(read_image_file(out))
    assert shape.shape == (SIZE, SIZE)
    assert np.all(shape.alpha[read_image_file(silhouette_png)[..., 3] == 0] == 0.0)


def test_a_bad_parameter_names_its_option(
    bump_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "shape.png"
    status = main(["shapemap", "height", str(bump_png), "--out", str(out), "--strength", "-2"])
    assert status == 2
    assert "--strength" in _last_error(capsys)
    assert not out.exists()


def test_too_few_photos_name_the_count(
    silhouette_png: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["shapemap", "photometric", str(silhouette_png), str(silhouette_png)]
    args += ["--out", str(tmp_path / "s.png"), "--light-dirs", "1,0,1 0,1,1"]
    assert main(args) == 2
    assert "at least 3" in _last_error(capsys)


def test_a_missing_input_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.png"
    assert main(["shapemap", "height", str(missing), "--out", str(tmp_path / "s.png")]) == 2
    assert str(missing) in _last_error(capsys)


def test_every_builder_has_a_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    for name in BUILDERS:
        assert main(["shapemap", name, "--help"]) == 0
        help_text = capsys.readouterr().out
        for field in BUILDERS[name].params.model_fields:
            assert "--" + field.replace("_", "-") in help_text, (name, field)


def test_mesh_renders_a_sphere_into_a_disk(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import trimesh

    model = tmp_path / "sphere.glb"
    model.write_bytes(trimesh.creation.icosphere(subdivisions=4).export(file_type="glb"))
    out = tmp_path / "shape.png"
    assert main(["shapemap", "mesh", str(model), "--out", str(out), "--width-px", "48"]) == 0
    shape = decode_shape_map(read_image_file(out))
    assert shape.shape == (48, 48)
    centre = shape.field[24, 24]
    assert np.hypot(*centre) < 0.1 and shape.alpha[24, 24] == 1.0 and shape.alpha[0, 0] == 0.0


def test_mesh_refuses_garbage_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "bad.obj"
    model.write_bytes(b"this is not a mesh")
    assert main(["shapemap", "mesh", str(model), "--out", str(tmp_path / "s.png")]) == 2
    assert str(model) in _last_error(capsys)
