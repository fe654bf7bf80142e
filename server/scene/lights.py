"""Light geometry: ray directions in the canvas plane and 3D light vectors.

For a point light the rays in the canvas plane start at its foot ``(x, y)``; for a
directional light they are parallel, ``d = −ω_xy/|ω_xy|`` (DESIGN.md §2).
"""

from __future__ import annotations

import math

import numpy as np

from server.scene.model import DirectionalLight, Light, PointLight

#: Below this horizontal distance (px) from a point light's foot, or this |ω_xy| for a
#: directional light, the ray direction is undefined and ``default_ray_angle_deg`` is used.
DEGENERATE_PX = 1e-6
OVERHEAD_XY = 1e-6


#: Rays for AO and ordering when a document has no light: straight overhead, so the
#: document's ``default_ray_angle_deg`` gives their direction.
OVERHEAD = DirectionalLight(direction=(0.0, 0.0, 1.0))


def default_direction(angle_deg: float) -> tuple[float, float]:
    """Unit ray direction for ``default_ray_angle_deg`` (scene frame: 90° points down)."""
    theta = math.radians(angle_deg)
    return math.cos(theta), math.sin(theta)


def parallel_direction(
    light: DirectionalLight, default_ray_angle_deg: float
) -> tuple[float, float]:
    """The common ray direction ``d = −ω_xy/|ω_xy|`` of a directional light (the default
    angle's direction when it is straight overhead)."""
    wx, wy, _ = light.direction
    norm = math.hypot(wx, wy)
    if norm < OVERHEAD_XY:
        return default_direction(default_ray_angle_deg)
    return -wx / norm, -wy / norm


def ray_directions(
    light: Light, x: np.ndarray, y: np.ndarray, default_ray_angle_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction ``d`` from the ray centre toward each point ``(x, y)``.

    Parameters
    ----------
    light : PointLight or DirectionalLight
    x, y : ndarray of equal shape S
        Canvas points (pixels).
    default_ray_angle_deg : float
        Direction used where ``d`` is undefined: at a point light's foot, or for a
        directional light straight overhead.

    Returns
    -------
    dx, dy : ndarray of shape S, float64
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    fallback = default_direction(default_ray_angle_deg)
    if isinstance(light, DirectionalLight):
        d = parallel_direction(light, default_ray_angle_deg)
        return np.full(x.shape, d[0]), np.full(x.shape, d[1])
    ox = x - light.position[0]
    oy = y - light.position[1]
    dist = np.hypot(ox, oy)
    degenerate = dist < DEGENERATE_PX
    safe = np.where(degenerate, 1.0, dist)
    return (
        np.where(degenerate, fallback[0], ox / safe),
        np.where(degenerate, fallback[1], oy / safe),
    )


def light_vectors(
    light: Light, x: np.ndarray, y: np.ndarray, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors from 3D points toward the light, and the distance to it.

    Returns
    -------
    l : ndarray of shape S + (3,)
    distance : ndarray of shape S (``inf`` for a directional light)
    """
    x = np.asarray(x, dtype=np.float64)
    if isinstance(light, DirectionalLight):
        toward = np.broadcast_to(np.array(light.direction), x.shape + (3,)).copy()
        return toward, np.full(x.shape, np.inf)
    assert isinstance(light, PointLight)
    delta = np.stack(
        [
            light.position[0] - x,
            light.position[1] - np.asarray(y),
            light.position[2] - np.asarray(z),
        ],
        axis=-1,
    )
    distance = np.linalg.norm(delta, axis=-1)
    safe = np.where(distance > 0.0, distance, 1.0)
    toward = np.where(
        (distance > 0.0)[..., None], delta / safe[..., None], np.array([0.0, 0.0, 1.0])
    )
    return toward, distance
