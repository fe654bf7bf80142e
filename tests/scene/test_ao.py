"""Ambient occlusion: horizon-based against every solid, and the divergence filter (DESIGN.md §3)."""

from __future__ import annotations

import numpy as np
import pytest

from server.scene.ao import divergence_ao, horizon_ao, multiscale_ao
from server.scene.fields import constant_shape, dome_shape
from server.scene.geometry import layer_geometry
from server.scene.heights import layer_heights
from server.scene.model import DirectionalLight, Layer, Material, Placement
from server.scene.shadows import Blocker
from server.scene.shapemap import decode_shape_map

OVERHEAD = DirectionalLight(direction=(0.0, 0.0, 1.0))


def _solid(
    image: np.ndarray, size: int, *, z: float = 0.0, placement: Placement | None = None
) -> Blocker:
    layer = Layer(id="a", channels={"shape": "s"}, z=z, placement=placement or Placement())
    geometry = layer_geometry(layer, {"s": image})
    heights = layer_heights(geometry, Material(), OVERHEAD, size, size)
    cx, cy = geometry.centre
    return Blocker(heights, np.full((size, size), z), (0.0, 0.0), (float(cx), float(cy)), z)


def test_horizon_ao_leaves_a_lone_dome_and_open_ground_unoccluded() -> None:
    """A convex dome does not occlude itself; flat ground far from everything sees the whole sky."""
    dome = _solid(dome_shape(64, 64, 24.0), 64)
    ao = horizon_ao(dome, [dome], radius_px=6.0)
    x, y = np.meshgrid(np.arange(64) + 0.5, np.arange(64) + 0.5)
    inner = np.hypot(x - 32.0, y - 32.0) < 22.0
    # what is left is the ~0.05 px ray-to-ray noise of F0 from the anti-aliased rim
    assert ao[inner].min() > 0.95 and np.median(ao[inner]) == 1.0
    assert ao[dome.heights.domain].min() > 0.85
    ground = _solid(constant_shape(64, 64, (0.0, 0.0), thickness=0.0), 64)
    assert horizon_ao(ground, [ground], radius_px=6.0).min() == 1.0


def test_horizon_ao_darkens_the_ground_around_a_dome() -> None:
    """Ground right next to a dome is occluded; farther than R_ao it is not."""
    ground = _solid(constant_shape(64, 64, (0.0, 0.0), thickness=0.0), 64)
    dome = _solid(dome_shape(40, 40, 16.0), 64, placement=Placement(x=12.0, y=12.0))
    ao = horizon_ao(ground, [ground, dome], radius_px=6.0)
    assert ao[32, 49] < 0.9  # 1.5 px outside the rim (x = 48)
    assert ao[32, 51] < 0.95
    assert ao[32, 60] == 1.0  # 12 px outside: beyond R_ao


def test_horizon_ao_of_a_raised_layer_is_weaker_than_of_a_pillar() -> None:
    """Two-sided: a board floating above the ground occludes only the band it spans."""
    ground = _solid(constant_shape(64, 64, (0.0, 0.0), thickness=0.0), 64)
    board = constant_shape(40, 40, (0.0, 0.0), thickness=0.1)
    floating = _solid(board, 64, z=20.0, placement=Placement(x=12.0, y=12.0))
    pillar_image = constant_shape(40, 40, (0.0, 0.0), thickness=1.0)
    standing = _solid(pillar_image, 64, z=20.0, placement=Placement(x=12.0, y=12.0))
    assert standing.heights.f1.min() == pytest.approx(-20.0)  # 0.5·1·40: down to the ground
    near = (32, 54)  # 2 px right of the boards' edge (x = 52)
    a_floating = horizon_ao(ground, [ground, floating], radius_px=6.0)[near]
    a_pillar = horizon_ao(ground, [ground, standing], radius_px=6.0)[near]
    assert a_pillar < a_floating < 1.0


def test_divergence_ao_darkens_concave_and_spares_convex() -> None:
    """A bowl (field pointing inward) darkens; a dome (outward) stays at 1."""
    dome = decode_shape_map(dome_shape(48, 48, 20.0))
    bowl_field = -dome.field
    domain = dome.alpha >= 0.5
    convex = divergence_ao(dome.field, domain, domain, radius_px=4.0)
    concave = divergence_ao(bowl_field, domain, domain, radius_px=4.0, strength=2.0)
    inner = domain & (np.hypot(*np.meshgrid(np.arange(48) - 23.5, np.arange(48) - 23.5)) < 14)
    assert convex[inner].min() == 1.0
    assert concave[inner].max() < 0.9
    assert concave[~domain].min() == 1.0


def test_ao_rejects_a_non_positive_radius() -> None:
    """R_ao must be positive."""
    ground = _solid(constant_shape(8, 8, (0.0, 0.0)), 8)
    with pytest.raises(ValueError, match="radius_px"):
        horizon_ao(ground, [ground], radius_px=0.0)


def test_layers_that_cast_no_shadow_occlude_no_ambient_light() -> None:
    """Clear glass (casts_shadows = False) above the ground leaves the ground's AO at 1."""
    from server.scene.render import render_document
    from tests.scene.scenes import billboard_document

    document, images = billboard_document(64, [OVERHEAD], z=3.0, thickness=0.3, ao="horizon")
    casting = render_document(document, images).ao[0]
    board = document.layers[1]
    clear = board.model_copy(
        update={"material": board.material.model_copy(update={"casts_shadows": False})}
    )
    document = document.model_copy(update={"layers": [document.layers[0], clear]})
    assert casting.min() < 0.9
    assert render_document(document, images).ao[0].min() == 1.0


def test_multiscale_ao_spares_planes_and_domes_and_darkens_next_to_a_dome() -> None:
    """A box mean of a plane is its centre value and of a dome lies below it: neither is
    darkened, not even at the dome's rim (the centroid correction); ground next to a dome
    is, less with distance, and not at all beyond R_ao of it."""
    ground = _solid(constant_shape(64, 64, (0.0, 0.0), thickness=0.0), 64)
    assert multiscale_ao(ground, [ground], radius_px=8.0).min() == 1.0
    dome = _solid(dome_shape(40, 40, 16.0), 64, placement=Placement(x=12.0, y=12.0))
    assert multiscale_ao(dome, [dome], radius_px=8.0)[dome.heights.domain].min() > 0.99
    assert np.flatnonzero(dome.heights.domain[32])[-1] == 47  # the rim on row 32
    around = multiscale_ao(ground, [ground, dome], radius_px=8.0)[32]
    assert around[49] < 0.97
    assert np.all(np.diff(around[48:53]) > 0.0)
    assert around[60] == 1.0


def test_multiscale_ao_without_casting_layers_is_one() -> None:
    ground = _solid(constant_shape(16, 16, (0.0, 0.0), thickness=0.0), 16)
    assert multiscale_ao(ground, [None], radius_px=4.0).min() == 1.0
