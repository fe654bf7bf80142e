"""An artwork as a layer (DESIGN.md §5–6): its shape map by inflation, the artwork its colour.

DESIGN §6 makes silhouette inflation the default shape map of an uploaded artwork that
comes with nothing else. The artwork itself becomes the layer's ``albedo`` channel: one
painting, which DESIGN §4 shades as ``light = albedo`` and ``dark = albedo · shadow_tint``
(``dark`` and ``light`` are a pair of paintings, in light and in shadow, which one artwork
is not).
"""

from __future__ import annotations

import numpy as np

from server.scene.builders.base import as_rgba, output_image
from server.scene.builders.registry import BUILDERS

#: the channel an artwork is stored as, and the builder of its shape map
ARTWORK_CHANNEL = "albedo"
ARTWORK_BUILDER = "inflate"


def inflated_shape(artwork: np.ndarray) -> np.ndarray:
    """The shape map of an artwork: ``inflate`` with its default parameters.

    Parameters
    ----------
    artwork : ndarray of shape (rows, cols[, ch])
        Grey, grey + alpha, RGB or RGBA; uint8, uint16 or float in [0, 1]. The domain is
        its alpha (no alpha: the whole rectangle).

    Returns
    -------
    ndarray of shape (rows, cols, 4), uint16
        The shape map in the builders' encoding (normal_gl, thickness in blue).

    Raises
    ------
    BuildError
        If the artwork is under 4 px a side or has no pixel with alpha ≥ 0.5.
    """
    builder = BUILDERS[ARTWORK_BUILDER]
    built = builder.build([as_rgba(artwork)], builder.params())
    return output_image(built, "shape")
