"""Hard shadows across layers as scans along rays from the light (the fast CPU path).

Seen from the light, a blocker sample at distance ``t`` with solid ``[z1, z0]`` blocks
every receiver whose segment to the light has, at ``t``, a height inside ``[z1, z0]``.
Writing the segment of a receiver at distance ``r`` as a single number ``Q`` makes that a
band test: for a point light ``Q = (zP − zL)/r`` against ``[(z1 − zL)/t, (z0 − zL)/t]``;
for a directional light of elevation β, along lines ``v``, ``Q = zP + v_P·tanβ`` against
``[z1 + v·tanβ, z0 + v·tanβ]``. A receiver is shadowed iff ``Q`` lies in the union of the
bands of the blocker samples between it and the light (``t < r``, and ``t < r − 1 px`` on
its own layer) — the two-sided test of DESIGN §3. For a height field (``z1 = −∞``) this is
the prefix maximum of the performance notes.

Along one ray, the bands of one stretch of one layer (consecutive inside samples) form one
interval, its prefix minimum of low ends to its prefix maximum of high ends, because the
solid varies continuously. A segmented scan keeps, at every sample, the band of the latest
stretch so far and where that stretch starts; a receiver tests the band at the sample
before it, then jumps to the sample before that stretch's start for the previous stretch's
band, ``STRETCHES`` stretches in all, so a ray that crosses a layer, leaves it and crosses
it again does not shadow what lies between. Stretches beyond those, nearer the light, are
taken as a height field: the receiver is shadowed if its value is below their highest
high end (the scan's unsegmented prefix maximum).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from server.scene.lights import parallel_direction
from server.scene.model import DirectionalLight, Light
from server.scene.rayscan import sector, segment_distance
from server.scene.shadows import (
    SELF_EXCLUSION_PX,
    Blocker,
    _exit_distance,
    _piece_hits,
    _vertical_hits,
)

STRETCHES = 4
#: The first this many px of a receiver's segment are marched exactly (band_query.frag).
NEAR_PX = 2.0
_BIG = 1e30


@dataclass(frozen=True)
class _Family:
    """Rays ``origin + s·e``, ``s = s0 + j·h``: polar about a point light's foot, or parallel."""

    kind: str
    origins: np.ndarray
    dirs: np.ndarray
    h: float
    samples: int
    s0: float = 0.0
    u0: float = 0.0
    v0: float = 0.0
    normal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    d: np.ndarray = field(default_factory=lambda: np.zeros(2))
    tan: float = 0.0
    foot: np.ndarray = field(default_factory=lambda: np.zeros(2))
    z: float = math.inf
    dtheta: float = 1.0
    theta0: float = 0.0
    wrap: bool = True


def ray_family(
    light: Light, width: int, height: int, oversample: float, angular: float = 1.0
) -> _Family:
    """The ray family covering the canvas: origins, directions, first sample, step, count
    (polar rays ``angular`` per sample spacing at their far end: Quality.angular)."""
    h = 1.0 / oversample
    corners = np.array([[0.0, 0.0], [width, 0.0], [0.0, height], [width, height]])
    if isinstance(light, DirectionalLight):
        d = np.array(parallel_direction(light, 90.0))
        wz = light.direction[2]
        norm = math.hypot(*light.direction[:2])
        normal = np.array([-d[1], d[0]])
        u, v = corners @ normal, corners @ d
        lines = math.ceil((u.max() - u.min()) / h) + 2
        origins = (u.min() + h * np.arange(lines))[:, None] * normal + (v.min() - h) * d
        samples = math.ceil((v.max() - v.min()) / h) + 3
        return _Family(
            "parallel",
            origins,
            np.broadcast_to(d, (lines, 2)),
            h,
            samples,
            u0=float(u.min()),
            v0=float(v.min()) - h,
            normal=normal,
            d=d,
            tan=wz / norm,
        )
    foot = np.array(light.position[:2], dtype=np.float64)
    r_max = float(np.max(np.linalg.norm(corners - foot, axis=1))) + 1.0
    outside = not (0.0 <= foot[0] <= width and 0.0 <= foot[1] <= height)
    if outside:
        # only the sector of angles the canvas subtends (a far light needs few rays)
        theta0, dtheta, count = sector(corners, foot, r_max, oversample * angular)
        # and from a sample before the canvas's nearest point (nothing nearer casts)
        edges = [(0, 1), (1, 3), (3, 2), (2, 0)]
        r_min = min(segment_distance(foot, corners[i], corners[j]) for i, j in edges)
        s0 = max(0.0, r_min - h)
    else:
        count = 2 * math.ceil(math.pi * r_max * oversample * angular)
        theta0, dtheta, s0 = 0.0, 2.0 * math.pi / count, 0.0
    theta = theta0 + dtheta * np.arange(count)
    dirs = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    samples = math.ceil((r_max - s0) / h) + 2
    return _Family(
        "polar",
        np.broadcast_to(foot, (count, 2)),
        dirs,
        h,
        samples,
        s0=s0,
        foot=foot,
        z=float(light.position[2]),
        dtheta=dtheta,
        theta0=theta0,
        wrap=not outside,
    )


