"""The GL renderer in a child process: the same frame, errors across the pipe, a lower
priority on every thread, a restart after the child dies, an exit when the parent goes."""

from __future__ import annotations

import os
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from server.render.context import GLUnavailableError
from server.render.limits import GPULimitError
from server.render.process import RenderProcess, RenderProcessError
from server.render.renderer import GLRenderer
from server.scene.model import PointLight
from tests.scene.scenes import dome_document

pytestmark = pytest.mark.gl

DOME = dome_document(32, [PointLight(position=(0.0, 0.0, 30.0))], 10.0)


@pytest.fixture
def process(gl_ctx: object):
    """A render process of the test's own (the test may kill its child), closed at the end."""
    renderer = RenderProcess(nice=7)
    yield renderer
    renderer.close()


@pytest.fixture(scope="module")
def shared(gl_ctx: object):
    """One render process for the tests that leave its child alone (a start costs a second)."""
    renderer = RenderProcess(nice=7)
    yield renderer
    renderer.close()


def _nice(pid: int, tid: int) -> int:
    # /proc/PID/task/TID/stat: field 19 is the nice value; the name (2) may hold spaces
    fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rpartition(")")[2].split()
    return int(fields[16])


def test_render_process_draws_what_the_gl_renderer_draws(shared: RenderProcess) -> None:
    """The child's frame is the in-process GL frame quantised to 8 bits, at the size asked."""
    result = shared.render(*DOME, size=(24, 24))
    with GLRenderer() as renderer:
        expected = renderer.render(*DOME, size=(24, 24)).rgba
    assert result.rgba.dtype == np.uint8 and result.rgba.shape == (24, 24, 4)
    quantised = np.rint(np.clip(expected, 0.0, 1.0) * 255.0).astype(np.uint8)
    np.testing.assert_array_equal(result.rgba, quantised)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc (Linux)")
def test_render_process_runs_every_thread_at_its_nice_value(shared: RenderProcess) -> None:
    """After a render, every thread of the child (those made at import, its GL worker,
    llvmpipe's) runs at the nice value asked for or lower still (Mesa's shader-cache
    thread puts itself at 19), and this process keeps its own."""
    own = os.getpriority(os.PRIO_PROCESS, 0)
    shared.render(*DOME, size=(8, 8))
    pid = shared.pid
    assert pid is not None
    threads = [int(tid) for tid in os.listdir(f"/proc/{pid}/task")]
    assert len(threads) >= 2  # the main thread and the GL worker at least
    assert min(_nice(pid, tid) for tid in threads) == 7
    assert os.getpriority(os.PRIO_PROCESS, 0) == own


def test_render_process_raises_the_childs_errors(shared: RenderProcess) -> None:
    """An error in the child is raised in the parent as itself (here the GPU limit on
    lights), and the same child serves the next job."""
    document, images = DOME
    shared.render(*DOME, size=(8, 8))
    child = shared.pid
    many = [PointLight(position=(float(i), 0.0, 30.0)) for i in range(20)]
    with pytest.raises(GPULimitError):
        shared.render(document, images, lights=many)
    assert shared.render(*DOME, size=(8, 8)).rgba.shape == (8, 8, 4)
    assert shared.pid == child


def test_render_process_starts_again_after_its_child_dies(process: RenderProcess) -> None:
    """A child killed between jobs is replaced for the next job; one killed during a job
    fails that job with RenderProcessError, and the next job gets a new child."""
    process.render(*DOME, size=(8, 8))
    first = process.pid
    assert first is not None
    os.kill(first, signal.SIGKILL)
    assert process._child is not None and process._child.wait(30) == -signal.SIGKILL
    assert process.render(*DOME, size=(8, 8)).rgba.shape == (8, 8, 4)
    second = process.pid
    assert process.starts == 2 and second not in (None, first)
    os.kill(second, signal.SIGSTOP)  # it takes the next job and never answers...
    failure: list[BaseException] = []

    def job() -> None:
        try:
            process.render(*DOME, size=(8, 8))
        except RenderProcessError as error:
            failure.append(error)

    worker = threading.Thread(target=job)
    worker.start()
    worker.join(0.2)
    os.kill(second, signal.SIGKILL)  # ... and dies with it
    worker.join(30)
    assert len(failure) == 1 and "died during the job" in str(failure[0])
    assert process.render(*DOME, size=(8, 8)).rgba.shape == (8, 8, 4)
    assert process.starts == 3


def test_render_process_stops_a_child_past_the_job_timeout(process: RenderProcess) -> None:
    """A job that takes longer than job_timeout_s fails with RenderProcessError; the
    child is stopped and the next job gets a new one."""
    process.job_timeout_s = 0.0
    with pytest.raises(RenderProcessError, match="took more than"):
        process.render(*DOME, size=(8, 8))
    process.job_timeout_s = 60.0
    assert process.render(*DOME, size=(8, 8)).rgba.shape == (8, 8, 4)
    assert process.starts == 2


def test_render_process_child_exits_when_its_pipe_closes(process: RenderProcess) -> None:
    """When the parent's end of the pipe closes (the parent died), the child exits."""
    process.render(*DOME, size=(8, 8))
    child = process._child
    assert child is not None and process._pipe is not None
    process._pipe.close()
    assert child.wait(30) == 0


def test_closed_render_process_refuses_work() -> None:
    """After close() a job is refused at once."""
    renderer = RenderProcess()
    renderer.close()
    with pytest.raises(RenderProcessError, match="shut down"):
        renderer.render(*DOME)


def test_nice_must_be_from_0_to_19() -> None:
    """A nice value outside 0 to 19 is refused, naming it."""
    with pytest.raises(ValueError, match="nice"):
        RenderProcess(nice=20)


def test_render_process_that_ends_at_start_means_no_gl(monkeypatch: pytest.MonkeyPatch) -> None:
    """A child that ends before it has made its context (a driver crashing, say) is
    GLUnavailableError naming its exit code: under auto the service renders with numpy."""
    renderer = RenderProcess()
    quits = [sys.executable, "-c", "raise SystemExit(3)"]
    monkeypatch.setattr(renderer, "_command", lambda fd: quits)
    with pytest.raises(GLUnavailableError, match="exit code 3"):
        renderer.render(*DOME)
    renderer.close()
