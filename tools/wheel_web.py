"""The wheel's build step: the viewer and its npm modules go into ``server/_web``.

``[tool.setuptools.cmdclass]`` in pyproject.toml makes `BuildPy` the ``build_py`` command.
After the Python files it copies, into ``server/_web`` of the build folder, ``web/`` (less
``web/tests``) and, from ``node_modules/`` of the checkout, the npm packages the viewer
imports at run time (``package.json`` ``dependencies`` and theirs): their ES module files,
``package.json`` and licences (``server/webroot.py`` decides which; it reads them back from
there). The vendor files are never copied into the repository; ``npm ci`` provides them.

An editable install copies nothing: ``server/webroot.py`` then reads the checkout itself.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path
from types import ModuleType

from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parents[1]


def _webroot() -> ModuleType:
    """``server/webroot.py`` loaded by path: the build environment lacks mock3d's dependencies."""
    spec = importlib.util.spec_from_file_location("_mock3d_webroot", ROOT / "server" / "webroot.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def copy_assets(root: Path, target: Path) -> list[Path]:
    """Copy ``root``'s ``web/`` and runtime npm modules into ``target``; the files written.

    Raises
    ------
    LookupError
        ``node_modules`` lacks a runtime package (``npm ci`` has not run).
    """
    webroot = _webroot()
    if target.exists():
        shutil.rmtree(target)  # nothing stale from an earlier build

    def ignore(folder: str, names: list[str]) -> set[str]:
        skipped = {name for name in names if name.startswith(".") or name == "__pycache__"}
        if Path(folder) == root / "web":
            skipped |= set(webroot.WEB_EXCLUDED) & set(names)
        return skipped

    shutil.copytree(root / "web", target / "web", ignore=ignore)
    shutil.copy2(root / "package.json", target / "package.json")
    for folder in webroot.runtime_packages(root).values():
        for relative in webroot.vendor_files(folder):
            destination = target / folder.relative_to(root) / relative
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(folder / relative, destination)
    return sorted(path for path in target.rglob("*") if path.is_file())


class BuildPy(build_py):
    """``build_py`` that also puts the viewer and its npm modules into ``server/_web``."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        if not (ROOT / "web").is_dir():
            # the Dockerfile's dependency layer builds a stub tree with no web/ folder
            self.warn("no web/ folder: this wheel carries no viewer and no shaders")
            return
        copy_assets(ROOT, Path(self.build_lib) / "server" / "_web")
