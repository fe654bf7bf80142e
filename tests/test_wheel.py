"""The wheel carries the viewer, the shaders and the npm modules, and works installed.

The slow test builds the wheel from a copy of this checkout (so that no ``build/`` folder is
left here and nothing stale from an earlier build gets in), installs it with its
dependencies into a fresh venv outside the checkout (pip's configured index), and runs
``mock3d`` from another folder: demo, GL render, and the web service on a loopback port.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
import time
import venv
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import httpx2
import pytest

from tools.wheel_web import copy_assets

ROOT = Path(__file__).resolve().parents[1]
DEMO_PX = 48
STEP_S = 300  # the bound on each step: the build, the install, one command
SKIPPED_AT_TOP = {".git", ".venv", "node_modules", "build", "dist", "data", "out"}
SKIPPED = {"__pycache__", ".pytest_cache", ".ruff_cache", ".mypy_cache"}
SHARE_URL = re.compile(r"demo document \((?:created|existing)\): (http://127\.0\.0\.1:\d+)(/d/\S+)")


def _ignored(folder: str, names: list[str]) -> set[str]:
    top = Path(folder) == ROOT
    return {
        name
        for name in names
        if name in SKIPPED or name.endswith(".egg-info") or (top and name in SKIPPED_AT_TOP)
    }


def _environment() -> dict[str, str]:
    """This environment without anything that would point Python or mock3d at the checkout."""
    return {
        key: value
        for key, value in os.environ.items()
        if key not in {"PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME"} and not key.startswith("MOCK3D_")
    }


def _run(command: Sequence[str | Path], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(part) for part in command],
        cwd=cwd,
        env=_environment(),
        capture_output=True,
        text=True,
        timeout=STEP_S,
        check=False,
    )


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", path
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_copy_assets_takes_the_viewer_and_only_runtime_modules(tmp_path: Path) -> None:
    """The build step copies web/ less web/tests, and only the runtime npm modules."""
    files = {p.relative_to(tmp_path).as_posix() for p in copy_assets(ROOT, tmp_path)}
    assert {"web/importmap.json", "web/shaders/programs.json", "package.json"} <= files
    assert not any(name.startswith("web/tests/") for name in files)
    for entry in ("fast-png/lib/index.js", "fflate/esm/browser.js", "iobuffer/lib/iobuffer.js"):
        assert f"node_modules/{entry}" in files
    for name in ("fast-png", "fflate", "iobuffer"):
        assert f"node_modules/{name}/LICENSE" in files
    vendored = {name.split("/")[1] for name in files if name.startswith("node_modules/")}
    assert vendored == {"fast-png", "fflate", "iobuffer"}  # no typescript, no @types
    assert not any(name.endswith((".ts", ".map", ".cjs")) for name in files)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from a copy of this checkout (pip wheel --no-deps)."""
    if not (ROOT / "node_modules" / "fast-png").is_dir():
        pytest.fail("node_modules is not installed: run scripts/setup.sh (npm ci)")
    base = tmp_path_factory.mktemp("wheel")
    source = base / "source"
    shutil.copytree(ROOT, source, ignore=_ignored, symlinks=True)
    (source / "node_modules").symlink_to(ROOT / "node_modules")
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", base, source], base)
    assert built.returncode == 0, built.stderr[-3000:]
    (path,) = base.glob("mock3d-*.whl")
    return path


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv outside the checkout with the wheel and its dependencies; its bin/."""
    home = tmp_path_factory.mktemp("venv") / "venv"
    venv.create(home, with_pip=True)
    pip = [home / "bin" / "python", "-m", "pip", "install", "--quiet", wheel]
    done = _run(pip, home.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    return home / "bin"


@pytest.fixture
def served(installed: Path, tmp_path: Path) -> Iterator[tuple[str, str]]:
    """``mock3d serve --port 0`` of the installed wheel, run from a folder of its own: the
    base URL and the share page path it prints."""
    log = tmp_path / "serve.log"
    env = {**_environment(), "MOCK3D_DEMO_SIZE": "32", "PYTHONUNBUFFERED": "1"}
    command = [installed / "mock3d", "serve", "--port", "0", "--data-dir", tmp_path / "data"]
    with log.open("wb") as output:
        process = subprocess.Popen(
            [str(part) for part in command],
            cwd=tmp_path,
            env=env,
            stdout=output,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 60
        match = None
        while match is None and time.monotonic() < deadline and process.poll() is None:
            match = SHARE_URL.search(log.read_text(errors="replace"))
            time.sleep(0.05)
        assert match is not None, log.read_text(errors="replace")
        yield match.group(1), match.group(2)
    finally:
        process.terminate()
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(15)


@pytest.mark.slow
def test_wheel_carries_the_viewer_shaders_and_modules(wheel: Path) -> None:
    """The wheel holds server/_web: web/ (shaders too, no tests) and the vendor modules."""
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    web = "server/_web/"
    assert {f"{web}web/importmap.json", f"{web}web/shaders/programs.json"} <= names
    assert f"{web}node_modules/fflate/esm/browser.js" in names
    assert f"{web}node_modules/fast-png/LICENSE" in names
    assert not any(name.startswith(f"{web}web/tests/") for name in names)
    assert not any("typescript" in name for name in names)


@pytest.mark.slow
def test_installed_wheel_renders_the_demo_on_gl(installed: Path, tmp_path: Path) -> None:
    """From another folder, the installed mock3d writes the demo and renders it with GLSL."""
    made = _run(
        [installed / "mock3d", "demo", "--size", str(DEMO_PX), "--out", "demo.mock3d"], tmp_path
    )
    assert made.returncode == 0, made.stderr
    rendered = _run(
        [installed / "mock3d", "render", "demo.mock3d", "--backend", "gl", "--out", "demo.png"],
        tmp_path,
    )
    if rendered.returncode != 0 and "--backend gl: " in rendered.stderr:
        # CI installs Mesa's EGL (scripts/system-deps.sh): missing there is a failure
        if os.environ.get("CI"):
            pytest.fail(f"no headless OpenGL in CI: {rendered.stderr.strip()}")
        pytest.skip(f"no headless OpenGL here: {rendered.stderr.strip()}")
    assert rendered.returncode == 0, rendered.stderr
    assert _png_size(tmp_path / "demo.png") == (DEMO_PX, DEMO_PX)


@pytest.mark.slow
def test_installed_wheel_serves_viewer_modules_and_shaders(
    installed: Path, served: tuple[str, str]
) -> None:
    """The installed service answers the share page, a viewer file, a vendor module and
    the shaders, with their content types."""
    base, share = served
    site = next((installed.parent / "lib").glob("python3*/site-packages"))
    modules = sorted((site / "server" / "_web" / "web").glob("*/*.js"))
    viewer = [m.relative_to(site / "server" / "_web" / "web").as_posix() for m in modules]
    expected = {
        share: "text/html; charset=utf-8",
        "/static/importmap.json": "application/json",
        **{f"/static/{name}": "text/javascript; charset=utf-8" for name in viewer[:1]},
        "/static/vendor/fflate/esm/browser.js": "text/javascript; charset=utf-8",
        "/api/v1/shaders": "application/json",
    }
    with httpx2.Client(base_url=base, timeout=60) as client:
        for path, content_type in expected.items():
            response = client.get(path)
            assert response.status_code == 200, (path, response.text[:500])
            assert response.headers["content-type"] == content_type, path
        shaders = client.get("/api/v1/shaders").json()["programs"]
    assert shaders["copy"]["fragment"].startswith("#version 300 es\n")
