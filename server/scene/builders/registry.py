"""The image builders by name, as the API and the CLI offer them.

Each entry says what the builder takes (how many images, named for help texts), its
parameter model and what it gives: ``shape`` (a shape map) and the channels its
:class:`~server.scene.builders.base.Built` carries. The mesh builder takes a mesh, not
images, and renders it through the GL path: it is not here (server/render/mesh.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from server.scene.builders import extract, inflate, maps, photo
from server.scene.builders.base import BuildError, Built, Progress

BuildFunction = Callable[[list[np.ndarray], Any, Progress | None], Built]


@dataclass(frozen=True)
class ImageBuilder:
    """One builder of :data:`BUILDERS`.

    inputs : tuple of str
        What the images are, in order, for help texts (``"PHOTO"``); the last one repeats
        when ``at_most`` is None.
    gives : tuple of str
        The outputs, the main one first: ``shape`` and/or channel kinds.
    max_pixels : int or None
        A tighter bound on each image's pixels than the service's, for slow builders.
    """

    name: str
    summary: str
    params: type[BaseModel]
    run: BuildFunction
    inputs: tuple[str, ...]
    at_least: int
    at_most: int | None
    gives: tuple[str, ...] = ("shape",)
    max_pixels: int | None = None

    def build(
        self, images: list[np.ndarray], params: BaseModel, progress: Progress | None = None
    ) -> Built:
        """Build (each builder checks its images' count and sizes itself)."""
        if not isinstance(params, self.params):
            raise BuildError("params", f"expected {self.params.__name__}")
        return self.run(images, params, progress)

    def usage(self) -> str:
        """The inputs as a command line shows them: ``PHOTO PHOTO PHOTO...``."""
        names = list(self.inputs)
        if self.at_most is None:
            names[-1] += "..."
        return " ".join(names)


BUILDERS: dict[str, ImageBuilder] = {
    builder.name: builder
    for builder in (
        ImageBuilder(
            "inflate",
            "a dome-like shape from an artwork's silhouette (its alpha, or a key colour)",
            inflate.InflateParams,
            inflate.build_inflate,
            ("ARTWORK",),
            1,
            1,
        ),
        ImageBuilder(
            "normal",
            "a normal map (OpenGL or DirectX convention) as the field",
            maps.NormalParams,
            maps.build_normal,
            ("NORMALS",),
            1,
            1,
        ),
        ImageBuilder(
            "height",
            "a height or depth map as the conservative field N = -grad h",
            maps.HeightParams,
            maps.build_height,
            ("HEIGHTS",),
            1,
            1,
        ),
        ImageBuilder(
            "painted",
            "a painted image as it is (any image is a shape map), its blue read explicitly",
            maps.PaintedParams,
            maps.build_painted,
            ("PAINTING",),
            1,
            1,
        ),
        ImageBuilder(
            "photo-rg",
            "one photograph under a red light from the left and a green light from the top",
            photo.PhotoRGParams,
            photo.build_photo_rg,
            ("PHOTO",),
            1,
            1,
        ),
        ImageBuilder(
            "photo-pair",
            "two photographs, lit from the left and from the top",
            photo.PhotoPairParams,
            photo.build_photo_pair,
            ("LEFT", "TOP"),
            2,
            2,
        ),
        ImageBuilder(
            "photometric",
            "three or more photographs with known light directions (photometric stereo); "
            "the albedo gives the light and dark paintings",
            photo.PhotometricParams,
            photo.build_photometric,
            ("PHOTO", "PHOTO", "PHOTO"),
            3,
            None,
            ("shape", "light", "dark"),
        ),
        ImageBuilder(
            "extract",
            "de-lit light and dark paintings from a photograph and its shape map, so that "
            "relighting under the photograph's light reproduces it",
            extract.ExtractParams,
            extract.extract_channels,
            ("PHOTO", "SHAPE"),
            2,
            2,
            ("light", "dark"),
            # it renders the layer with the numpy reference: about 85 s at 1024²
            max_pixels=1024 * 1024,
        ),
    )
}
