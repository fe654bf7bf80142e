"""Channel extraction: de-light a photo into ``light`` and ``dark`` paintings (issue 6, item 5).

The paper's Mona Lisa and apples examples relight a photograph by "removing shadows and
shading" from it (a method like Okabe et al.'s single-view relighting). Here the photo is
read as what the renderer would show for one layer under the light that lit it
(DESIGN.md §4): ``photo = dark + (light − dark)·w + spec``, with the shading weight
``w = clamp01(ambient + ramp(n·l)·gain·vis)·AO`` and the highlight ``spec`` taken from the
reference renderer's own passes. With ``dark = k·light`` that solves pixel by pixel:

    light = (photo − spec) / (k + (1 − k)·w),    dark = k·light,

clipped to [0, 1]. Relit under the original light, the channels reproduce the photo wherever
nothing clipped; the builder reports how well (``mean_error_255``) and how much clipped.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from server.scene.builders.base import (
    BuildError,
    Built,
    Progress,
    check_inputs,
    report_progress,
)
from server.scene.compose import environment_pyramid
from server.scene.model import (
    MAX_CANVAS_PX,
    Background,
    Canvas,
    Document,
    Layer,
    Light,
    Material,
    RenderSettings,
    ShapeImport,
)
from server.scene.paint import paint_layer
from server.scene.render import RenderResult, render_document
from server.scene.shapemap import decode_shape_map

#: Image-table keys of the extraction document's one layer.
SHAPE_KEY = "extract/shape"
DARK_KEY = "extract/dark"
LIGHT_KEY = "extract/light"

#: Floor of ``k + (1 − k)·w``: with ``k = 0`` an unlit pixel tells nothing of its light
#: painting, and the division must stay finite (the result then clips and is counted).
_MIN_DENOMINATOR = 1e-6

_BLACK = np.zeros((1, 1, 3))
_WHITE = np.ones((1, 1, 3))


class ExtractParams(BaseModel):
    """How the photo was lit and shaded: what the de-lighting inverts."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    light: Light = Field(
        description=(
            "The light the photo was taken under, in its pixel frame (x right, y down, z toward "
            'the viewer, pixels): {"kind": "point", "position": [x, y, z]} or '
            '{"kind": "directional", "direction": [x, y, z]} with z > 0 (toward the light); '
            "colour, intensity and radius as in a document's lights."
        )
    )
    dark_factor: float = Field(
        default=0.25,
        ge=0.0,
        lt=1.0,
        description=(
            "k in dark = k·light: how much of the light painting an unlit pixel keeps. "
            "Small values brighten shadows more when de-lighting (0 makes unlit pixels unknowable)."
        ),
    )
    ambient: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="The document's ambient term in w (what the relit document will use).",
    )
    material: Material = Field(
        default=Material(),
        description=(
            "The layer's material: its shape (s0, s1, s2, n, s), ramp, specular, shininess and "
            "shadow and AO flags enter w and the highlight, which is subtracted from the photo. "
            "Compositing fields (opacity, reflection, refraction) act after the layer's own "
            "colour and do not enter."
        ),
    )
    render: RenderSettings = Field(
        default=RenderSettings(),
        description=(
            "Effects the photo's shading includes (shadows, soft_shadows, ao and its radius and "
            "strength, specular) and their quality; relight with the same settings."
        ),
    )
    shape_import: ShapeImport = Field(
        default=ShapeImport(),
        description="How images[1], the shape map, is decoded (convention, blue channel).",
    )
    method: Literal["walk", "scan"] = Field(
        default="scan",
        description=(
            "Heights and hard shadows by the renderer's scan (fast, within 1e-3 px of the walk) "
            "or its exact per-pixel walk (the oracle; several times slower)."
        ),
    )


def extraction_document(params: ExtractParams, rows: int, cols: int) -> Document:
    """The one-layer document the photo is de-lit and relit with.

    Its canvas is the photo's size, its background transparent, its only light
    ``params.light``; the layer (``id="photo"``) sits at the identity placement, so pixel
    ``(row, col)`` of every channel shades canvas pixel ``(row, col)``, and reads its shape
    from :data:`SHAPE_KEY` and its paintings from :data:`DARK_KEY` and :data:`LIGHT_KEY`.

    Parameters
    ----------
    params : ExtractParams
    rows, cols : int
        The photo's size in pixels (1 to ``MAX_CANVAS_PX``).

    Returns
    -------
    Document
    """
    layer = Layer(
        id="photo",
        name="Photo",
        material=params.material,
        shape_import=params.shape_import,
        channels={"shape": SHAPE_KEY, "dark": DARK_KEY, "light": LIGHT_KEY},
    )
    return Document(
        id="extract",
        title="Channels extracted from a photo",
        canvas=Canvas(width=cols, height=rows),
        background=Background(color=(0.0, 0.0, 0.0, 0.0)),
        lights=[params.light],
        ambient=params.ambient,
        render=params.render,
        layers=[layer],
    )


