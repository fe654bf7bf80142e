"""Analytic shape maps: domes, constant slopes and rotational (impossible) fields.

They are the oracles of DESIGN.md §2 and the raw material of the demo document.
Each returns an RGBA float64 shape map in [0, 1] (GL convention, blue = thickness),
the same thing a painted PNG decodes to, with an anti-aliased domain edge.
"""

from __future__ import annotations

import numpy as np

from server.scene.shapemap import gl_to_scene


def _grid(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    if rows < 1 or cols < 1:
        raise ValueError(f"rows, cols: expected a positive size, got {rows}×{cols}")
    return np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5)


def _pack(field: np.ndarray, thickness: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Scene-frame field, thickness and alpha → RGBA float in [0, 1]."""
    gl = gl_to_scene(field[..., 0], field[..., 1])
    return np.stack(
        [
            (np.clip(gl[..., 0], -1.0, 1.0) + 1.0) / 2.0,
            (np.clip(gl[..., 1], -1.0, 1.0) + 1.0) / 2.0,
            np.clip(thickness, 0.0, 1.0),
            np.clip(alpha, 0.0, 1.0),
        ],
        axis=-1,
    )


def disk_alpha(rows: int, cols: int, centre: tuple[float, float], radius: float) -> np.ndarray:
    """Anti-aliased disk: alpha falls from 1 to 0 over one pixel, 0.5 at ``radius``."""
    x, y = _grid(rows, cols)
    rho = np.hypot(x - centre[0], y - centre[1])
    return np.clip(radius - rho + 0.5, 0.0, 1.0)


def dome_shape(
    rows: int,
    cols: int,
    radius: float,
    centre: tuple[float, float] | None = None,
    thickness: float = 0.5,
) -> np.ndarray:
    """The conservative disk field ``N = (p − o)/R``: a paraboloid dome.

    Its heights are ``(R² − |p − o|²)/(2R)`` for every light. Thickness falls from
    ``thickness`` at the centre to 0 at the rim.

    Returns
    -------
    ndarray of shape (rows, cols, 4), float64
    """
    if radius <= 0.0:
        raise ValueError(f"radius: expected a positive radius, got {radius!r}")
    o = centre if centre is not None else (cols / 2.0, rows / 2.0)
    x, y = _grid(rows, cols)
    field = np.stack([(x - o[0]) / radius, (y - o[1]) / radius], axis=-1)
    rho2 = (x - o[0]) ** 2 + (y - o[1]) ** 2
    t = thickness * np.clip(1.0 - rho2 / radius**2, 0.0, 1.0)
    return _pack(field, t, disk_alpha(rows, cols, o, radius))


def rotational_shape(
    rows: int,
    cols: int,
    radius: float,
    k: float = 0.8,
    centre: tuple[float, float] | None = None,
    thickness: float = 0.3,
) -> np.ndarray:
    """The rotational field ``N = k·(−(y − oy), x − ox)/R`` on a disk: pure curl.

    No height has this gradient; along a ray with direction ``d`` the height is
    ``F0 = −(k/R)·c⊥·|p − p0|`` with ``c⊥ = (px − ox)·dy − (py − oy)·dx``.
    """
    o = centre if centre is not None else (cols / 2.0, rows / 2.0)
    x, y = _grid(rows, cols)
    field = np.stack([-k * (y - o[1]) / radius, k * (x - o[0]) / radius], axis=-1)
    return _pack(field, np.full((rows, cols), thickness), disk_alpha(rows, cols, o, radius))


def constant_shape(
    rows: int,
    cols: int,
    field: tuple[float, float],
    box: tuple[float, float, float, float] | None = None,
    thickness: float = 0.2,
) -> np.ndarray:
    """A constant field on the rectangle ``box = (x0, y0, x1, y1)`` (default: the image).

    Heights are ``F0 = −N·(p − p0)`` with ``p0`` the box boundary toward the light.
    """
    x0, y0, x1, y1 = box if box is not None else (0.0, 0.0, float(cols), float(rows))
    x, y = _grid(rows, cols)
    coverage_x = np.clip(np.minimum(x - x0, x1 - x) + 0.5, 0.0, 1.0)
    coverage_y = np.clip(np.minimum(y - y0, y1 - y) + 0.5, 0.0, 1.0)
    n = np.broadcast_to(np.array(field, dtype=np.float64), (rows, cols, 2))
    return _pack(n, np.full((rows, cols), thickness), coverage_x * coverage_y)


def ring_shape(
    rows: int,
    cols: int,
    inner: float,
    outer: float,
    twist: float = 0.35,
    centre: tuple[float, float] | None = None,
    thickness: float = 0.4,
) -> np.ndarray:
    """A tube bent into a ring whose field also turns around it: an endless staircase.

    Across the tube the field is a dome profile (outward from the tube's mid-line);
    along it a constant tangential part ``twist`` climbs forever, which no height can
    do: the field has curl, so each light sees its own solid.

    Parameters
    ----------
    inner, outer : float
        Radii of the ring's edges in pixels, ``0 < inner < outer``.
    twist : float
        Tangential component (counter-clockwise on screen), in [−1, 1].
    """
    if not 0.0 < inner < outer:
        raise ValueError(f"inner, outer: expected 0 < inner < outer, got {inner}, {outer}")
    o = centre if centre is not None else (cols / 2.0, rows / 2.0)
    x, y = _grid(rows, cols)
    dx, dy = x - o[0], y - o[1]
    rho = np.maximum(np.hypot(dx, dy), 1e-9)
    radial = np.stack([dx / rho, dy / rho], axis=-1)
    tangent = np.stack([dy / rho, -dx / rho], axis=-1)
    mid, half = (inner + outer) / 2.0, (outer - inner) / 2.0
    across = np.clip((rho - mid) / half, -1.0, 1.0) * 0.9
    field = across[..., None] * radial + twist * tangent
    alpha = np.clip(np.minimum(outer - rho, rho - inner) + 0.5, 0.0, 1.0)
    t = thickness * np.clip(1.0 - ((rho - mid) / half) ** 2, 0.0, 1.0)
    return _pack(field, t, alpha)
