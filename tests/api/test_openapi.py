"""The OpenAPI document: complete (summaries, examples, problems), and the demo on start."""

from __future__ import annotations

import json
import stat

from server.api.serve import ensure_demo
from server.api.startup import open_configured_store
from tests.api.helpers import API
from tests.api.live import LiveServer


def _resolve(spec, schema):
    while "$ref" in schema:
        schema = spec["components"]["schemas"][schema["$ref"].rsplit("/", 1)[1]]
    return schema


def test_openapi_operations_are_documented(client):
    """Every operation has a summary and description, and documents its problem answers."""
    spec = client.get(f"{API}/openapi.json").json()
    operations = [
        (path, method, op) for path, item in spec["paths"].items() for method, op in item.items()
    ]
    assert len(operations) >= 20
    for path, method, op in operations:
        assert op.get("summary") and op.get("description"), (method, path)
        errors = [code for code in op["responses"] if code.startswith("4")]
        if path.startswith(API) and path not in (f"{API}/health", f"{API}/ready"):
            assert errors, (method, path)
        for code in errors:
            assert "application/problem+json" in op["responses"][code]["content"], (code, path)


def test_openapi_bodies_have_examples(client):
    """Every JSON request body's schema carries an example."""
    spec = client.get(f"{API}/openapi.json").json()
    for path, item in spec["paths"].items():
        for method, op in item.items():
            content = op.get("requestBody", {}).get("content", {})
            if "application/json" in content:
                schema = _resolve(spec, content["application/json"]["schema"])
                assert schema.get("examples"), (method, path)


def test_openapi_security_schemes(client):
    """Bearer edit tokens and the X-API-Key header are declared security schemes."""
    schemes = client.get(f"{API}/openapi.json").json()["components"]["securitySchemes"]
    assert schemes["HTTPBearer"]["scheme"] == "bearer"
    assert schemes["APIKeyHeader"]["name"] == "X-API-Key"


def test_demo_is_made_once(settings):
    """The first start makes the demo and records it (0600); later starts keep it."""
    settings = settings.model_copy(update={"demo_size": 32})
    store = open_configured_store(settings)
    try:
        store.prepare()
        made = ensure_demo(settings, store)
        assert made is not None and made[1] is True
        record = settings.data_dir / "demo.json"
        assert stat.S_IMODE(record.stat().st_mode) == 0o600
        assert json.loads(record.read_text())["id"] == made[0]
        assert ensure_demo(settings, store) == (made[0], False)
    finally:
        store.close()


def test_serve_prints_the_demo_share_url(tmp_path):
    """`mock3d serve` prints the demo's /d/{id} URL, and that page shows its render."""
    with LiveServer(tmp_path / "data", demo=True) as server, server.client() as client:
        text = server.log.read_text()
        url = text.split("demo document (created): ")[1].split()[0]
        assert url.startswith(f"{server.url}/d/")
        page = client.get(url)
        assert page.status_code == 200 and "Endless ring" in page.text
        render = client.get(page.text.split('class="render" src="')[1].split('"')[0])
        assert render.status_code == 200 and render.headers["content-type"] == "image/png"
