"""Shape-map builders (DESIGN.md §6): pure functions from what users have to shape maps.

See :mod:`server.scene.builders.base` for the contract every builder keeps.
"""