def _bands(
    blocker: Blocker,
    family: _Family,
    x: np.ndarray,
    y: np.ndarray,
    s: np.ndarray,
    width: int,
    height: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inside flags and band ends of one layer's solid at the ray samples."""
    inside, bottom, top = blocker.solid_at(x, y)
    inside &= (x >= 0.0) & (x <= width) & (y >= 0.0) & (y <= height)
    if family.kind == "parallel":
        shift = (family.v0 + s) * family.tan
        return inside, bottom + shift, top + shift
    z_light = family.z
    t = np.maximum(s, 1e-9)
    inside &= s > 1e-9
    return inside, (bottom - z_light) / t, (top - z_light) / t


def _stretch_scan(inside: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> dict[str, np.ndarray]:
    """The segmented scan along axis 1 (band_step.frag): per sample, the prefix min of
    ``lo`` and max of ``hi`` over the latest stretch so far (``_BIG`` / ``-_BIG`` before any),
    the sample where that stretch starts (-1 before any) and the unsegmented prefix max of
    ``hi`` (``older``)."""
    starts = inside.copy()
    starts[:, 1:] &= ~inside[:, :-1]
    index = np.broadcast_to(np.arange(inside.shape[1]), inside.shape)
    start = np.maximum.accumulate(np.where(starts, index, -1), axis=1)
    low = np.where(inside, lo, _BIG)
    high = np.where(inside, hi, -_BIG)
    older = np.maximum.accumulate(high, axis=1)
    # the running min / max restart at each stretch start: sample by sample, in place, on
    # the transposed (contiguous) arrays, carrying the previous sample's where none starts
    seg_low, seg_high, carry = low.T.copy(), high.T.copy(), ~starts.T
    for j in range(1, seg_low.shape[0]):
        np.minimum(seg_low[j], seg_low[j - 1], out=seg_low[j], where=carry[j])
        np.maximum(seg_high[j], seg_high[j - 1], out=seg_high[j], where=carry[j])
    return {"low": seg_low.T, "high": seg_high.T, "start": start, "older": older}


def _queries(solid: Blocker, family: _Family) -> dict[str, np.ndarray]:
    """Per receiving pixel of one layer: its ray, the last sample before it (and before
    it less 1 px), and its band value ``Q``."""
    support = solid.heights.support
    rows, cols = np.nonzero(support)
    x, y = cols + 0.5, rows + 0.5
    z = solid.base[support] + solid.heights.f0[support]
    h = family.h
    rays = family.origins.shape[0]
    if family.kind == "parallel":
        normal, d = family.normal, family.d
        a = np.rint((x * normal[0] + y * normal[1] - family.u0) / h).astype(np.int64)
        v = x * d[0] + y * d[1]
        dist = v - family.v0
        q = z + v * family.tan
        vertical = np.zeros(x.shape, dtype=bool)
    else:
        foot = family.foot
        dx, dy = x - foot[0], y - foot[1]
        dist = np.hypot(dx, dy)
        theta = np.arctan2(dy, dx)
        if family.wrap:
            a = np.rint(np.mod(theta, 2.0 * math.pi) / family.dtheta).astype(np.int64) % rays
        else:
            rel = np.angle(np.exp(1j * (theta - family.theta0)))
            a = np.rint(rel / family.dtheta).astype(np.int64)
        vertical = dist < 1e-9
        q = (z - family.z) / np.maximum(dist, 1e-9)
    before = np.ceil((dist - family.s0 - NEAR_PX) / h).astype(np.int64) - 1
    return {
        "rows": rows,
        "cols": cols,
        "x": x,
        "y": y,
        "z": z,
        "ray": np.clip(a, 0, rays - 1),
        "q": q,
        "before": before,
        "before_own": before,
        # the march next to the receiver ends exactly at the last band sample used
        "near": np.where(before >= 0, dist - (family.s0 + h * before), np.inf),
        "vertical": vertical,
    }


def scan_visibilities(
    solids: Sequence[Blocker],
    casting: Sequence[Blocker | None],
    receives: Sequence[bool],
    light: Light,
    *,
    width: int,
    height: int,
    oversample: float = 2.0,
    angular: float = 1.0,
) -> list[np.ndarray]:
    """Hard-shadow visibility of one light on every layer, by band scans along rays.

    Parameters
    ----------
    solids : sequence of Blocker
        Every layer's solid for this light (their front surfaces hold the receivers).
    casting : sequence of Blocker or None
        The solids that cast shadows (None: the layer casts none).
    receives : sequence of bool
        Which layers receive shadows (others get all ones).
    light : PointLight or DirectionalLight
    width, height : int
        Canvas size; only what lies on the canvas casts shadows.
    oversample : float
        Ray samples per pixel, along and across rays.
    angular : float
        Polar rays per sample spacing at their far end (Quality.angular).

    Returns
    -------
    list of ndarray of shape (height, width), 1 = lit
    """
    if isinstance(light, DirectionalLight) and math.hypot(*light.direction[:2]) < 1e-6:
        raise ValueError("light: straight overhead; every segment is vertical (use the march)")
    family = ray_family(light, width, height, oversample, angular)
    queries = [
        _queries(solid, family) if ok else None for solid, ok in zip(solids, receives, strict=True)
    ]
    blocked = [np.zeros(q["q"].shape, dtype=bool) if q is not None else None for q in queries]
    rays = family.origins.shape[0]
    samples = family.samples
    step = max(1, 1_500_000 // samples)
    s = family.s0 + family.h * np.arange(samples)
    for begin in range(0, rays, step):
        end = min(rays, begin + step)
        o = family.origins[begin:end]
        e = family.dirs[begin:end]
        x = o[:, 0:1] + s[None, :] * e[:, 0:1]
        y = o[:, 1:2] + s[None, :] * e[:, 1:2]
        for k, blocker in enumerate(casting):
            if blocker is None:
                continue
            scanned = _stretch_scan(*_bands(blocker, family, x, y, s, width, height))
            for r, query in enumerate(queries):
                hits = blocked[r]
                if query is None or hits is None:
                    continue
                _answer(query, hits, scanned, begin, end, own=(k == r), samples=samples)
    out = []
    for index, query in enumerate(queries):
        vis = np.ones((height, width))
        if query is not None:
            hit = blocked[index]
            assert hit is not None
            hit |= _near_hits(query, index, casting, family, width, height) & ~query["vertical"]
            if np.any(query["vertical"]):
                v = query["vertical"]
                top = np.full(int(v.sum()), family.z)
                hit[v] = _vertical_hits(
                    index,
                    casting,
                    query["x"][v],
                    query["y"][v],
                    query["z"][v],
                    top,
                    np.zeros(int(v.sum())),
                    (int(v.sum()), 1),
                )[:, 0]
            vis[query["rows"], query["cols"]] = np.where(hit, 0.0, 1.0)
        out.append(vis)
    return out


def _answer(
    query: dict[str, np.ndarray],
    blocked: np.ndarray,
    scanned: dict[str, np.ndarray],
    begin: int,
    end: int,
    *,
    own: bool,
    samples: int,
) -> None:
    """Mark the receivers on rays ``begin .. end`` whose value lies in a band before them:
    the latest ``STRETCHES`` stretches' bands, each found from the one after it by a jump to
    the sample before its start, and below the highest band of the stretches before those."""
    mine = (query["ray"] >= begin) & (query["ray"] < end) & ~query["vertical"]
    if not np.any(mine):
        return
    ray = query["ray"][mine] - begin
    q = query["q"][mine]
    j = np.clip(query["before_own" if own else "before"][mine], -1, samples - 1)
    hit = np.zeros(q.shape, dtype=bool)
    for _ in range(STRETCHES):
        valid = j >= 0
        at = (ray, np.maximum(j, 0))
        hit |= valid & (scanned["low"][at] <= q) & (q <= scanned["high"][at])
        j = np.where(valid, scanned["start"][at] - 1, -1)
    valid = j >= 0
    hit |= valid & (q <= scanned["older"][ray, np.maximum(j, 0)])
    blocked[mine] |= hit


def _near_hits(
    query: dict[str, np.ndarray],
    receiver: int,
    casting: Sequence[Blocker | None],
    family: _Family,
    width: int,
    height: int,
    step_px: float = 0.5,
) -> np.ndarray:
    """The march of ``shadows.visibility`` over the start of each receiver's own segment, up
    to ``query["near"]`` (band_query.frag): other layers from t = 0, its own from the
    self-exclusion. The nearest ray's samples lie up to h/2 to the side and h along, which
    decides terminators and contacts differently from the march."""
    x, y, z = query["x"], query["y"], query["z"]
    if family.kind == "parallel":
        ex, ey = np.full(x.shape, -family.d[0]), np.full(x.shape, -family.d[1])
        slope = np.full(x.shape, family.tan)
        reach = _exit_distance(x, y, ex, ey, width, height)
    else:
        ox, oy = family.foot[0] - x, family.foot[1] - y
        t_light = np.maximum(np.hypot(ox, oy), 1e-9)
        ex, ey = ox / t_light, oy / t_light
        slope = (family.z - z) / t_light
        reach = np.minimum(t_light, _exit_distance(x, y, ex, ey, width, height))
    end = np.minimum(reach, query["near"])
    hit = np.zeros(x.shape, dtype=bool)
    steps = int(math.ceil(float(end.max(initial=0.0)) / step_px))
    for k, blocker in enumerate(casting):
        if blocker is None:
            continue
        previous = blocker.solid_at(x, y)
        for s in range(steps):
            t_a = s * step_px
            t_b = np.minimum(end, t_a + step_px)
            now = blocker.solid_at(x + t_b * ex, y + t_b * ey)
            if k != receiver or t_a >= SELF_EXCLUSION_PX:
                z_a, z_b = (z + t_a * slope)[:, None], (z + t_b * slope)[:, None]
                hit |= _piece_hits(previous, now, z_a, z_b)[:, 0] & (t_b > t_a)
            previous = now
    return hit
