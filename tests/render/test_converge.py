"""Converging at rest (server/render/converge.py): frames that add AO directions and soft
rays while the light rests, against one frame that traces them all and the dense oracle."""

from __future__ import annotations

import numpy as np
import pytest

from server.render.converge import complete, frames_needed, phase_order
from server.render.frame import Frame
from server.render.quality import LEVELS
from server.render.relight import Relighter
from server.scene.demo import build_demo
from server.scene.model import Document
from server.scene.render import render_document

N = 64


def test_phases_come_grid_by_grid() -> None:
    """Each whole prefix (1, 3, 9, 27 phases) is an evenly spaced grid with the middle."""
    assert [frames_needed(8, 64), frames_needed(16, 256), frames_needed(64, 64)] == [9, 27, 1]
    order = phase_order(27)
    assert sorted(order) == list(range(27))
    for size in (1, 3, 9, 27):
        taken = sorted((j + 0.5) / 27 for j in order[:size])
        assert np.allclose(taken, (np.arange(size) + 0.5) / size)
    assert [f for f in range(1, 30) if complete(f)] == [1, 3, 9, 27]


def _scene(**render: object) -> tuple[Document, dict[str, np.ndarray]]:
    """The demo at N² (a soft point light and a hard directional one, horizon AO)."""
    document, images = build_demo(N)
    settings = document.render.model_copy(update=render)
    return document.model_copy(update={"render": settings}), images


def test_three_frames_at_rest_trace_three_times_the_directions_and_rays(gl_frame: Frame) -> None:
    """After 3 frames of D directions and R rays, the means are one frame's of 3·D and 3·R."""
    document, images = _scene(ao_directions=8, soft_shadow_rays=8)
    with Relighter(gl_frame, document, images) as relighter:
        relighter.relight()
        assert relighter.rest_frames == 81  # 8 rays a frame: 81 frames to 256 or more
        assert relighter.converge() and not relighter.rest_complete
        assert relighter.converge() and relighter.rest_complete
        rested = relighter.passes()
    dense, _ = _scene(ao_directions=24, soft_shadow_rays=24)
    with Relighter(gl_frame, dense, images) as relighter:
        relighter.relight()
        one = relighter.passes()
    assert np.abs(rested.ao - one.ao).max() <= 1e-5
    assert np.abs(rested.visibility - one.visibility).max() <= 1e-5
    # and the frames did move: a frame of 8 alone is not that
    with Relighter(gl_frame, document, images) as relighter:
        relighter.relight()
        single = relighter.passes()
    assert np.abs(single.visibility - one.visibility).max() > 0.02  # a ray of 24 at least
    assert np.abs(single.ao - one.ao).max() > 0.01


def test_at_a_reduced_level_nothing_is_left_to_add(gl_frame: Frame) -> None:
    document, images = _scene()
    with Relighter(gl_frame, document, images, quality=LEVELS[-1]) as relighter:
        with pytest.raises(RuntimeError, match="call relight first"):
            relighter.converge()
        relighter.relight()
        assert relighter.rest_frames == 1
        assert not relighter.converge()


def test_the_demo_at_rest_closes_in_on_the_dense_oracle(gl_frame: Frame) -> None:
    """96² demo (soft point light, horizon AO, glass): against the numpy oracle at 64 AO
    directions and 256 soft rays, each image shown at rest is closer than the last, the
    last within 0.5/255 and at most a third of the ordinary frame's error."""
    document, images = build_demo(96)
    dense = document.render.model_copy(update={"ao_directions": 64, "soft_shadow_rays": 256})
    oracle = render_document(document.model_copy(update={"render": dense}), images).rgba

    def err(rgba: np.ndarray) -> float:
        return float(np.abs(np.clip(rgba, 0.0, 1.0) - np.clip(oracle, 0.0, 1.0)).mean() * 255)

    with Relighter(gl_frame, document, images) as relighter:
        relighter.relight()
        shown = [err(relighter.read())]
        while relighter.converge():
            if relighter.rest_complete:
                shown.append(err(relighter.read()))
        assert relighter.rest_frames == 27
    assert len(shown) == 4
    assert all(later < earlier for earlier, later in zip(shown, shown[1:], strict=False))
    assert shown[-1] <= 0.5
    assert shown[-1] <= shown[0] / 3