def extract_channels(
    images: list[np.ndarray], params: ExtractParams, progress: Progress | None = None
) -> Built:
    """De-light a photo into the ``light`` and ``dark`` paintings of its shape map's layer.

    Parameters
    ----------
    images : list of two ndarray of shape (rows, cols, 4), float64 in [0, 1]
        ``images[0]``: the photo (straight RGBA; its alpha only marks pixels to ignore);
        ``images[1]``: its shape map, decoded as ``params.shape_import`` says.
    params : ExtractParams
    progress : callable, optional
        Called with the fraction done and what is being done.

    Returns
    -------
    Built
        ``shape``: the decoded shape map. ``channels``: ``light`` and ``dark``, float64
        ``(rows, cols, 4)``; over the shape's support (alpha > 0) the de-lit colours, outside
        it the photo's own colours (so resampling brings no black fringe); alpha is the
        smaller of the shape's and the photo's (0 where either is 0). ``report``:
        ``mean_error_255`` and ``max_error_255``, the mean and largest absolute difference
        (8-bit units) between the photo and the channels relit under the original light,
        over the compared pixels (shape alpha > 0 and photo alpha > 0), ``covered_px`` their
        number and ``clipped_px`` how many of them clipped (a channel left [0, 1]).

    Raises
    ------
    BuildError
        If there are not two images, they differ in size or are malformed, the canvas is
        too large, the shape map's domain is empty or the photo is transparent over it.

    Examples
    --------
    >>> from server.scene.fields import dome_shape
    >>> from server.scene.model import DirectionalLight
    >>> shape = dome_shape(16, 16, 6.0)
    >>> photo = np.concatenate([np.full((16, 16, 3), 0.5), shape[..., 3:]], axis=-1)
    >>> params = ExtractParams(light=DirectionalLight(direction=(0.0, 0.0, 1.0)))
    >>> built = extract_channels([photo, shape], params)
    >>> sorted(built.channels), built.channels["light"].shape
    (['dark', 'light'], (16, 16, 4))
    """
    rows, cols = check_inputs(images, at_least=2, at_most=2)
    if max(rows, cols) > MAX_CANVAS_PX:
        raise BuildError("images", f"{cols}×{rows} px exceeds {MAX_CANVAS_PX} px a side")
    photo, shape_map = images
    shape = decode_shape_map(shape_map, params.shape_import.convention, params.shape_import.blue)
    if not np.any(shape.alpha >= 0.5):
        raise BuildError("images[1]", "the shape map's domain is empty (no alpha ≥ 0.5)")
    compared = (shape.alpha > 0.0) & (photo[..., 3] > 0.0)
    if not np.any(compared):
        raise BuildError("images[0]", "the photo is transparent over the whole shape map")
    document = extraction_document(params, rows, cols)
    report_progress(progress, 0.0, "heights, shadows and AO under the original light")
    passes = render_document(document, _table(shape_map, _BLACK, _WHITE), method=params.method)
    report_progress(progress, 0.8, "de-lighting the photo")
    no_spec = document.render.model_copy(update={"specular": False})
    weight = _layer_colour(
        document.model_copy(update={"render": no_spec}), _table(shape_map, _BLACK, _WHITE), passes
    )
    spec = _layer_colour(document, _table(shape_map, _BLACK, _BLACK), passes)
    k = params.dark_factor
    raw = (photo[..., :3] - spec) / np.maximum(k + (1.0 - k) * weight, _MIN_DENOMINATOR)
    clipped = compared & np.any((raw < 0.0) | (raw > 1.0), axis=-1)
    colour = np.where((shape.alpha > 0.0)[..., None], np.clip(raw, 0.0, 1.0), photo[..., :3])
    alpha = np.minimum(shape.alpha, photo[..., 3])[..., None]
    light = np.concatenate([colour, alpha], axis=-1)
    dark = np.concatenate([k * colour, alpha], axis=-1)
    report_progress(progress, 0.9, "relighting the channels under the original light")
    relit = np.clip(_layer_colour(document, _table(shape_map, dark, light), passes), 0.0, 1.0)
    error = 255.0 * np.abs(relit - photo[..., :3])[compared]
    report_progress(progress, 1.0, "done")
    return Built(
        shape=shape,
        channels={"light": light, "dark": dark},
        report={
            "mean_error_255": float(error.mean()),
            "max_error_255": float(error.max()),
            "covered_px": float(np.count_nonzero(compared)),
            "clipped_px": float(np.count_nonzero(clipped)),
        },
    )


def _table(shape_map: np.ndarray, dark: np.ndarray, light: np.ndarray) -> dict[str, np.ndarray]:
    """The extraction document's image table with these paintings."""
    return {SHAPE_KEY: shape_map, DARK_KEY: dark, LIGHT_KEY: light}


def _layer_colour(
    document: Document, images: Mapping[str, np.ndarray], passes: RenderResult
) -> np.ndarray:
    """The layer's own colour FI on the canvas, (rows, cols, 3), zero off its support.

    It is the renderer's ``paint_layer`` on the passes (heights, visibility, AO) of a render
    of the same geometry, light and settings, so only the paintings differ. For the one
    opaque layer over a transparent background it is what ``render_document`` shows,
    before the final clip to [0, 1].
    """
    prepared = passes.layers[0]
    paint = paint_layer(
        document,
        images,
        prepared,
        document.lights,
        [per_light[0] for per_light in passes.heights],
        [per_light[0] for per_light in passes.visibility],
        passes.ao[0],
        environment_pyramid(document, images),
    )
    out = np.zeros(prepared.alpha.shape + (3,))
    out[paint.support] = paint.color
    return out
