"""The load of bench/load.py and bench/faults.py: live server processes on one store,
and client threads that mix reads, renders, uploads and edits, logging what came back
(bench/loadtable.py makes the table of it).

Everything listens on 127.0.0.1. Every loop is bounded in count and in time: a client
makes at most :data:`MAX_REQUESTS` requests and stops at its deadline; every request
has a client-side timeout past the server's own request deadline.
"""

from __future__ import annotations

import hashlib
import io
import random
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # tests/ (PostgreSQL, LiveServer) from a checkout
    sys.path.insert(0, str(ROOT))

from server.scene.demo import build_demo  # noqa: E402
from server.scene.fields import dome_shape  # noqa: E402
from server.storage.bundle import write_bundle  # noqa: E402
from server.storage.codecs import encode_png  # noqa: E402
from tests.api.live import LiveServer  # noqa: E402
from tests.postgres import PostgresServer, server_binaries  # noqa: E402

API = "/api/v1"
KINDS = ("read", "render", "upload", "edit")
#: the share of each kind among the requests (reads dominate, as on a share page)
WEIGHTS = {"read": 0.5, "render": 0.25, "upload": 0.1, "edit": 0.15}
#: render widths and their weights: mostly thumbnails, sometimes a large image
RENDER_SIZES = (64, 128, 256, 512, 1024)
RENDER_WEIGHTS = (8, 4, 2, 1, 0.5)
#: the layers an upload adds until a document has this many; later uploads replace the
#: shape map of a layer they added
MAX_UPLOAD_LAYERS = 4
MAX_REQUESTS = 100_000
#: the longest a client waits after a 503 before its next request (Retry-After is 5 s)
MAX_RETRY_WAIT_S = 2.0
#: shape maps the uploads start from (made before the run), each upload stamped apart
UPLOAD_SHAPES = 16
#: the servers' request deadline (MOCK3D_REQUEST_TIMEOUT_S); a client waits a little more
REQUEST_TIMEOUT_S = 60.0
CLIENT_TIMEOUT_S = REQUEST_TIMEOUT_S + 30.0


@dataclass
class Result:
    """One request: its kind, the process that answered, when, how long, what status
    (0: no HTTP answer, ``error`` says why), the problem type of an error answer."""

    kind: str
    server: int
    started: float
    latency_s: float
    status: int
    problem: str = ""
    error: str = ""


@dataclass
class Ack:
    """A write answered 2xx: the document, the version it made, and what it set (the
    title, or a layer's shape map key), ``client`` and ``seq`` for the order of one client."""

    document_id: str
    version: int
    slot: str  # "title" or "layer:<id>"
    value: str
    client: int
    seq: int


@dataclass
class Seed:
    """A seeded document: its id, edit token, canvas width and version when seeded."""

    document_id: str
    token: str
    width: int
    version: int = 1


