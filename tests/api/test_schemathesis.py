"""A bounded schemathesis run against the live OpenAPI, on both metadata back ends
(SQLite and PostgreSQL): no request gets a 5xx.

Half of the generated cases are aimed at a real document with its edit token and its
current ETag, so that generated bodies get past authentication and If-Match and reach
validation, storage and rendering; the other half stay as generated (mostly 4xx).

``MOCK3D_ST_EXAMPLES`` sets the examples per operation of the fuzzing phase (8 when
unset: the CI run). Unset, SQLite runs every phase (explicit examples, coverage,
fuzzing) and PostgreSQL the examples and fuzzing only (its coverage cases, about 70
an operation, would double the module's time); set, both run every phase. The full
run (README):

    MOCK3D_ST_EXAMPLES=100 .venv/bin/pytest tests/api/test_schemathesis.py
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import not_a_server_error
from schemathesis.config import SchemathesisConfig

from tests.api.helpers import API, auth, painting_png, shape_png
from tests.api.live import LiveServer
from tests.conftest import BACKENDS
from tests.postgres import PostgresServer

FULL_RUN = "MOCK3D_ST_EXAMPLES" in os.environ
MAX_EXAMPLES = int(os.environ.get("MOCK3D_ST_EXAMPLES", "8"))


class Live(NamedTuple):
    """A live server, the document cases are aimed at, its token, and the back end's
    name."""

    server: LiveServer
    document_id: str
    token: str
    backend: str
    #: answers per (operation, status class), reported at the end (shown with -s)
    counts: Counter[tuple[str, str]]


@pytest.fixture(scope="module", params=BACKENDS)
def live(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Live]:
    """A live server on each back end with one document (a layer with paintings) to aim
    cases at, and a client of it."""
    database_url = None
    if request.param == "postgresql":
        postgres: PostgresServer = request.getfixturevalue("postgres")
        database_url = postgres.fresh_url()
    folder = Path(tmp_path_factory.mktemp(f"st-{request.param}")) / "data"
    with LiveServer(folder, database_url=database_url) as server:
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
        counts: Counter[tuple[str, str]] = Counter()
        yield Live(server, document_id, token, request.param, counts)
        _report(request.param, counts)


def _report(backend: str, counts: Counter[tuple[str, str]]) -> None:
    """Cases in all and by status class, and the operations given fewer than
    ``MAX_EXAMPLES`` (those whose inputs cannot vary that much: hypothesis stops once it
    has drawn every distinct case)."""
    per_operation: Counter[str] = Counter()
    classes: Counter[str] = Counter()
    for (operation, status), count in counts.items():
        per_operation[operation] += count
        classes[status] += count
    fewer = {op: n for op, n in sorted(per_operation.items()) if n < MAX_EXAMPLES}
    sys.stderr.write(
        f"\nschemathesis on {backend}: {sum(classes.values())} cases, {len(per_operation)} "
        f"operations, {dict(sorted(classes.items()))}; fewer than {MAX_EXAMPLES}: {fewer}\n"
    )


@pytest.fixture(scope="module")
def live_schema(live: Live) -> schemathesis.BaseSchema:
    """The live server's OpenAPI document (the coverage phase off on PostgreSQL in CI)."""
    coverage = FULL_RUN or live.backend == "sqlite"
    config = SchemathesisConfig.from_dict({"phases": {"coverage": {"enabled": coverage}}})
    return schemathesis.openapi.from_url(f"{live.server.url}{API}/openapi.json", config=config)


schema = schemathesis.pytest.from_fixture("live_schema")


def _aim(case: schemathesis.Case, live: Live) -> None:
    """Point the case at the real document, with its token and current ETag."""
    document_id, token = live.document_id, live.token
    # a fresh connection, as for the cases: kept ones made the module 1.6 to 2.5 times
    # slower here (about 40 ms a request, delayed ACKs)
    with live.server.client() as client:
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
def test_no_server_errors(case: schemathesis.Case, live: Live) -> None:
    """No generated request, aimed or not, gets a 5xx answer."""
    drawn = repr((case.path_parameters, case.query, case.body, case.headers)).encode()
    aimed = hashlib.sha256(drawn).digest()[0] % 2 == 0
    if aimed and case.operation.method.upper() != "DELETE":
        _aim(case, live)
    response = case.call(base_url=live.server.url, timeout=60)
    live.counts[(case.operation.label, f"{response.status_code // 100}xx")] += 1
    case.validate_response(response, checks=[not_a_server_error])
