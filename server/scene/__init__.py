"""The pure mock-3D domain: shape maps, heights along light rays, the reference renderer.

Only numpy, pydantic and the standard library are used here, and nothing does I/O
(``tests/test_architecture.py`` checks it). Import from the modules themselves;
the names below are the public entry points.
"""

__all__ = [
    "demo",
    "fields",
    "heights",
    "model",
    "render",
    "shapemap",
]
