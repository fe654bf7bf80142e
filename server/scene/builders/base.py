"""What every shape-map builder (DESIGN.md §6) takes and gives back.

A builder is a pure function ``build(inputs, params, progress) -> Built``:

- ``inputs``: the uploaded images, in upload order, each a float64 array of shape
  ``(rows, cols, 4)`` in [0, 1] (RGBA, straight alpha; images without alpha come with
  alpha 1), all decoded by the caller (server/storage). Builders of other inputs (meshes)
  take their own decoded data.
- ``params``: the builder's pydantic parameter model (validated before the call; its
  fields and descriptions are what OpenAPI and ``mock3d shapemap --help`` list).
- ``progress``: called now and then with the fraction done in [0, 1] and what is being
  done, for long builds; ``None`` is allowed everywhere.

It returns :class:`Built`: the shape map as a :class:`ShapeField` of the *same size as its
input* (no pixel shift: pixel (i, j) of the output is pixel (i, j) of the input), zero
alpha wherever the input's alpha is zero, and optional extra channels.

Bad input raises :class:`BuildError` naming what is wrong (``images[1]: …``,
``params.light_dirs: …``); the API turns it into a 422 and the CLI into one error line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from server.scene._validate import to_unit
from server.scene.shapemap import ShapeField, encode_shape_map

Progress = Callable[[float, str], None]
#: the smallest side an input may have (finite differences and solves need some pixels)
MIN_SIDE_PX = 4


class BuildError(ValueError):
    """Input a builder cannot use; the message starts with the input or parameter it names
    (``images[0]``, ``images``, ``params.strength``, ``mesh``)."""

    def __init__(self, where: str, message: str) -> None:
        super().__init__(f"{where}: {message}")
        self.where = where
        self.message = message

    def __reduce__(self) -> tuple[type[BuildError], tuple[str, str]]:
        # rebuilt from both parts when pickled (the mesh builder runs in the render process)
        return type(self), (self.where, self.message)


@dataclass(frozen=True)
class Built:
    """A builder's result.

    shape : ShapeField
        Field (scene frame), thickness in [0, 1], alpha in [0, 1]; the input's size.
    channels : mapping of str to ndarray
        Extra layer channels the builder can give, by channel kind (``light``, ``dark``):
        float64 ``(rows, cols, 4)`` RGBA in [0, 1], the shape's size.
    report : mapping of str to float
        Figures worth showing the user (a fit's residual, how many pixels were clamped).
    """

    shape: ShapeField
    channels: Mapping[str, np.ndarray] = field(default_factory=dict)
    report: Mapping[str, float] = field(default_factory=dict)


def output_image(built: Built, kind: str) -> np.ndarray:
    """One output as it is stored and served: ``shape`` as a 16-bit RGBA shape map (the
    normal_gl / thickness encoding), a painting (``built.channels[kind]``) as 8-bit RGBA."""
    if kind == "shape":
        shape = built.shape
        return encode_shape_map(shape.field, shape.thickness, shape.alpha, bits=16)
    painting = np.clip(built.channels[kind], 0.0, 1.0)
    return np.asarray(np.rint(painting * 255.0), dtype=np.uint8)


def report_progress(progress: Progress | None, fraction: float, what: str) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(min(max(fraction, 0.0), 1.0), what)


def check_inputs(
    images: list[np.ndarray], *, at_least: int, at_most: int | None = None
) -> tuple[int, int]:
    """The common ``(rows, cols)`` of ``images``; BuildError for a wrong count, a wrong
    array, an image under :data:`MIN_SIDE_PX` a side or mismatched sizes (naming the first
    image that differs)."""
    count = len(images)
    if count < at_least or (at_most is not None and count > at_most):
        wanted = (
            f"exactly {at_least}"
            if at_most == at_least
            else f"at least {at_least}"
            if at_most is None
            else f"{at_least} to {at_most}"
        )
        raise BuildError("images", f"expected {wanted} image(s), got {count}")
    for index, image in enumerate(images):
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 4:
            shape = getattr(image, "shape", None)
            raise BuildError(f"images[{index}]", f"expected a (rows, cols, 4) array, got {shape}")
        if image.dtype != np.float64 or not np.all(np.isfinite(image)):
            raise BuildError(f"images[{index}]", "expected finite float64 values in [0, 1]")
        if image.min() < 0.0 or image.max() > 1.0:
            raise BuildError(f"images[{index}]", "expected values in [0, 1]")
    size = (int(images[0].shape[0]), int(images[0].shape[1]))
    if min(size) < MIN_SIDE_PX:
        raise BuildError(
            "images[0]",
            f"is {size[1]}×{size[0]} px; builders need at least {MIN_SIDE_PX} px a side",
        )
    for index, image in enumerate(images[1:], start=1):
        if image.shape[:2] != size:
            raise BuildError(
                f"images[{index}]",
                f"is {image.shape[1]}×{image.shape[0]} px; images[0] is {size[1]}×{size[0]} px",
            )
    return size


def as_rgba(image: np.ndarray) -> np.ndarray:
    """A decoded image (grey, grey + alpha, RGB or RGBA; uint8, uint16 or float in [0, 1])
    as the float64 ``(rows, cols, 4)`` RGBA builders take (alpha 1 where there is none)."""
    unit = to_unit(image)
    if unit.ndim == 2:
        unit = unit[..., None]
    channels = unit.shape[2]
    if channels not in (1, 2, 3, 4):
        raise BuildError("images", f"expected 1 to 4 channels, got {channels}")
    colour = unit[..., :1].repeat(3, axis=2) if channels <= 2 else unit[..., :3]
    alpha = unit[..., -1:] if channels in (2, 4) else np.ones_like(unit[..., :1])
    return np.concatenate([colour, alpha], axis=2)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of linear-ish RGB in [0, 1] (the builders' notion of brightness)."""
    return np.asarray(rgb[..., :3] @ np.array([0.2126, 0.7152, 0.0722]), dtype=np.float64)