@dataclass
class Log:
    """What every client saw, shared by the client threads."""

    results: list[Result] = field(default_factory=list)
    acks: list[Ack] = field(default_factory=list)
    #: writes whose outcome is unknown (no answer, or ≥ 500): (document, slot, value)
    unknown: list[tuple[str, str, str]] = field(default_factory=list)
    #: versions each client saw of each document, in order: (client, document, version)
    seen: list[tuple[int, str, int]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    started: float = 0.0  # when the clients started (monotonic)

    def add(self, result: Result) -> None:
        with self.lock:
            self.results.append(result)


def dome_pixels(size: int, rng: random.Random) -> np.ndarray:
    """An 8-bit RGBA dome shape map of ``size`` square, its radius random."""
    radius = rng.uniform(0.25, 0.45) * size
    pixels: np.ndarray = np.rint(dome_shape(size, size, radius) * 255.0).astype(np.uint8)
    return pixels


def shape_png(size: int, rng: random.Random) -> bytes:
    """:func:`dome_pixels` as PNG."""
    return encode_png(dome_pixels(size, rng))


def upload_shapes(count: int = UPLOAD_SHAPES) -> list[np.ndarray]:
    """``count`` shape maps of 64 to 256 px, made before the run (no numpy during it)."""
    rng = random.Random(1)
    return [dome_pixels(rng.choice((64, 128, 256)), rng) for _ in range(count)]


def stamped(pixels: np.ndarray, client: int, seq: int) -> tuple[bytes, str]:
    """``pixels`` with ``(client, seq)`` in two transparent corner pixels, as PNG, and
    the blob key the server gives it (the SHA-256 of its canonical PNG, which this is):
    every upload is a blob of its own."""
    copy = pixels.copy()
    copy[0, 0] = (client & 255, (seq >> 8) & 255, seq & 255, 0)
    copy[0, 1] = ((seq >> 16) & 255, (client >> 8) & 255, 0, 0)
    png = encode_png(copy)
    return png, hashlib.sha256(png).hexdigest()


def seed_documents(url: str, count: int) -> list[Seed]:
    """The demo at 256² (heavy: AO, shadows, glass) and ``count - 1`` documents of one
    dome layer at 256² (light), made through the API of the server at ``url``."""
    seeds: list[Seed] = []
    rng = random.Random(0)
    with httpx2.Client(base_url=url, timeout=CLIENT_TIMEOUT_S) as client:
        document, images = build_demo(256)
        bundle = io.BytesIO()
        write_bundle(bundle, document, images)
        files = {"file": ("demo.mock3d", bundle.getvalue(), "application/octet-stream")}
        made = client.post(f"{API}/documents/import", files=files)
        made.raise_for_status()
        seeds.append(Seed(made.json()["id"], made.json()["edit_token"], 256))
        for index in range(count - 1):
            body = {"title": f"dome {index}", "canvas": {"width": 256, "height": 256}}
            made = client.post(f"{API}/documents", json=body)
            made.raise_for_status()
            seed = Seed(made.json()["id"], made.json()["edit_token"], 256)
            shape = {"shape": ("shape.png", shape_png(128, rng), "image/png")}
            layer = client.post(
                f"{API}/documents/{seed.document_id}/layers",
                headers=_auth(seed.token, 1),
                files=shape,
                data={"id": "dome", "name": "dome"},
            )
            layer.raise_for_status()
            seed.version = int(layer.headers["etag"].strip('"'))
            seeds.append(seed)
    return seeds


def warm_up(urls: Sequence[str], seeds: Sequence[Seed]) -> None:
    """What a process does once: its first read of each document (decoded images, pooled
    connections) and first render (the render process, the GL programs), per process."""
    for url in urls:
        with httpx2.Client(base_url=url, timeout=CLIENT_TIMEOUT_S) as client:
            for seed in seeds:
                client.get(f"{API}/documents/{seed.document_id}").raise_for_status()
                path = f"{API}/documents/{seed.document_id}/render.png"
                client.get(path, params={"width": min(RENDER_SIZES)}).raise_for_status()


def _auth(token: str, version: int) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}", "If-Match": f'"{version}"'}


def _version(response: httpx2.Response) -> int | None:
    tag = response.headers.get("etag", "").strip('"')
    return int(tag) if tag.isdigit() else None


