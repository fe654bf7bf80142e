"""/static (the viewer's files and its npm modules) and /api/v1/shaders."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.assets import import_map, not_modified, shader_programs
from server.render.frame import PROGRAMS
from server.render.registry import ROW_BANDS
from server.webroot import assets_root, esm_entry, runtime_packages
from tests.api.helpers import API


@pytest.fixture
def database_url() -> None:
    """SQLite only: these routes never read the store (docs/conventions.md, "Tests on
    both back ends")."""
    return None


JS = "text/javascript; charset=utf-8"
SECRET = "not-for-the-browser"
FAKE_FILES = {
    "app.js": JS,
    "lib/tool.mjs": JS,
    "data.json": "application/json",
    "style.css": "text/css; charset=utf-8",
    "page.html": "text/html; charset=utf-8",
    "icon.png": "image/png",
    "icon.svg": "image/svg+xml",
}


@pytest.fixture
def fake_web(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A small ``web/`` (every served type, and what is not served) in place of the real one;
    beside it, outside ``web/``, a ``secret.js`` that must never be served."""
    root = tmp_path / "root"
    for name in [*FAKE_FILES, "notes.md", ".hidden.js", "shaders/copy.frag", "tests/a.test.js"]:
        path = root / "web" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(f"// {name}\n".encode())
    (root / "web" / "empty").mkdir()
    (root / "secret.js").write_text(f"{SECRET}\n")
    (root / "web" / "link.js").symlink_to(root / "secret.js")
    monkeypatch.setattr("server.api.assets.assets_root", lambda: root)
    return root


@pytest.mark.parametrize("name", sorted(FAKE_FILES))
def test_static_serves_each_type_with_its_content_type(
    client: TestClient, fake_web: Path, name: str
) -> None:
    """Each served suffix has its Content-Type, the file's bytes and Cache-Control: no-cache."""
    response = client.get(f"/static/{name}")
    assert response.status_code == 200
    assert response.headers["content-type"] == FAKE_FILES[name]
    assert response.headers["cache-control"] == "no-cache"
    assert response.content == f"// {name}\n".encode()


def test_static_etag_is_a_strong_content_hash(client: TestClient, fake_web: Path) -> None:
    """The ETag is strong (no W/) and the SHA-256 of the bytes (first 128 bits, quoted)."""
    response = client.get("/static/app.js")
    assert response.status_code == 200
    digest = hashlib.sha256(response.content).hexdigest()[:32]
    assert response.headers["etag"] == f'"{digest}"'


def test_static_etag_follows_the_content(client: TestClient, fake_web: Path) -> None:
    """A changed file gets a new ETag and its new bytes."""
    before = client.get("/static/app.js").headers["etag"]
    (fake_web / "web" / "app.js").write_text("// changed, and longer\n")
    after = client.get("/static/app.js")
    assert after.status_code == 200
    assert after.headers["etag"] != before and after.text == "// changed, and longer\n"


@pytest.mark.parametrize("form", ["{}", "W/{}", '"other", {}', "*"])
def test_static_if_none_match_gives_304(client: TestClient, fake_web: Path, form: str) -> None:
    """If-None-Match naming the ETag (alone, weak, in a list, or *) gives 304, no body."""
    etag = client.get("/static/app.js").headers["etag"]
    response = client.get("/static/app.js", headers={"If-None-Match": form.format(etag)})
    assert response.status_code == 304
    assert response.content == b""
    assert response.headers["etag"] == etag
    assert response.headers["cache-control"] == "no-cache"


def test_static_other_if_none_match_gives_200(client: TestClient, fake_web: Path) -> None:
    """If-None-Match with another tag gets the whole file."""
    response = client.get("/static/app.js", headers={"If-None-Match": '"0123"'})
    assert response.status_code == 200
    assert response.content == b"// app.js\n"


@pytest.mark.parametrize(
    "path",
    [
        "%2e%2e/secret.js",
        "lib/%2e%2e/%2e%2e/secret.js",
        "..%2fsecret.js",
        "%2f" + "etc/passwd.js",
        "link.js",  # a link out of web/
        "app.js%00.js",
        "lib//tool.mjs",
        "lib\\tool.mjs",
    ],
)
def test_static_refuses_paths_outside_web(client: TestClient, fake_web: Path, path: str) -> None:
    """Traversal, absolute paths, links out of web/, NUL and odd segments get a 404."""
    response = client.get(f"/static/{path}")
    assert response.status_code == 404
    assert response.headers["content-type"] == "application/problem+json"
    assert SECRET not in response.text


@pytest.mark.parametrize("path", ["", "empty", "empty/", "lib", "lib/"])
def test_static_lists_no_folder(client: TestClient, fake_web: Path, path: str) -> None:
    """A folder (or the root) is a 404: there are no directory listings."""
    assert client.get(f"/static/{path}").status_code == 404


@pytest.mark.parametrize(
    "path", ["notes.md", ".hidden.js", "shaders/copy.frag", "tests/a.test.js", "missing.js"]
)
def test_static_serves_only_the_viewer(client: TestClient, fake_web: Path, path: str) -> None:
    """Other types, hidden files, the raw shaders and the JS tests are not served."""
    assert client.get(f"/static/{path}").status_code == 404


def test_import_map_is_the_file_and_names_each_entry() -> None:
    """import_map() is web/importmap.json: each runtime npm package at its ES module entry."""
    root = assets_root()
    expected = {
        name: f"/static/vendor/{name}/{esm_entry(folder)}"
        for name, folder in runtime_packages(root).items()
    }
    on_disk = json.loads((root / "web" / "importmap.json").read_text())
    assert import_map() == on_disk == {"imports": expected}
    assert set(expected) == {"fast-png", "fflate", "iobuffer"}


def test_vendor_entries_are_served_as_javascript(client: TestClient) -> None:
    """Every URL of the import map answers 200 text/javascript with a strong ETag."""
    for url in import_map()["imports"].values():
        response = client.get(url)
        assert response.status_code == 200, url
        assert response.headers["content-type"] == JS
        assert response.headers["etag"].startswith('"')
        again = client.get(url, headers={"If-None-Match": response.headers["etag"]})
        assert again.status_code == 304


IMPORT = re.compile(r"""(?:import|export)\s[^'"]*?from\s*['"]([^'"]+)['"]""")


def test_vendor_module_graph_loads_from_static(client: TestClient) -> None:
    """From each entry, every relative import is served and every bare one is in the map."""
    imports = import_map()["imports"]
    pending, seen = list(imports.values()), set()
    while pending:
        url = pending.pop()
        if url in seen:
            continue
        seen.add(url)
        response = client.get(url)
        assert response.status_code == 200, url
        for specifier in IMPORT.findall(response.text):
            if specifier.startswith("."):
                pending.append(str(Path(url).parent / specifier).replace("\\", "/"))
            else:
                assert specifier in imports, (url, specifier)
    assert len(seen) > len(imports)  # fast-png's own modules were followed


@pytest.mark.parametrize(
    "path",
    [
        "typescript/lib/typescript.js",  # a dev dependency
        "@types/node/package.json",
        "fast-png/src/index.ts",
        "fast-png/README.md",
        "fast-png/LICENSE",  # shipped in the wheel, but not a served type
        "fflate/lib/index.cjs",
        "fflate/esm/%2e%2e/lib/index.cjs",
        "fast-png",
        "fast-png/lib",
        "nonexistent/index.js",
    ],
)
def test_vendor_serves_only_runtime_modules(client: TestClient, path: str) -> None:
    """Dev dependencies, sources, other files and folders of node_modules are 404."""
    assert client.get(f"/static/vendor/{path}").status_code == 404


def test_not_modified_reads_if_none_match() -> None:
    """Weak comparison over a list of tags; * matches; no header never matches."""
    assert not_modified('"a", W/"b"', '"b"')
    assert not_modified("*", '"b"')
    assert not not_modified('"a"', '"b"')
    assert not not_modified(None, '"b"')


GRID_PASSES = ("scan_warp", "scan_step", "scan_join", "scan_corners", "band_warp", "band_step")
GRID_PASSES += ("band_first", "band_join")


def test_shaders_serve_every_program_for_webgl2(client: TestClient) -> None:
    """GET /api/v1/shaders has every program of the frame, both stages in GLSL ES 3.00, and
    the vertices a draw of it takes (a ray grid's rows.vert: two triangles a band)."""
    response = client.get(f"{API}/shaders")
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/json"
    programs = response.json()["programs"]
    assert sorted(programs) == sorted(PROGRAMS)
    for name, program in programs.items():
        assert set(program) == {"vertex", "fragment", "files", "uniforms", "vertices"}, name
        assert program["vertices"] == (6 * ROW_BANDS if name.startswith(GRID_PASSES) else 3)
        for stage in ("vertex", "fragment"):
            assert program[stage].startswith("#version 300 es\n"), (name, stage)
            assert "#version 330" not in program[stage]
            assert program["files"][stage], (name, stage)


def test_shaders_etag_gives_304(client: TestClient) -> None:
    """The shaders' strong ETag is their content hash; naming it gives 304 with no body."""
    first = client.get(f"{API}/shaders")
    etag = first.headers["etag"]
    assert etag == f'"{hashlib.sha256(first.content).hexdigest()[:32]}"'
    assert first.headers["cache-control"] == "no-cache"
    again = client.get(f"{API}/shaders", headers={"If-None-Match": etag})
    assert again.status_code == 304
    assert again.content == b""


def test_shader_programs_is_what_the_route_serves(client: TestClient) -> None:
    """shader_programs() (what the HTML export inlines) equals the route's JSON."""
    assert shader_programs() == client.get(f"{API}/shaders").json()
