"""``mock3d serve``'s own socket (server/api/serve.py bind)."""

from __future__ import annotations

import statistics
import threading
import time

import httpx2
import uvicorn
from starlette.types import Receive, Scope, Send

from server.api.serve import bind


async def _hello(scope: Scope, receive: Receive, send: Send) -> None:
    if scope["type"] != "http":
        return
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"hello"})  # a second write


def test_bound_socket_answers_without_waiting_for_delayed_acks():
    """Answers on the socket bind() makes are not held back by Nagle's algorithm: with it,
    the body (a second write) waited for the client's delayed ACK, 40 ms a request."""
    sock = bind("127.0.0.1", 0)
    server = uvicorn.Server(uvicorn.Config(_hello, log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
        deadline = time.monotonic() + 30
        while not server.started:
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.01)
        with httpx2.Client() as client:
            times = []
            for _ in range(20):
                started = time.perf_counter()
                assert client.get(url).status_code == 200
                times.append(time.perf_counter() - started)
        assert statistics.median(times) < 0.02, times
    finally:
        server.should_exit = True
        thread.join(30)
        sock.close()
