"""Hard and soft shadows, across layers, with the two-sided test (DESIGN.md §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from server.scene.fields import dome_shape
from server.scene.geometry import layer_geometry
from server.scene.heights import canvas_grid, layer_heights
from server.scene.model import DirectionalLight, Layer, Material, PointLight
from server.scene.render import render_document
from server.scene.shadows import Blocker, visibility
from tests.scene.scenes import billboard_document, dome_document


def _directional(elevation_deg: float, azimuth_deg: float) -> DirectionalLight:
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    return DirectionalLight(
        direction=(math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))
    )


@pytest.mark.parametrize("azimuth", [20.0, 135.0, 250.0])
def test_dome_shadow_matches_the_back_facing_region(azimuth: float) -> None:
    """At elevation 30° the shadowed pixels are where the dome faces away, except within 2 px of the terminator."""
    size, radius = 100, 40.0
    light = _directional(30.0, azimuth)
    geometry = layer_geometry(
        Layer(id="d", channels={"shape": "s"}), {"s": dome_shape(size, size, radius)}
    )
    heights = layer_heights(geometry, Material(), light, size, size)
    solid = Blocker(heights, np.zeros((size, size)), (0.0, 0.0), (50.0, 50.0), 0.0)
    lit = visibility(solid, [solid], light, receiver=0, width=size, height=size)
    x, y = canvas_grid(size, size)
    e = np.array([math.cos(math.radians(azimuth)), math.sin(math.radians(azimuth))])
    s = (x - 50.0) * e[0] + (y - 50.0) * e[1]
    back_facing = s < -radius * math.tan(math.radians(30.0))
    # also away from the anti-aliased rim, where the boundary (and so F0) is uncertain
    judged = heights.domain & (np.abs(s + radius * math.tan(math.radians(30.0))) > 2.0)
    judged &= np.hypot(x - 50.0, y - 50.0) < radius - 2.0
    assert judged.sum() > 3000 and (back_facing & judged).sum() > 400
    assert_array_equal((lit < 0.5)[judged], back_facing[judged])


def test_raised_billboard_shadows_the_ground() -> None:
    """A billboard 30 px up under a 45° light casts its footprint 30 px away from the light."""
    light = _directional(45.0, 180.0)  # from the left: the shadow falls to the right
    document, images = billboard_document(100, [light], z=30.0)
    ground = render_document(document, images).visibility[0][0]
    assert ground[50, 70:78].max() == 0.0  # footprint x ∈ [40, 60] moved by +30
    assert ground[50, 42:58].min() == 1.0  # right under the board: the light comes from the side
    assert ground[50, 92:].min() == 1.0 and ground[20, 70:78].min() == 1.0


def test_light_below_the_back_face_passes_under_the_billboard() -> None:
    """A low light goes under a raised layer; a board standing on the ground blocks it."""
    light = PointLight(position=(-60.0, 50.0, 12.0))
    raised, images = billboard_document(100, [light], z=30.0)
    # front at z = 10, back at 10 − s2·T·D = 10 − 0.5·1·20 = 0: a box standing on the ground
    lying, lying_images = billboard_document(100, [light], z=10.0, thickness=1.0)
    lit_raised = render_document(raised, images).visibility[0][0]
    lit_lying = render_document(lying, lying_images).visibility[0][0]
    assert lit_raised[45:55, 62:95].min() == 1.0
    assert lit_lying[48:52, 62:70].max() == 0.0


def test_overhead_light_shadows_straight_down() -> None:
    """A light straight above: the vertical segment is blocked exactly under the raised board."""
    document, images = billboard_document(
        100, [DirectionalLight(direction=(0.0, 0.0, 1.0))], z=30.0
    )
    ground = render_document(document, images).visibility[0][0]
    assert ground[41:59, 41:59].max() == 0.0
    assert ground[:, :39].min() == 1.0 and ground[:, 61:].min() == 1.0


def test_soft_shadow_at_radius_zero_equals_the_hard_shadow() -> None:
    """Visibility with radius 0 is the hard shadow, whatever the ray count."""
    hard, images = dome_document(64, [PointLight(position=(-20.0, 10.0, 30.0))], 20.0, ao="off")
    soft = hard.model_copy(
        update={"render": hard.render.model_copy(update={"soft_shadow_rays": 16})}
    )
    a = render_document(hard, images).visibility[0]
    b = render_document(soft, images).visibility[0]
    for va, vb in zip(a, b, strict=True):
        assert_array_equal(va, vb)
        assert set(np.unique(va)) <= {0.0, 1.0}


def test_soft_shadow_is_monotone_in_the_radius() -> None:
    """Each pixel's visibility moves one way as the light grows, and a penumbra appears."""
    radii = [0.0, 3.0, 8.0, 16.0]
    runs = []
    for radius in radii:
        document, images = dome_document(
            64, [PointLight(position=(-20.0, 10.0, 30.0), radius_px=radius)], 20.0, ao="off"
        )
        runs.append(render_document(document, images).visibility[0][0])
    stack = np.stack(runs)
    steps = np.diff(stack, axis=0)
    rising = np.all(steps >= -1e-12, axis=0)
    falling = np.all(steps <= 1e-12, axis=0)
    assert np.all(rising | falling)
    penumbra = (stack[-1] > 0.0) & (stack[-1] < 1.0)
    assert penumbra.sum() > 50
