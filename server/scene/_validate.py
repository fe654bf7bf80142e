"""Argument checks shared by the pure scene functions.

Each check raises ``ValueError`` naming the argument, so a bad array is reported
where it enters, not as a broadcasting error three calls deeper.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

IMAGE_DTYPES = (np.uint8, np.uint16, np.float32, np.float64)
_STRIP_SAMPLES = 1 << 20


def check_image(
    image: object,
    *,
    name: str,
    channels: Iterable[int] | None = None,
    allow_gray: bool = False,
) -> np.ndarray:
    """Check an image array and return it as an ndarray (not copied).

    Parameters
    ----------
    image : ndarray of shape (rows, cols, ch) or (rows, cols)
        uint8, uint16, float32 or float64; floats must be finite and in [0, 1].
    name : str
        Argument name used in error messages.
    channels : iterable of int, optional
        Allowed channel counts ``ch``.
    allow_gray : bool
        Whether a 2-D (rows, cols) array is accepted.

    Raises
    ------
    ValueError
        If the type, dtype, shape or values are not acceptable.
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{name}: expected a numpy array, got {type(image).__name__}")
    if image.dtype not in IMAGE_DTYPES:
        raise ValueError(
            f"{name}: dtype {image.dtype} not supported (uint8, uint16, float32, float64)"
        )
    if image.ndim == 2 and not allow_gray:
        raise ValueError(f"{name}: expected (rows, cols, ch), got shape {image.shape}")
    if image.ndim not in (2, 3):
        raise ValueError(f"{name}: expected a 2-D or 3-D array, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name}: image is empty (shape {image.shape})")
    if channels is not None and image.ndim == 3:
        allowed = tuple(channels)
        if image.shape[2] not in allowed:
            raise ValueError(
                f"{name}: expected {' or '.join(map(str, allowed))} channels, got {image.shape[2]}"
            )
    if image.dtype.kind == "f":
        if not np.all(np.isfinite(image)):
            raise ValueError(f"{name}: contains NaN or infinite values")
        if image.min() < 0.0 or image.max() > 1.0:
            raise ValueError(f"{name}: float values must lie in [0, 1]")
    return image


def to_unit(image: np.ndarray, dtype: type[np.floating] = np.float64) -> np.ndarray:
    """Return a new float array of ``dtype`` in [0, 1] (uint8 / 255, uint16 / 65535,
    floats as they are).

    float64 (the default) is what the builders' maths takes; the renderers take float32
    (``dtype=np.float32``): an image's samples need no more, and a whole upload in
    float64 is 8 bytes a sample (a 40 MP RGBA shape map: 1.3 GB). An integer image in
    float32 is the float64 quotient rounded once (what a browser uploads), through a
    table of its codes (:func:`unit_table`), so no whole-image float64 copy is made.
    """
    if image.dtype == np.uint8 or image.dtype == np.uint16:
        if dtype == np.float64:
            return image.astype(np.float64) / float(np.iinfo(image.dtype).max)
        return lookup(unit_table(image.dtype, dtype), image)
    return image.astype(dtype)


def render_dtype(image: np.ndarray) -> type[np.floating]:
    """The float type the renderers hold ``image`` in: float32 for integer images (what
    every upload decodes to), a float image's own type otherwise."""
    return np.float64 if image.dtype == np.float64 else np.float32


def unit_table(dtype: np.dtype[np.unsignedinteger], out: type[np.floating]) -> np.ndarray:
    """``code / top`` of every code of the unsigned integer ``dtype``, computed in float64
    and rounded once to ``out``: shape (2**bits,).

    Indexing it with an image's codes (:func:`lookup`) converts the image with no other
    whole-image temporary.
    """
    top = np.iinfo(dtype).max
    return (np.arange(top + 1, dtype=np.float64) / float(top)).astype(out)


def lookup(table: np.ndarray, codes: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``table[codes]`` of an integer image of shape (rows, cols), into ``out`` if given.

    A strip of rows at a time (about a million samples): numpy turns an index array into
    a 64-bit copy, so that copy is a strip's, not the image's.
    """
    if out is None:
        out = np.empty(codes.shape, dtype=table.dtype)
    step = max(1, _STRIP_SAMPLES // max(1, int(np.prod(codes.shape[1:]))))
    for top in range(0, codes.shape[0], step):
        out[top : top + step] = table[codes[top : top + step]]
    return out


def check_field(field: object, *, name: str) -> np.ndarray:
    """Check a 2-D vector field of shape (rows, cols, 2), finite floats."""
    if not isinstance(field, np.ndarray) or field.ndim != 3 or field.shape[2] != 2:
        shape = getattr(field, "shape", None)
        raise ValueError(f"{name}: expected an array of shape (rows, cols, 2), got {shape}")
    if field.dtype.kind != "f":
        raise ValueError(f"{name}: expected a float array, got {field.dtype}")
    if field.shape[0] == 0 or field.shape[1] == 0:
        raise ValueError(f"{name}: field is empty (shape {field.shape})")
    if not np.all(np.isfinite(field)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return field


def check_plane(plane: object, *, name: str, shape: tuple[int, int]) -> np.ndarray:
    """Check a finite float array of exactly ``shape``."""
    if not isinstance(plane, np.ndarray) or plane.shape != shape:
        got = getattr(plane, "shape", None)
        raise ValueError(f"{name}: expected shape {shape}, got {got}")
    if plane.dtype.kind != "f":
        raise ValueError(f"{name}: expected a float array, got {plane.dtype}")
    if not np.all(np.isfinite(plane)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return plane
