"""Framebuffer to array: the one place where Python flips rows.

Arrays and PNGs keep row 0 at the top (the scikit-image convention), and textures are
uploaded without a flip, so in every render target texel row i holds scene row i. Only the
``present`` pass, which writes a framebuffer meant to be seen, flips: OpenGL puts row 0 of a
visible framebuffer at the bottom of the screen. ``glReadPixels`` returns rows from row 0
(the bottom) up, so reading a presented framebuffer back needs exactly one more flip to get
row 0 = top again. That flip is here and nowhere else (web/shaders/README.md).
"""

from __future__ import annotations

import moderngl
import numpy as np

__all__ = ["read_rgba", "read_texels"]


def read_rgba(fbo: moderngl.Framebuffer, attachment: int = 0) -> np.ndarray:
    """Read a presented framebuffer as an image with row 0 at the top.

    Parameters
    ----------
    fbo : moderngl.Framebuffer
        A framebuffer written by the ``present`` pass (or any framebuffer laid out for
        display, with the top of the image in its last row).
    attachment : int
        The colour attachment to read.

    Returns
    -------
    ndarray of shape (rows, cols, 4), float32
        RGBA, a new C-contiguous array; ``rows, cols`` is the framebuffer's height and width.
    """
    cols, rows = fbo.size
    data = fbo.read(viewport=(0, 0, cols, rows), components=4, attachment=attachment, dtype="f4")
    bottom_up = np.frombuffer(data, dtype=np.float32).reshape(rows, cols, 4)
    return np.ascontiguousarray(bottom_up[::-1])


def read_texels(fbo: moderngl.Framebuffer, attachment: int = 0) -> np.ndarray:
    """A render target as stored: texel row i = scene row i (no flip: these are not images
    for a screen, and their rows are already scene rows)."""
    width, height = fbo.size
    data = fbo.read(viewport=(0, 0, width, height), components=4, attachment=attachment, dtype="f4")
    return np.frombuffer(data, dtype=np.float32).reshape(height, width, 4).copy()
