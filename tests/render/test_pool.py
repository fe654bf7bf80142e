"""Frame's pool of render targets: what a request may take, what goes past the budget, and
that a frame under moved lights allocates no new target (web/render/frame.js pools the same
way; bench/browser/replay.js too, from the plan's ``grid`` flag)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import moderngl
import numpy as np
import pytest

from server.render import frame as frame_module
from server.render.frame import Frame
from server.render.relight import Relighter
from server.render.scan_passes import GRID_ROUND, scan_rows
from server.scene.demo import build_demo
from server.scene.model import PointLight


class _Counted:
    """Counts the textures a frame's context makes."""

    def __init__(self, frame: Frame) -> None:
        self.made: list[tuple[int, int]] = []
        texture = frame.ctx.texture

        def counted(size: tuple[int, int], *args: Any, **kwargs: Any) -> moderngl.Texture:
            self.made.append((int(size[0]), int(size[1])))
            return texture(size, *args, **kwargs)

        frame.ctx.texture = counted  # type: ignore[method-assign]


@pytest.fixture()
def fresh(gl_ctx: moderngl.Context) -> Iterator[Frame]:
    """A frame of its own, whose pool no other test has filled."""
    frame = Frame(gl_ctx)
    yield frame
    vars(frame.ctx).pop("texture", None)
    for kept in list(frame._pool):
        for part in kept.parts:
            part.release()


def test_a_grid_takes_the_smallest_free_grid_target_that_fits(fresh: Frame) -> None:
    grid = {"round_to": GRID_ROUND, "cleared": False}
    small = fresh.target(300, 200, **grid)
    large = fresh.target(600, 400, **grid)
    assert small[0][0].size == (384, 256) and large[0][0].size == (640, 512)
    fresh.release(*large[0], large[1], *small[0], small[1])
    counted = _Counted(fresh)
    taken = fresh.target(100, 100, **grid)
    assert taken[0][0] is small[0][0]
    wider = fresh.target(500, 100, **grid)
    assert wider[0][0] is large[0][0]
    assert counted.made == []
    # none free that fits: a new one, of the request's own rounded size
    again = fresh.target(100, 100, **grid)
    assert counted.made == [(128, 128)]
    for textures, fbo in (taken, wider, again):
        fresh.release(*textures, fbo)


def test_a_cleared_grid_in_a_larger_target_is_cleared_where_it_lies(fresh: Frame) -> None:
    """Only the rectangle asked for (rounded) is read, so only it is cleared: clearing the
    whole of a larger target would cost what the smaller one is spared."""
    ones = fresh.upload(np.ones((256, 384, 4), dtype=np.float32))
    large = fresh.target(300, 200, round_to=GRID_ROUND, cleared=False)
    fresh.draw("copy", large[1], (0, 0, 384, 256), {}, {"u_source": ones})
    fresh.release(*large[0], large[1])
    small = fresh.target(100, 100, round_to=GRID_ROUND)
    try:
        assert small[0][0] is large[0][0]
        texels = fresh.read_target(small[1])
        assert not texels[:128, :128].any()
        assert (texels[128:] == 1).all() and (texels[:, 128:] == 1).all()
    finally:
        fresh.release(ones, *small[0], small[1])


def test_a_target_of_its_own_size_takes_no_other(fresh: Frame) -> None:
    """Canvas targets are read with texture coordinates: only their own size serves; nor
    does a grid take a target of another filter or attachment count."""
    grid = fresh.target(300, 200, round_to=GRID_ROUND, cleared=False)
    fresh.release(*grid[0], grid[1])
    counted = _Counted(fresh)
    canvas = fresh.target(300, 200)
    linear = fresh.target(100, 100, round_to=GRID_ROUND, linear=True, cleared=False)
    pair = fresh.target(100, 100, 2, round_to=GRID_ROUND, cleared=False)
    assert counted.made == [(300, 200), (128, 128), (128, 128), (128, 128)]
    exact = fresh.target(384, 256)  # the grid's own size: the same target either way
    assert exact[0][0] is grid[0][0]
    for textures, fbo in (canvas, linear, pair, exact):
        fresh.release(*textures, fbo)


def test_past_the_budget_the_target_handed_back_first_goes(
    fresh: Frame, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(frame_module, "POOL_BYTES", 2 * 16 * 128 * 128)
    first, second, third = (fresh.target(128, 128) for _ in range(3))
    for textures, fbo in (second, first, third):
        fresh.release(*textures, fbo)
    assert [kept.textures[0] for kept in fresh._pool] == [first[0][0], third[0][0]]


def test_a_scan_keeps_only_the_target_holding_it(fresh: Frame) -> None:
    """The pair's spare and the block totals go back at once, so the next grid-sized target
    (scan_corners') takes the spare: a layer's heights lend three grids, not four."""
    samples, count = 700, 40
    grid = np.random.default_rng(1).random((count, samples, 4)).astype(np.float32)
    rows = {"u_grid": (samples, count), "u_band_rows": 1, "u_band_ends": [samples] * 64}
    source = fresh.upload(grid)
    owned: list[Any] = []
    programs = ("scan_step", "scan_step", "scan_join")
    scanned = scan_rows(fresh, programs, source, samples, count, rows, owned)
    try:
        assert len(owned) == 2 and owned[0] is scanned
        free = [kept.textures[0].size for kept in fresh._pool]
        assert (768, 128) in free  # the pair's spare
        counted = _Counted(fresh)
        corners = fresh.target(samples, count, round_to=GRID_ROUND, cleared=False)
        assert counted.made == []
        fresh.release(*corners[0], corners[1])
    finally:
        fresh.release(source, *owned)


def test_a_frame_under_moved_lights_allocates_no_target(fresh: Frame) -> None:
    """A polar grid's size moves with its light: the frame lit from the middle of the floor
    takes the targets of the frame lit from its corner, whose rays are longer and more (with
    each size its own target, the demo at 512², full level, allocated 1.8 GB a frame, and
    that cost llvmpipe more time than the drawing)."""
    demo, images = build_demo(128)
    document = demo.model_copy(update={"layers": demo.layers[:1]})  # the canvas-size floor
    corner = PointLight(position=(16.0, 12.0, 90.0))
    middle = PointLight(position=(64.0, 60.0, 90.0))
    with Relighter(fresh, document, images) as relighter:
        relighter.relight([corner])
        first = [kept.textures[0].size for kept in fresh._pool]
        counted = _Counted(fresh)
        relighter.relight([middle])
        relighter.read()
    assert counted.made == []
    assert (384, 2176) in first  # the corner's grid; the middle's is 256 x 1280
