"""Import boundaries of DESIGN.md §11, checked by parsing the sources."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENE = sorted((ROOT / "server" / "scene").rglob("*.py"))
PURE_RENDER = [ROOT / "server" / "render" / "glsl.py"]
ALLOWED_THIRD_PARTY = {"numpy", "pydantic", "scipy"}
FORBIDDEN_STDLIB = {
    "os",
    "io",
    "pathlib",
    "shutil",
    "tempfile",
    "glob",
    "socket",
    "urllib",
    "http",
    "zipfile",
    "tarfile",
    "subprocess",
    "sqlite3",
    "pickle",
    "shelve",
}
FORBIDDEN_CALLS = {"open", "print", "input", "exec", "eval"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_scene_modules_found() -> None:
    """The check below has something to check."""
    assert len(SCENE) >= 10


@pytest.mark.parametrize("path", SCENE, ids=lambda p: p.name)
def test_scene_imports_only_numpy_pydantic_scipy_stdlib(path: Path) -> None:
    """server/scene imports no web, GL, imaging or file-I/O module."""
    bad = {
        name
        for name in _imports(path)
        if name != "server"
        and name not in ALLOWED_THIRD_PARTY
        and (name not in sys.stdlib_module_names or name in FORBIDDEN_STDLIB)
    }
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", SCENE, ids=lambda p: p.name)
def test_scene_imports_no_other_server_package(path: Path) -> None:
    """server/scene depends on nothing else in the server (dependencies point one way)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("server."):
            assert node.module.startswith("server.scene"), f"{path.name} imports {node.module}"


@pytest.mark.parametrize("path", SCENE, ids=lambda p: p.name)
def test_scene_calls_no_io_builtins(path: Path) -> None:
    """server/scene never opens files or prints."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    calls = {
        node.func.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    }
    assert not calls & FORBIDDEN_CALLS, f"{path.name} calls {sorted(calls & FORBIDDEN_CALLS)}"


def test_architecture_check_catches_a_forbidden_import(tmp_path: Path) -> None:
    """The parser sees `import PIL` and `from fastapi import X` (the check can fail)."""
    probe = tmp_path / "probe.py"
    probe.write_text("import PIL.Image\nfrom fastapi import FastAPI\nimport numpy\n")
    assert _imports(probe) == {"PIL", "fastapi", "numpy"}


def test_shader_assembler_is_pure_string_work() -> None:
    """render/glsl.py imports only the standard library (no moderngl, no file I/O)."""
    for path in PURE_RENDER:
        names = _imports(path) - {"server"}
        assert names <= set(sys.stdlib_module_names) - FORBIDDEN_STDLIB, (
            f"{path.name} imports {sorted(names)}"
        )


def test_only_api_would_import_fastapi() -> None:
    """No package outside server/api imports FastAPI or Starlette."""
    for path in sorted((ROOT / "server").rglob("*.py")):
        if "api" in path.relative_to(ROOT / "server").parts:
            continue
        assert not _imports(path) & {"fastapi", "starlette"}, path


def test_moderngl_context_is_created_in_one_place() -> None:
    """create_standalone_context appears only in server/render/context.py."""
    for path in sorted((ROOT / "server").rglob("*.py")):
        if path.name == "context.py":
            continue
        assert "create_standalone_context" not in path.read_text(encoding="utf-8"), path


def _server_modules(package: str) -> list[Path]:
    return sorted((ROOT / "server" / package).rglob("*.py"))


def test_only_storage_decodes_images_or_opens_databases() -> None:
    """Pillow, pypng, sqlite3 and psycopg are imported only under server/storage (DESIGN.md §11)."""
    for path in sorted((ROOT / "server").rglob("*.py")):
        if "storage" in path.relative_to(ROOT / "server").parts:
            continue
        assert not _imports(path) & {"PIL", "png", "sqlite3", "psycopg", "psycopg_pool"}, path


@pytest.mark.parametrize("package", ["render", "storage"])
def test_render_and_storage_never_import_the_api(package: str) -> None:
    """Dependencies point one way: api → storage, render → scene; nothing imports api."""
    for path in _server_modules(package):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith("server.api"), (path, node.module)


def test_storage_knows_no_http_or_gl() -> None:
    """server/storage imports no web framework and no GL (it knows scene types and Pillow)."""
    for path in _server_modules("storage"):
        assert not _imports(path) & {"fastapi", "starlette", "uvicorn", "moderngl"}, path


def test_api_has_modules() -> None:
    """The API checks above have something to check."""
    assert len(_server_modules("api")) >= 10


def _render_graph() -> dict[str, set[str]]:
    """server/render's modules and the server.render modules each imports: at the top, in a
    function or under TYPE_CHECKING alike (a lazy import is still a dependency)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((ROOT / "server" / "render").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module.startswith("server.render."):
                    found.add(node.module.rsplit(".", 1)[1])
            elif isinstance(node, ast.Import):
                found.update(
                    a.name.rsplit(".", 1)[1]
                    for a in node.names
                    if a.name.startswith("server.render.")
                )
        graph[path.stem] = found - {path.stem}
    return graph


def test_render_imports_form_no_cycle() -> None:
    """The modules of server/render import one another without a cycle (web/render mirrors them)."""
    graph = _render_graph()
    assert {"frame", "passes", "relight", "scan_passes"} <= set(graph)
    done: set[str] = set()

    def visit(name: str, chain: tuple[str, ...]) -> None:
        if name in chain:
            pytest.fail("import cycle: " + " -> ".join((*chain[chain.index(name) :], name)))
        if name in done:
            return
        for other in sorted(graph.get(name, ())):
            visit(other, (*chain, name))
        done.add(name)

    for module in sorted(graph):
        visit(module, ())


def test_render_frame_knows_no_passes() -> None:
    """frame.py (the GL device) imports none of the passes or the orchestrator."""
    assert not _render_graph()["frame"] & {"passes", "relight", "scan_passes", "shade_passes"}
