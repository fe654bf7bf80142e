"""The web service (DESIGN.md §10, §11): the only package that imports FastAPI."""
