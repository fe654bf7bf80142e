"""A bounded schemathesis run against the live OpenAPI: no request gets a 5xx.

Half of the generated cases are aimed at a real document with its edit token and its
current ETag, so that generated bodies get past authentication and If-Match and reach
validation, storage and rendering; the other half stay as generated (mostly 4xx).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path

import httpx2
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import not_a_server_error

from tests.api.helpers import API, auth, painting_png, shape_png
from tests.api.live import LiveServer

MAX_EXAMPLES = 8


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[LiveServer, str, str]]:
    """A live server with one document (a layer with paintings) to aim cases at."""
    with LiveServer(Path(tmp_path_factory.mktemp("st")) / "data") as server:
        with server.client() as client:
            created = client.post(
                f"{API}/documents",
                json={"canvas": {"width": 24, "height": 24}, "render": {"ao": "off"}},
            ).json()
            document_id, token = created["id"], created["edit_token"]
            layer = client.post(
                f"{API}/documents/{document_id}/layers",
                headers=auth(token, 1),
                files={
                    "shape": ("s.png", shape_png(16)),
                    "dark": ("d.png", painting_png(8, 8, (1, 2, 3))),
                    "light": ("l.png", painting_png(8, 8, (200, 200, 200))),
                },
                data={"id": "base"},
            )
            assert layer.status_code == 201
        yield server, document_id, token


@pytest.fixture(scope="module")
def live_schema(live: tuple[LiveServer, str, str]) -> schemathesis.BaseSchema:
    """The live server's OpenAPI document."""
    server = live[0]
    return schemathesis.openapi.from_url(f"{server.url}{API}/openapi.json")


schema = schemathesis.pytest.from_fixture("live_schema")


def _aim(case: schemathesis.Case, live: tuple[LiveServer, str, str]) -> None:
    """Point the case at the real document, with its token and current ETag."""
    server, document_id, token = live
    with httpx2.Client(base_url=server.url, timeout=30) as client:
        current = client.get(f"{API}/documents/{document_id}", headers=auth(token))
        version = current.json()["version"] if current.status_code == 200 else 1
    if "document_id" in (case.path_parameters or {}):
        case.path_parameters["document_id"] = document_id
        if "layer_id" in case.path_parameters:
            case.path_parameters["layer_id"] = "base"
    case.headers = {**(case.headers or {}), **auth(token, version)}


@schema.parametrize()
@settings(
    max_examples=MAX_EXAMPLES,
    deadline=None,
    database=None,
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=list(HealthCheck),
)
def test_no_server_errors(case: schemathesis.Case, live: tuple[LiveServer, str, str]) -> None:
    """No generated request, aimed or not, gets a 5xx answer."""
    drawn = repr((case.path_parameters, case.query, case.body, case.headers)).encode()
    aimed = hashlib.sha256(drawn).digest()[0] % 2 == 0
    if aimed and case.operation.method.upper() != "DELETE":
        _aim(case, live)
    case.call_and_validate(base_url=live[0].url, checks=[not_a_server_error], timeout=60)
