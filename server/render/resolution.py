"""One resolution of a document set up on a :class:`Frame` (``relight.py``): the canvas of
the document itself, or a smaller one that a reduced :class:`Quality` computes heights,
shadows and AO on, with the light-dependent geometry passes drawn there (heights,
visibility, AO, and the samples of the frames at rest, ``converge.py``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import moderngl
import numpy as np

from server.render.frame import Frame
from server.render.passes import ao_pass, heights_pass, prepare_pass, visibility_pass
from server.render.quality import Quality
from server.render.uniforms import LayerInputs, layer_inputs
from server.scene.lights import OVERHEAD
from server.scene.model import Document, Light

Target = tuple[list[moderngl.Texture], moderngl.Framebuffer]
Uploads = Sequence[Mapping[str, moderngl.Texture]]


class Resolution:
    """One resolution of a set-up document: its layers and prepared atlas, and the document
    (with the quality level's AO settings) that its heights, shadows and AO are computed for.
    Each GL object made for it is added to the ``owned`` list given."""

    def __init__(
        self,
        frame: Frame,
        document: Document,
        images: Mapping[str, np.ndarray],
        owned: list[Any],
    ) -> None:
        self.document = document
        self.width, self.height = document.canvas.width, document.canvas.height
        self.layers: list[LayerInputs] = [
            layer_inputs(layer, images, self.width, self.height)
            for layer in document.layers
            if layer.visible
        ]
        self.prepared = frame.target(self.columns * self.width, self.height)
        owned.extend([*self.prepared[0], self.prepared[1]])

    def prepare(self, frame: Frame, uploads: Uploads) -> None:
        prepare_pass(frame, self.layers, uploads, self.prepared[1], self.width, self.height)

    @property
    def columns(self) -> int:
        return max(1, len(self.layers))

    def target(
        self,
        frame: Frame,
        owned: list[Any],
        rows: int = 1,
        attachments: int = 1,
        **options: bool,
    ) -> Target:
        """A target of this canvas's atlas size, ``rows`` high (``options``: Frame.target's),
        its GL objects added to ``owned``."""
        made = frame.target(self.columns * self.width, rows * self.height, attachments, **options)
        owned.extend([*made[0], made[1]])
        return made

    def geometry_passes(
        self,
        frame: Frame,
        uploads: Uploads,
        lamps: list[Light],
        lap: Callable[[str], None],
        owned: list[Any],
        *,
        method: str,
        quality: Quality,
        reduced: bool,
        extra: bool = False,
    ) -> dict[str, Target]:
        """Heights, visibility and AO of this canvas under ``lamps``, in targets added to
        ``owned``, each pass timed by ``lap`` (its name); ``method``: ``walk`` or ``scan``;
        the march and the AO read the heights filtered; ``reduced``: a reduced canvas's (the
        AO takes each receiver's slopes from its gradient). ``extra``:
        the canvas of the lights past the first: no AO (the first light's serves), and laps
        named "extra heights" and "extra visibility"."""
        document = self.document
        ray_lights = lamps or [OVERHEAD]
        width, height = self.width, self.height
        prefix = "extra " if extra else ""
        out = {
            "heights": self.target(frame, owned, rows=len(ray_lights)),
            "vis": self.target(frame, owned),
            **({"ao": self.target(frame, owned)} if not extra else {}),
        }
        heights_pass(
            frame,
            document,
            self.layers,
            uploads,
            ray_lights,
            out["heights"][1],
            width,
            height,
            method=method,
            oversample=quality.oversample,
            edges=quality.edges,
            angular=quality.angular,
        )
        lap(prefix + "heights")
        heights = out["heights"][0][0]
        visibility_pass(
            frame,
            document,
            self.layers,
            lamps,
            heights,
            out["vis"][1],
            width,
            height,
            method=method,
            oversample=quality.oversample,
            angular=quality.angular,
            filtered=True,
        )
        lap(prefix + "visibility")
        if extra:
            return out
        ao_pass(
            frame,
            document,
            self.layers,
            heights,
            self.prepared[0][0],
            out["ao"][1],
            width,
            height,
            max_samples=quality.ao_samples,
            filtered=True,
            gradient=reduced,
        )
        lap("ao")
        return out

    def rest_sample(
        self,
        frame: Frame,
        name: str,
        phase: float,
        lamps: list[Light],
        heights: moderngl.Texture,
        *,
        method: str,
        quality: Quality,
    ) -> Target:
        """The visibility (``name`` ``vis``) or AO of this canvas under ``lamps`` at
        ``phase`` (converge.py), from its ``heights``, in a new target the caller owns."""
        made = frame.target(self.columns * self.width, self.height)
        size = (self.width, self.height)
        if name == "vis":
            visibility_pass(
                frame, self.document, self.layers, lamps, heights, made[1], *size,
                method=method, oversample=quality.oversample, angular=quality.angular,
                ray_phase=phase, filtered=True,
            )  # fmt: skip
        else:
            prepared = self.prepared[0][0]
            ao_pass(
                frame, self.document, self.layers, heights, prepared, made[1], *size,
                max_samples=quality.ao_samples, phase=phase, filtered=True,
            )  # fmt: skip
        return made
