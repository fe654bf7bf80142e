"""What the GPU path can render: limits checked before any GL work, named when exceeded.

The browser's renderer (``web/render/limits.js``) checks the same limits.
"""

from __future__ import annotations

from collections.abc import Sequence

from server.scene.model import Document, Light

__all__ = ["MAX_LAYERS", "MAX_LIGHTS", "MAX_RAYS", "GPULimitError", "check_limits"]

MAX_LAYERS = 8
MAX_LIGHTS = 4
MAX_RAYS = 32


class GPULimitError(ValueError):
    """A document needs more than the GPU path supports (layers, lights, rays, size)."""


def check_limits(document: Document, lights: Sequence[Light], max_texture: int) -> None:
    """Refuse what the GPU path cannot do, naming the limit."""
    layers = [layer for layer in document.layers if layer.visible]
    if len(layers) > MAX_LAYERS:
        raise GPULimitError(
            f"layers: the GPU path renders at most {MAX_LAYERS} visible layers, got {len(layers)}"
        )
    if len(lights) > MAX_LIGHTS:
        raise GPULimitError(
            f"lights: the GPU path renders at most {MAX_LIGHTS} lights, got {len(lights)}"
        )
    if document.render.soft_shadows and document.render.soft_shadow_rays > MAX_RAYS:
        raise GPULimitError(
            f"render.soft_shadow_rays: the GPU path traces at most {MAX_RAYS} rays, "
            f"got {document.render.soft_shadow_rays}"
        )
    width, height = document.canvas.width, document.canvas.height
    atlas = (max(1, len(layers)) * width, max(1, len(lights)) * height)
    if max(atlas) > max_texture:
        raise GPULimitError(
            f"canvas: {width}×{height} with {len(layers)} layers and {len(lights)} lights needs "
            f"{atlas[0]}×{atlas[1]} textures; this GPU allows {max_texture}"
        )