class Client:
    """One client thread's requests: a random kind, document and process each time."""

    def __init__(
        self,
        index: int,
        urls: Callable[[], Sequence[str]],
        seeds: Sequence[Seed],
        log: Log,
        kinds: dict[str, float],
        shapes: Sequence[np.ndarray],
    ) -> None:
        self.index = index
        self.urls = urls
        self.seeds = seeds
        self.log = log
        self.kinds = kinds
        self.rng = random.Random(1000 + index)
        self.versions: dict[str, int] = {}
        self.layers: dict[str, set[str]] = {}  # layer ids last seen in each document
        self.seq = 0
        self.deadline = 0.0
        self.refused = False  # the last request found no server to connect to
        self.clients: dict[str, httpx2.Client] = {}
        self.shapes = shapes

    def _client(self, url: str) -> httpx2.Client:
        if url not in self.clients:
            self.clients[url] = httpx2.Client(base_url=url, timeout=CLIENT_TIMEOUT_S)
        return self.clients[url]

    def run(self, deadline: float, stop: threading.Event) -> None:
        """Requests until ``deadline`` (monotonic) or ``stop``, at most MAX_REQUESTS."""
        self.deadline = deadline
        names, weights = list(self.kinds), list(self.kinds.values())
        try:
            for _ in range(MAX_REQUESTS):
                if time.monotonic() >= deadline or stop.is_set():
                    return
                kind = self.rng.choices(names, weights)[0]
                urls = self.urls()
                server = self.rng.randrange(len(urls))
                seed = self.rng.choice(self.seeds)
                getattr(self, f"_{kind}")(server, urls[server], seed)
        finally:
            for client in self.clients.values():
                client.close()

    def _send(
        self, kind: str, server: int, url: str, method: str, path: str, **options: Any
    ) -> httpx2.Response | None:
        started = time.monotonic()
        try:
            response = self._client(url).request(method, path, **options)
        except httpx2.HTTPError as error:
            latency = time.monotonic() - started
            self.log.add(Result(kind, server, started, latency, 0, error=type(error).__name__))
            self.refused = isinstance(error, httpx2.ConnectError)  # never sent
            return None
        latency = time.monotonic() - started
        problem = ""
        if response.headers.get("content-type", "").startswith("application/problem+json"):
            problem = str(response.json().get("type", "")).rpartition(":")[2]
        self.log.add(Result(kind, server, started, latency, response.status_code, problem))
        if response.status_code == 503:
            # as a client should: wait as told (at most MAX_RETRY_WAIT_S), then go on
            wait = float(response.headers.get("retry-after", "1") or 1)
            time.sleep(min(wait, MAX_RETRY_WAIT_S, max(0.0, self.deadline - time.monotonic())))
        return response

    def _saw(self, seed: Seed, response: httpx2.Response | None) -> None:
        if response is None:
            return
        version = _version(response)
        if version is not None and response.status_code in (200, 201, 412):
            known = self.versions.get(seed.document_id, seed.version)
            self.versions[seed.document_id] = max(known, version)
            with self.log.lock:
                self.log.seen.append((self.index, seed.document_id, version))

    def _read(self, server: int, url: str, seed: Seed) -> None:
        response = self._send("read", server, url, "GET", f"{API}/documents/{seed.document_id}")
        self._saw(seed, response)
        if response is not None and response.status_code == 200:
            layers = response.json()["document"]["layers"]
            self.layers[seed.document_id] = {layer["id"] for layer in layers}

    def _render(self, server: int, url: str, seed: Seed) -> None:
        width = self.rng.choices(RENDER_SIZES, RENDER_WEIGHTS)[0]
        # a light of its own: every render is drawn, none comes from the PNG cache
        x, y = self.rng.uniform(0, seed.width), self.rng.uniform(0, seed.width)
        params = {"width": width, "light": f"point:{x:.1f},{y:.1f},{self.rng.uniform(80, 300):.1f}"}
        path = f"{API}/documents/{seed.document_id}/render.png"
        self._send("render", server, url, "GET", path, params=params)

    def _write(
        self, kind: str, server: int, url: str, seed: Seed, slot: str, value: str, **request: Any
    ) -> httpx2.Response | None:
        """A write with If-Match on the version last seen; one retry after a 412."""
        for _ in range(2):
            version = self.versions.get(seed.document_id, seed.version)
            request.setdefault("headers", {}).update(_auth(seed.token, version))
            response = self._send(kind, server, url, **request)
            if response is None and self.refused:
                return None  # no connection: the request never reached a server
            if response is None or response.status_code >= 500:
                # no answer, or one that may come after the work committed (a 503 past
                # the request deadline; a commit whose reply the database lost)
                with self.log.lock:
                    self.log.unknown.append((seed.document_id, slot, value))
                return response
            self._saw(seed, response)
            if response.status_code != 412:
                break
        if response.is_success:
            version = _version(response)
            assert version is not None, response.headers
            if slot.startswith("layer:"):  # the key the server gave the shape map
                value = str(response.json()["channels"]["shape"])
            self.seq += 1
            ack = Ack(seed.document_id, version, slot, value, self.index, self.seq)
            with self.log.lock:
                self.log.acks.append(ack)
        return response

    def _edit(self, server: int, url: str, seed: Seed) -> None:
        self.seq += 1
        title = f"c{self.index}-{self.seq}"
        self._write(
            "edit",
            server,
            url,
            seed,
            "title",
            title,
            method="PATCH",
            path=f"{API}/documents/{seed.document_id}",
            json={"title": title},
        )

    def _upload(self, server: int, url: str, seed: Seed) -> None:
        self.seq += 1
        png, key = stamped(self.rng.choice(self.shapes), self.index, self.seq)
        layer_id = f"up{self.rng.randrange(MAX_UPLOAD_LAYERS)}"
        base = f"{API}/documents/{seed.document_id}/layers"
        files = {"shape": ("shape.png", png, "image/png")}
        request: dict[str, Any] = {"method": "POST", "files": files}
        if layer_id in self.layers.get(seed.document_id, set()):
            # its shape map again: the layer stays, a new blob replaces the old
            request["path"] = f"{base}/{layer_id}/channels"
        else:
            request.update(path=base, data={"id": layer_id, "name": layer_id})
        response = self._write("upload", server, url, seed, f"layer:{layer_id}", key, **request)
        if response is not None and response.status_code in (201, 409):
            # made now, or another client made it first (409 layer-exists)
            self.layers.setdefault(seed.document_id, set()).add(layer_id)


