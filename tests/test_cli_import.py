"""``mock3d import FILE --out DOC.mock3d``: a layered file as a bundle."""

from __future__ import annotations

import numpy as np
import pytest

from server.cli import main
from server.storage.bundle import read_bundle
from tests.layered_files import CANVAS, ora_bytes, paintings, psd_bytes


@pytest.mark.parametrize(("make", "suffix"), [(psd_bytes, ".psd"), (ora_bytes, ".ora")])
def test_import_writes_a_bundle_of_the_files_layers(make, suffix, tmp_path, capsys):
    """The bundle has the file's canvas and visible layers, in order, at their offsets."""
    source = tmp_path / f"my drawing{suffix}"
    source.write_bytes(make(paintings()))
    out = tmp_path / "doc.mock3d"
    assert main(["import", str(source), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out} (3 layers, {CANVAS[0]}×{CANVAS[1]})"
    document, images = read_bundle(out)
    assert (document.canvas.width, document.canvas.height) == CANVAS
    assert document.id == "my-drawing" and document.title == "my drawing"
    visible = [layer for layer in paintings() if layer.visible]
    assert [layer.name for layer in document.layers] == [p.name for p in visible]
    for layer, painted in zip(document.layers, visible, strict=True):
        assert (layer.placement.x, layer.placement.y) == (painted.x, painted.y)
        np.testing.assert_array_equal(images[layer.channels["albedo"]], painted.pixels)
        assert images[layer.channels["shape"]].dtype == np.uint16


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\x89PNG\r\n\x1a\n not layered", "not a PSD or OpenRaster file"),
        (psd_bytes(hidden_group=False), "no pixel layer"),
    ],
    ids=["png", "empty-psd"],
)
def test_import_errors_are_one_line_naming_the_file(data, message, tmp_path, capsys):
    """A file that cannot be imported is exit status 2 and one error line; nothing is written."""
    source = tmp_path / "in.psd"
    source.write_bytes(data)
    out = tmp_path / "doc.mock3d"
    assert main(["import", str(source), "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith(f"mock3d: error: {source}")
    assert message in error and not out.exists()


def test_import_names_a_missing_file(tmp_path, capsys):
    """A missing input names the file."""
    missing = tmp_path / "missing.psd"
    assert main(["import", str(missing), "--out", str(tmp_path / "o.mock3d")]) == 2
    assert f"cannot read {missing}" in capsys.readouterr().err
