"""Quality knobs of the GL frame, and choosing them from a frame-time budget.

A relight frame spends its time in the light-dependent geometry: heights (scans along
rays), hard shadows (band scans) and AO. :class:`Quality` trades their resolution for
speed: with ``scale = k < 1`` they run on the document scaled by ``k`` (every length, so the
same scene with fewer pixels; ``scene/resize.py``) and an edge-aware upsample
(``upsample.frag``) brings them back to the canvas, where shading and compositing stay at
full resolution. ``ao_directions`` / ``ao_samples`` cap the horizon search.

:func:`choose` picks the best level whose predicted time fits a budget. Predictions are in
units of the baseline pass B (one dependent full-canvas texel copy, measured on the device
at the canvas size; DESIGN.md §9): a level's cost in B is close to constant across devices
(llvmpipe, SwiftShader, GPUs) because every pass is a full-screen pass of the same kind.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from server.scene.model import Document

#: ray samples per pixel, along and across, of the scans at full quality
SCAN_OVERSAMPLE = 2.0


@dataclass(frozen=True)
class Quality:
    """How the light-dependent passes of a frame are computed.

    scale : float in (0, 1]
        Fraction of the canvas size at which heights, shadows and AO are computed.
    oversample : float
        Ray samples per pixel (along and across) of the scans and band scans.
    ao_directions, ao_samples : int or None
        Caps on the horizon AO's directions and samples per direction (None: the
        document's own settings).
    ao : "multiscale" or None
        Replaces the document's horizon AO (server/scene/ao.py: multiscale_ao, O(1) per
        pixel whatever the radius); None keeps the document's AO.
    shadow_step : float or None
        The shadow march's step (px of the scaled document) where it is coarser than the
        document's (the band scans march the first 2 px of every receiver's segment).
    angular : float
        Polar rays (point lights) per sample spacing at their far end: 1 keeps them no
        wider apart than the samples anywhere; 0.5 halves their number, so that on average
        over the canvas they are about as far apart as parallel lines (docs/conventions.md).
    edges : "walk" or "blend"
        Heights where a lookup's corner lies on no ray segment (the domain's rim, the
        canvas border): the exact walk, or the other corners' blend (server/scene/scan.py).
    extra_lights_scale : float or None
        Fraction of the canvas size at which the heights and hard shadows of the lights
        past the first are computed (at most ``scale``; None: ``scale``), in frames whose
        paint reads the reduced passes itself (list order, no ``full_passes``): a frame
        under four lights then costs about twice a one-light frame, not four times, and
        the first light (the key light) keeps its shadows' edges (docs/conventions.md).
    """

    scale: float = 1.0
    oversample: float = SCAN_OVERSAMPLE
    ao_directions: int | None = None
    ao_samples: int | None = None
    ao: Literal["multiscale"] | None = None
    shadow_step: float | None = None
    angular: float = 1.0
    edges: Literal["walk", "blend"] = "walk"
    extra_lights_scale: float | None = None
    name: str = "full"

    def __post_init__(self) -> None:
        if not 0.0 < self.scale <= 1.0:
            raise ValueError(f"scale: expected a fraction in (0, 1], got {self.scale}")
        if not 0.5 <= self.oversample <= 4.0:
            raise ValueError(
                f"oversample: expected 0.5 to 4 samples per pixel, got {self.oversample}"
            )
        if not 0.25 <= self.angular <= 1.0:
            raise ValueError(
                f"angular: expected 0.25 to 1 rays per sample spacing, got {self.angular}"
            )
        if self.extra_lights_scale is not None and not (
            0.0 < self.extra_lights_scale <= self.scale
        ):
            raise ValueError(
                f"extra_lights_scale: expected a fraction in (0, scale = {self.scale}], "
                f"got {self.extra_lights_scale}"
            )
        if self.shadow_step is not None and not 0.05 <= self.shadow_step <= 4.0:
            raise ValueError(f"shadow_step: expected 0.05 to 4 px, got {self.shadow_step}")
        for field, value in (
            ("ao_directions", self.ao_directions),
            ("ao_samples", self.ao_samples),
        ):
            if value is not None and value < 1:
                raise ValueError(f"{field}: expected at least 1, got {value}")

    def apply(self, document: Document) -> Document:
        """``document`` with this level's AO and shadow-step settings (itself when they change
        nothing)."""
        settings = document.render
        update: dict[str, object] = {}
        if self.ao is not None and settings.ao == "horizon":
            update["ao"] = self.ao
        if self.ao_directions is not None and self.ao_directions < settings.ao_directions:
            update["ao_directions"] = self.ao_directions
        if self.shadow_step is not None and self.shadow_step > settings.shadow_step_px:
            update["shadow_step_px"] = self.shadow_step
        if not update:
            return document
        return document.model_copy(update={"render": settings.model_copy(update=update)})


FULL = Quality()
#: best first; ``choose`` walks down this list
LEVELS: tuple[Quality, ...] = (
    FULL,
    Quality(scale=0.5, oversample=1.0, ao_directions=8, ao_samples=8, edges="blend", name="half"),
    Quality(
        scale=0.25,
        oversample=1.0,
        ao_directions=8,
        ao_samples=4,
        shadow_step=1.0,
        angular=0.5,
        edges="blend",
        extra_lights_scale=0.125,
        name="quarter-horizon-ao",
    ),
    Quality(
        scale=0.25,
        oversample=1.0,
        ao_directions=4,
        ao_samples=4,
        shadow_step=1.0,
        angular=0.5,
        edges="blend",
        extra_lights_scale=0.0625,
        name="quarter",
    ),
)


def choose(
    budget_s: float,
    baseline_s: float,
    costs_in_b: Mapping[str, float],
    levels: Sequence[Quality] = LEVELS,
) -> Quality:
    """The best level whose predicted frame time ``costs_in_b[name] · baseline_s`` fits
    ``budget_s``; the cheapest level when none fits. Levels without a cost are skipped."""
    if budget_s <= 0.0 or baseline_s <= 0.0:
        raise ValueError(
            f"budget_s, baseline_s: expected positive times, got {budget_s}, {baseline_s}"
        )
    known = [level for level in levels if level.name in costs_in_b]
    if not known:
        raise ValueError("costs_in_b: no cost for any level")
    for level in known:
        if costs_in_b[level.name] * baseline_s <= budget_s:
            return level
    return min(known, key=lambda level: costs_in_b[level.name])
