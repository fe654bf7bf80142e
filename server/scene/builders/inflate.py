"""Silhouette inflation (DESIGN.md §6): a dome-like shape map from the alpha mask alone.

Lumo's method: at the rim the field is the outward normal of the silhouette (for a dome
``h``, ``N = −∇h`` points outward and down the slope), and inside it is the harmonic
interpolation of those rim values, one Laplace solve per component. For a disk this is
exactly the conservative field ``N = (p − o)/R``, the paraboloid dome of DESIGN.md §2;
for other outlines it is a smooth pillow, not necessarily the gradient of any height.
Such a field makes long spikes sink below the canvas for some lights (a star's tips
under a light over its centre); ``conservative`` swaps it for the gradient of its
least-squares height. The thickness is a round profile of the distance to the silhouette.

The domain is the input's alpha, or what is left after removing a key colour; its
anti-aliased edge is kept as the output alpha, so the boundary stays sub-pixel. The
solves are conjugate gradients preconditioned by a smoothed-aggregation multigrid
V-cycle: a handful of iterations at any size, and a bounded number in any case.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Self

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy import ndimage, sparse  # type: ignore[import-untyped]
from scipy.sparse import linalg as sparse_linalg  # type: ignore[import-untyped]

from server.scene.builders.base import (
    BuildError,
    Built,
    Progress,
    check_inputs,
    luminance,
    report_progress,
)
from server.scene.heights import INSIDE
from server.scene.model import Rgb
from server.scene.shapemap import ShapeField

#: Unknowns up to which the coarsest multigrid level is factorised (its
#: smoothed-aggregation stencils are wide, so its factors are nearly dense).
_DIRECT_MAX = 256
#: Conjugate-gradient stop: relative residual, and a bound so that no solve can hang.
_CG_RTOL = 1e-6
_CG_MAXITER = 200
#: Damped-Jacobi weights, times 1/(ρ̂·a_ii): the smoother's (4/3 as in smoothed
#: aggregation) and the prolongation smoother's (below 1, see :func:`_hierarchy`).
_SMOOTHER_DAMPING = 4.0 / 3.0
_PROLONGATION_DAMPING = 0.9
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


class InflateParams(BaseModel):
    """Parameters of :func:`build_inflate`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    background: Literal["alpha", "key"] = Field(
        "alpha",
        description="What marks the background: the image's alpha channel, or a key colour "
        "(pixels close to key_color become transparent).",
    )
    key_color: Rgb | None = Field(
        None,
        description="RGB in [0, 1] of the background to remove; required when background is 'key'.",
    )
    tolerance: float = Field(
        0.1,
        ge=0.0,
        le=1.0,
        description="Colour distance to key_color (RGB distance / √3, so 1 spans black to "
        "white) up to which a pixel is background.",
    )
    softness: float = Field(
        0.1,
        ge=0.0,
        le=1.0,
        description="Width of the ramp beyond tolerance over which keyed pixels go from "
        "transparent to opaque (anti-aliased edges); 0 cuts hard.",
    )
    slope: float = Field(
        1.0,
        gt=0.0,
        le=1.0,
        description="|N| at the silhouette: 1 makes the rim vertical, smaller values give a "
        "lower dome (heights scale with it).",
    )
    flatness: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="0 gives the plain harmonic dome; toward 1 the top flattens and the "
        "slope gathers at the rim, like a cushion.",
    )
    smoothing_px: float = Field(
        1.5,
        ge=0.0,
        le=64.0,
        description="Gaussian blur (sigma, in pixels) of the silhouette's signed distance: "
        "removes pixel staircase and small notches from the rim normals and the thickness.",
    )
    conservative: bool = Field(
        False,
        description="Replace the field by its conservative part (the gradient of one "
        "height): every light then sees the same solid, and thin spikes no longer sink "
        "below the canvas, at the cost of Lumo's softer, view-dependent shading.",
    )
    detail: float = Field(
        0.0,
        ge=0.0,
        le=64.0,
        description="Luminance detail added on top: the field gains detail × (−∇ luminance), "
        "so bright strokes bulge by about `detail` pixels per unit of luminance; 0 = none.",
    )
    detail_blur_px: float = Field(
        1.0,
        ge=0.5,
        le=64.0,
        description="Gaussian blur (sigma, in pixels) of the luminance before its gradient "
        "is taken; larger keeps only broader detail.",
    )

    @model_validator(mode="after")
    def _key_color_goes_with_key(self) -> Self:
        if self.background == "key" and self.key_color is None:
            raise ValueError("key_color is required when background is 'key'")
        if self.background == "alpha" and self.key_color is not None:
            raise ValueError("key_color is only used when background is 'key'")
        return self