def run_clients(
    count: int,
    urls: Callable[[], Sequence[str]],
    seeds: Sequence[Seed],
    seconds: float,
    kinds: dict[str, float] | None = None,
    log: Log | None = None,
    stop: threading.Event | None = None,
) -> tuple[Log, float]:
    """``count`` client threads for ``seconds`` (or until ``stop`` is set); the log and
    the seconds it took, the requests in flight at the end included."""
    log = log or Log()
    stop = stop or threading.Event()
    shapes = upload_shapes()
    deadline = time.monotonic() + seconds
    clients = [Client(i, urls, seeds, log, kinds or WEIGHTS, shapes) for i in range(count)]
    threads = [threading.Thread(target=c.run, args=(deadline, stop), daemon=True) for c in clients]
    log.started = started = time.monotonic()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(seconds + CLIENT_TIMEOUT_S + 30)
    return log, time.monotonic() - started


def server_env(render_backend: str, extra: dict[str, str] | None = None) -> dict[str, str]:
    """The settings of every server process of a run."""
    return {
        "MOCK3D_RENDER_BACKEND": render_backend,
        "MOCK3D_MAX_RENDER_PX": str(max(RENDER_SIZES)),
        "MOCK3D_REQUEST_TIMEOUT_S": str(REQUEST_TIMEOUT_S),
        "MOCK3D_MEMORY_BUDGET_BYTES": str(3 << 30),
        **(extra or {}),
    }


@contextmanager
def cluster(
    root: Path, backend: str, processes: int, env: dict[str, str], server_root: Path = ROOT
) -> Iterator[tuple[list[LiveServer], PostgresServer | None]]:
    """``processes`` live servers of the checkout at ``server_root`` on one blob folder
    and one database (a PostgreSQL server of their own, or SQLite in the folder), their
    logs in ``root``; stopped at the end."""
    with ExitStack() as stack:
        database: PostgresServer | None = None
        url: str | None = None
        if backend == "postgresql":
            binaries = server_binaries()
            if binaries is None:
                raise SystemExit("no initdb/pg_ctl: install postgresql (scripts/system-deps.sh)")
            database = PostgresServer(binaries)
            stack.callback(database.stop)
            database.start()
            url = database.url()
        data = root / "data"
        servers = [
            LiveServer(
                data, env=env, database_url=url, log_name=f"server-{i}.log", root=server_root
            )
            for i in range(processes)
        ]
        for server in servers:
            stack.callback(server.stop)
            server.start()
        yield servers, database