def _coverage(image: np.ndarray, params: InflateParams) -> np.ndarray:
    """Output alpha: the input's alpha, times a ramp away from the key colour if keyed."""
    alpha = image[..., 3]
    if params.key_color is None:
        return alpha.copy()
    distance = np.linalg.norm(image[..., :3] - np.array(params.key_color), axis=-1) / np.sqrt(3)
    if params.softness == 0.0:
        keep = (distance > params.tolerance).astype(np.float64)
    else:
        keep = np.clip((distance - params.tolerance) / params.softness, 0.0, 1.0)
    return alpha * keep


def _signed_distances(alpha: np.ndarray, smoothing_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance to the silhouette in pixels (negative inside), as is and smoothed.

    Pixels next to the boundary take ``0.5 − alpha`` (exact for a one-pixel anti-aliasing
    ramp), the others the distance transform of the ``alpha ≥ 0.5`` mask. The image is
    padded with background first, so the image edge is a boundary like any other.
    """
    margin = int(np.ceil(4.0 * smoothing_px)) + 2
    padded = np.pad(alpha, margin)
    inside = padded >= INSIDE
    coarse = np.where(
        inside,
        0.5 - ndimage.distance_transform_edt(inside),
        ndimage.distance_transform_edt(~inside) - 0.5,
    )
    exact = np.where(np.abs(coarse) <= 0.5, 0.5 - padded, coarse)
    smooth = ndimage.gaussian_filter(exact, smoothing_px) if smoothing_px > 0.0 else exact
    crop = (slice(margin, -margin), slice(margin, -margin))
    return exact[crop], smooth[crop]


def _rim_normals(distance: np.ndarray) -> np.ndarray:
    """Unit outward normals ``∇d/|∇d|`` (scene frame), shape (rows, cols, 2)."""
    d_rows, d_cols = np.gradient(distance)
    gradient = np.stack([d_cols, d_rows], axis=-1)
    length = np.linalg.norm(gradient, axis=-1, keepdims=True)
    return gradient / np.maximum(length, 1e-9)


def _thickness(distance: np.ndarray) -> np.ndarray:
    """Round profile ``sqrt(d(2R − d))/R`` of the depth ``d`` inside; 1 at the deepest."""
    depth = np.maximum(-distance, 0.0)
    deepest = float(depth.max())
    if deepest <= 0.0:
        return np.zeros(distance.shape)
    return np.sqrt(depth * (2.0 * deepest - depth)) / deepest


def _laplace_matrix(interior: np.ndarray) -> sparse.csr_matrix:
    """The 5-point ``−Δ`` on the interior pixels (row k: the k-th in row-major order),
    with the neighbours off the interior left to :func:`_boundary_sum` (Dirichlet)."""
    cols = interior.shape[1]
    flat = np.flatnonzero(interior)
    count = flat.size
    index = np.full(interior.size, -1)
    index[flat] = np.arange(count)
    rows_at, cols_at, entries = [np.arange(count)], [np.arange(count)], [np.full(count, 4.0)]
    # interior pixels never touch the image border, so the flat offsets never wrap
    for offset in (1, -1, cols, -cols):
        unknown = index[flat + offset]
        linked = unknown >= 0
        rows_at.append(np.flatnonzero(linked))
        cols_at.append(unknown[linked])
        entries.append(np.full(int(linked.sum()), -1.0))
    return sparse.csr_matrix(
        (np.concatenate(entries), (np.concatenate(rows_at), np.concatenate(cols_at))),
        shape=(count, count),
    )


def _boundary_sum(values: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """The Dirichlet part of the right-hand side: at each interior pixel, the sum of
    ``values`` (rows, cols, k) over its 4-neighbours off the interior; shape (n, k)."""
    known = np.where(interior[..., None], 0.0, values)
    total = sum(np.roll(known, shift, axis) for shift in (1, -1) for axis in (0, 1))
    return np.asarray(total)[interior]


@dataclass(frozen=True)
class _Level:
    """One level of the multigrid hierarchy: its matrix, Jacobi weights and the
    prolongation from the next coarser level."""

    matrix: sparse.csr_matrix
    weight: np.ndarray
    prolongation: sparse.csr_matrix


def _inverse_diagonal(matrix: sparse.csr_matrix) -> np.ndarray:
    """``1/(ρ̂·a_ii)``, with ρ̂ = max_i Σ_j |a_ij|/a_ii ≥ ρ(D⁻¹A) (Gershgorin)."""
    diagonal = matrix.diagonal()
    bound = float(np.max(abs(matrix).sum(axis=1).A1 / diagonal))
    return 1.0 / (bound * diagonal)


def _aggregates(mask: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Piecewise-constant prolongation onto 2×2 blocks of the unknowns in ``mask``.

    Returns the (n, n_coarse) matrix and the coarse mask (blocks holding an unknown),
    whose row-major order is the coarse unknowns' order.
    """
    rows, cols = np.nonzero(mask)
    half_cols = (mask.shape[1] + 1) // 2
    blocks, parent = np.unique((rows // 2) * half_cols + cols // 2, return_inverse=True)
    coarse = np.zeros(((mask.shape[0] + 1) // 2) * half_cols, dtype=bool)
    coarse[blocks] = True
    aggregate = sparse.csr_matrix(
        (np.ones(rows.size), (np.arange(rows.size), parent)), shape=(rows.size, blocks.size)
    )
    return aggregate, coarse.reshape(-1, half_cols)


def _hierarchy(
    matrix: sparse.csr_matrix, interior: np.ndarray
) -> tuple[list[_Level], sparse_linalg.SuperLU]:
    """Smoothed-aggregation multigrid levels down to one small enough to factorise.

    Each level halves the grid, so there are at most log2 of the image size of them.
    """
    levels: list[_Level] = []
    mask = interior
    while matrix.shape[0] > _DIRECT_MAX:
        inverse = _inverse_diagonal(matrix)
        aggregate, mask = _aggregates(mask)
        # Smoothing the prolongation with I − c·D⁻¹A/ρ̂, c < 1, keeps that operator's
        # eigenvalues in [1 − c, 1): P has full rank and the coarse matrix stays definite.
        damped = sparse.diags(_PROLONGATION_DAMPING * inverse) @ (matrix @ aggregate)
        prolongation = (aggregate - damped).tocsr()
        weight = _SMOOTHER_DAMPING * inverse
        levels.append(_Level(matrix, weight, prolongation))
        matrix = (prolongation.T @ matrix @ prolongation).tocsr()
    return levels, sparse_linalg.splu(matrix.tocsc())


def _v_cycle(
    levels: list[_Level], coarsest: sparse_linalg.SuperLU, residual: np.ndarray
) -> np.ndarray:
    """One symmetric V-cycle (a Jacobi sweep before and after each coarse correction)."""
    if not levels:
        return np.asarray(coarsest.solve(residual))
    level, weight = levels[0], levels[0].weight[:, None]
    correction = weight * residual
    coarse = level.prolongation.T @ (residual - level.matrix @ correction)
    correction = correction + level.prolongation @ _v_cycle(levels[1:], coarsest, coarse)
    return correction + weight * (residual - level.matrix @ correction)


def _conjugate_gradients(
    matrix: sparse.csr_matrix,
    hierarchy: tuple[list[_Level], sparse_linalg.SuperLU],
    rhs: np.ndarray,
) -> tuple[np.ndarray, int, float]:
    """Multigrid-preconditioned CG for the columns of ``rhs`` (n, k) at once, from zero.

    Stops when every column's relative residual ``‖b − Ax‖/‖b‖`` is at most ``_CG_RTOL``
    or after ``_CG_MAXITER`` iterations; returns the solution, the iterations and the
    largest relative residual.
    """
    levels, coarsest = hierarchy
    scale = np.maximum(np.linalg.norm(rhs, axis=0), 1e-300)
    solution = np.zeros_like(rhs)
    residual = rhs.copy()
    direction = _v_cycle(levels, coarsest, residual)
    product = np.sum(residual * direction, axis=0)
    iterations = 0
    while (worst := float(np.max(np.linalg.norm(residual, axis=0) / scale))) > _CG_RTOL:
        if iterations == _CG_MAXITER:
            break
        iterations += 1
        image = matrix @ direction
        step = _ratio(product, np.sum(direction * image, axis=0))
        solution = solution + step * direction
        residual = residual - step * image
        preconditioned = _v_cycle(levels, coarsest, residual)
        previous, product = product, np.sum(residual * preconditioned, axis=0)
        direction = preconditioned + _ratio(product, previous) * direction
    return solution, iterations, worst


def _ratio(top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
    """``top/bottom`` per column, 0 where a converged column leaves ``bottom`` at 0."""
    return np.divide(top, bottom, out=np.zeros_like(top), where=bottom > 0.0)


def _inflated_field(
    distances: tuple[np.ndarray, np.ndarray],
    interior: np.ndarray,
    params: InflateParams,
    progress: Progress | None,
) -> tuple[np.ndarray, int, float]:
    """The rim normals (of the smoothed distance) times ``slope``, interpolated
    harmonically on ``interior``, shaped by ``flatness`` and, if asked, replaced by their
    conservative part.

    The conservative part is ``−∇h`` with ``−Δh = ∇·N`` on the interior and, off it,
    ``h = −slope·distance`` (the unsmoothed distance, so h is 0 on the silhouette itself):
    the least-squares height of the field, solved with the same matrix. Returns the
    (rows, cols, 2) field, the CG iterations of all solves and the largest relative
    residual.
    """
    exact, smooth = distances
    field = params.slope * _rim_normals(smooth)
    if not interior.any():
        return field, 0, 0.0
    report_progress(progress, 0.3, "solving Laplace")
    matrix = _laplace_matrix(interior)
    hierarchy = _hierarchy(matrix, interior)
    solved = _conjugate_gradients(matrix, hierarchy, _boundary_sum(field, interior))
    field[interior], iterations, residual = solved
    if params.flatness > 0.0:
        magnitude = np.minimum(np.linalg.norm(field, axis=-1, keepdims=True) / params.slope, 1.0)
        field = field * magnitude ** (3.0 * params.flatness)
    if params.conservative:
        report_progress(progress, 0.7, "integrating a conservative field")
        height = -params.slope * exact[..., None]
        divergence = np.gradient(field[..., 0], axis=1) + np.gradient(field[..., 1], axis=0)
        source = divergence[interior][:, None] + _boundary_sum(height, interior)
        height[interior], more, height_residual = _conjugate_gradients(matrix, hierarchy, source)
        d_rows, d_cols = np.gradient(height[..., 0])
        field = -np.stack([d_cols, d_rows], axis=-1)
        iterations, residual = iterations + more, max(residual, height_residual)
    return field, iterations, residual


def _detail(image: np.ndarray, alpha: np.ndarray, params: InflateParams) -> np.ndarray:
    """``detail × (−∇L)`` of the blurred luminance ``L``, shape (rows, cols, 2).

    The blur is normalised by the blurred alpha, so the background's colour does not
    leak in and raise a false step at the rim.
    """
    sigma = params.detail_blur_px
    weight = ndimage.gaussian_filter(alpha, sigma)
    weighted = ndimage.gaussian_filter(luminance(image) * alpha, sigma)
    blurred = np.divide(weighted, weight, out=np.zeros_like(weight), where=weight > 1e-6)
    d_rows, d_cols = np.gradient(blurred)
    return -params.detail * np.stack([d_cols, d_rows], axis=-1)


def build_inflate(
    images: list[np.ndarray], params: InflateParams, progress: Progress | None = None
) -> Built:
    """Inflate a silhouette into a dome-like shape map (Lumo).

    Parameters
    ----------
    images : list of one ndarray of shape (rows, cols, 4), float64 in [0, 1]
        The artwork, RGBA with straight alpha.
    params : InflateParams
    progress : callable, optional
        Called with the fraction done and what is being done.

    Returns
    -------
    Built
        The shape map, of the input's size: field ``N`` (scene frame, ``|N| ≤ 1``, the
        outward normal times ``slope`` at the rim), thickness in [0, 1] (1 at the point
        deepest inside) and alpha (the input's, keyed if asked; 0 wherever the input's is
        0). Report: ``inside_px`` (pixels with alpha ≥ 0.5), ``solve_iterations``
        (multigrid-preconditioned CG iterations, both components at once, plus the
        height solve when ``conservative``), ``residual`` (the largest relative residual
        ``‖b − Ax‖/‖b‖`` left) and ``clamped_px`` (pixels whose |N| was clamped to 1).

    Raises
    ------
    BuildError
        If there is not exactly one image, it is malformed, or no pixel is opaque.
    """
    check_inputs(images, at_least=1, at_most=1)
    image = images[0]
    report_progress(progress, 0.0, "removing background")
    alpha = _coverage(image, params)
    domain = alpha >= INSIDE
    if not domain.any():
        left = " left after removing the key colour" if params.background == "key" else ""
        raise BuildError("images[0]", f"no opaque pixel (alpha ≥ 0.5){left}: nothing to inflate")
    report_progress(progress, 0.1, "measuring distance to the silhouette")
    distances = _signed_distances(alpha, params.smoothing_px)
    # Dirichlet on the rim: domain pixels with a 4-neighbour outside (or off the image).
    inner = ndimage.binary_erosion(domain, structure=_CROSS, border_value=0)
    field, iterations, residual = _inflated_field(distances, inner, params, progress)
    if params.detail > 0.0:
        report_progress(progress, 0.9, "adding luminance detail")
        field = np.where(domain[..., None], field + _detail(image, alpha, params), field)
    length = np.linalg.norm(field, axis=-1, keepdims=True)
    field = field / np.maximum(length, 1.0)
    support = (alpha > 0.0)[..., None]
    shape = ShapeField(
        field=np.where(support, field, 0.0),
        thickness=np.where(support[..., 0], _thickness(distances[1]), 0.0),
        alpha=alpha,
    )
    report_progress(progress, 1.0, "done")
    report = {
        "inside_px": float(np.count_nonzero(domain)),
        "solve_iterations": float(iterations),
        "residual": residual,
        "clamped_px": float(np.count_nonzero((length[..., 0] > 1.0 + 1e-6) & support[..., 0])),
    }
    return Built(shape=shape, report=report)
