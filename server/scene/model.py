"""The mock-3D document model (DESIGN.md §5), versioned.

Every model is immutable (``frozen``) and refuses unknown fields, so a typo in a
document is an error that names the field instead of a silently ignored value.
Images are referenced by string keys into an image table that travels beside the
document (in a ``.mock3d`` bundle the keys are the SHA-256 of the PNG files).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from server.scene.complex import Complex

SCHEMA_VERSION = 1
MAX_LAYERS = 64
MAX_LIGHTS = 16
MAX_CANVAS_PX = 8192

Unit = Annotated[float, Field(ge=0.0, le=1.0)]
Rgb = tuple[Unit, Unit, Unit]
Rgba = tuple[Unit, Unit, Unit, Unit]
Identifier = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")]
ImageKey = Annotated[str, Field(pattern=r"^[A-Za-z0-9_./-]{1,128}$")]
Finite = Annotated[float, Field(allow_inf_nan=False)]

ChannelKind = Literal["shape", "dark", "light", "albedo", "specular", "transparency", "depth"]
CHANNEL_KINDS: tuple[str, ...] = (
    "shape",
    "dark",
    "light",
    "albedo",
    "specular",
    "transparency",
    "depth",
)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Canvas(_Model):
    """Canvas size in pixels; the scene spans ``[0, width] × [0, height]``."""

    width: Annotated[int, Field(ge=1, le=MAX_CANVAS_PX)]
    height: Annotated[int, Field(ge=1, le=MAX_CANVAS_PX)]


class PointLight(_Model):
    """A point light at ``position = (x, y, z)``; ``z`` is the height above the canvas."""

    kind: Literal["point"] = "point"
    position: tuple[Finite, Finite, Finite]
    color: Rgb = (1.0, 1.0, 1.0)
    intensity: Annotated[float, Field(ge=0.0, le=100.0)] = 1.0
    radius_px: Annotated[float, Field(ge=0.0, le=10_000.0)] = 0.0
    decay: Annotated[float, Field(ge=0.0, le=100.0)] = 0.0


class DirectionalLight(_Model):
    """A light at infinity; ``direction`` points toward the light and has ``z > 0``.

    The direction is normalised on validation.
    """

    kind: Literal["directional"] = "directional"
    direction: tuple[Finite, Finite, Finite]
    color: Rgb = (1.0, 1.0, 1.0)
    intensity: Annotated[float, Field(ge=0.0, le=100.0)] = 1.0
    angular_radius_deg: Annotated[float, Field(ge=0.0, le=45.0)] = 0.0

    @field_validator("direction")
    @classmethod
    def _unit_upward(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(c * c for c in value))
        if norm < 1e-12:
            raise ValueError("direction must not be the zero vector")
        # an already-unit vector is kept bit for bit, so that JSON round trips are lossless
        unit = (
            value
            if abs(norm - 1.0) < 1e-12
            else (value[0] / norm, value[1] / norm, value[2] / norm)
        )
        if unit[2] <= 0.0:
            raise ValueError("direction must point toward the viewer side (z > 0)")
        return unit


Light = Annotated[PointLight | DirectionalLight, Field(discriminator="kind")]


class Placement(_Model):
    """Where a layer's image lands on the canvas (CSS-like: origin at the layer centre).

    A layer of ``w × h`` pixels maps its local point ``u`` to the canvas point
    ``(x, y) + c + R(rotation_deg) · scale · F · (u − c)`` with ``c = (w/2, h/2)``
    and ``F`` the flips. Positive rotation turns clockwise on screen (y is down).
    The identity placement maps image pixel ``(row, col)`` onto canvas pixel ``(row, col)``.
    """

    x: Finite = 0.0
    y: Finite = 0.0
    scale: Annotated[float, Field(gt=0.0, le=64.0)] = 1.0
    rotation_deg: Finite = 0.0
    flip_x: bool = False
    flip_y: bool = False


class Material(_Model):
    """Per-layer shape, shading and compositing parameters (DESIGN.md §2–4)."""

    s0: Annotated[float, Field(ge=-10.0, le=10.0)] = 1.0
    s1: Annotated[float, Field(ge=-10.0, le=10.0)] = 1.0
    s2: Annotated[float, Field(ge=0.0, le=10.0)] = 0.5
    n: Annotated[int, Field(ge=0, le=1024)] = 0
    s: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    ramp_lo: Annotated[float, Field(ge=-1.0, le=1.0)] = 0.0
    ramp_hi: Annotated[float, Field(ge=-1.0, le=1.0)] = 1.0
    color: Rgb = (0.8, 0.8, 0.8)
    shadow_tint: Rgb = (0.25, 0.25, 0.35)
    specular: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0
    shininess: Annotated[float, Field(ge=1.0, le=10_000.0)] = 50.0
    opacity: Unit = 1.0
    material_opacity: Rgb = (1.0, 1.0, 1.0)
    refraction: Literal["linear", "snell"] = "linear"
    refraction_a: Annotated[float, Field(ge=-1.0, le=1.0)] = 0.25
    ior: Annotated[float, Field(ge=1.0, le=4.0)] = 1.5
    refraction_gap_px: Annotated[float, Field(ge=0.0, le=10_000.0)] = 0.0
    reflection: Literal["field", "plane"] = "field"
    env_distance_px: Annotated[float, Field(ge=0.0, le=10_000.0)] = 20.0
    env_slide: Annotated[float, Field(ge=0.0, le=10.0)] = 0.2
    gloss: Annotated[float, Field(ge=0.0, le=16.0)] = 0.0
    translucency: Annotated[float, Field(ge=0.0, le=16.0)] = 0.0
    translucency_blur: Annotated[float, Field(ge=0.0, le=1000.0)] = 20.0
    fresnel: Literal["mock3d", "shapemap", "schlick"] = "mock3d"
    fresnel_bias: Annotated[float, Field(ge=-1.0, le=1.0)] = 0.0
    fresnel_beta: Annotated[float, Field(ge=0.0, le=1.0)] = 0.3
    fresnel_gamma: Annotated[float, Field(ge=0.0, le=1.0)] = 0.6
    casts_shadows: bool = True
    receives_shadows: bool = True
    receives_ao: bool = True

    @model_validator(mode="after")
    def _ordered_knobs(self) -> Material:
        if self.ramp_hi <= self.ramp_lo:
            raise ValueError("ramp_hi must be greater than ramp_lo")
        if self.fresnel_gamma < self.fresnel_beta:
            raise ValueError("fresnel_gamma must not be less than fresnel_beta")
        return self


class ShapeImport(_Model):
    """How a shape map's pixels are read (DESIGN.md §1): explicit, never guessed."""

    convention: Literal["normal_gl", "normal_dx", "painted_lit_left"] = "normal_gl"
    blue: Literal["thickness", "nz_signed", "nz_unsigned"] = "thickness"


class Layer(_Model):
    """One image layer: a shape map plus optional paintings and masks."""

    id: Identifier
    name: Annotated[str, Field(max_length=200)] = ""
    visible: bool = True
    placement: Placement = Placement()
    z: Finite = 0.0
    tilt: tuple[Finite, Finite] = (0.0, 0.0)
    material: Material = Material()
    shape_import: ShapeImport = ShapeImport()
    channels: dict[ChannelKind, ImageKey]
    #: the layer's geometry as a 2-complex (DESIGN §7) in the layer's image pixels, or None
    #: (a billboard); with one, the server keeps ``shape`` and ``depth`` rasterised from it
    complex: Complex | None = None

    @field_validator("channels")
    @classmethod
    def _channel_set(cls, value: dict[str, str]) -> dict[str, str]:
        if "shape" not in value:
            raise ValueError("channels must include 'shape'")
        if ("dark" in value) != ("light" in value):
            raise ValueError("channels 'dark' and 'light' come together")
        if "albedo" in value and "dark" in value:
            raise ValueError("give either 'albedo' or 'dark' and 'light', not both")
        return value

    @property
    def has_depth(self) -> bool:
        """Whether this layer carries depth beyond its field (base z, tilt, depth channel)."""
        return self.z != 0.0 or self.tilt != (0.0, 0.0) or "depth" in self.channels


class RenderSettings(_Model):
    """Effect toggles and quality of a render."""

    shadows: bool = True
    soft_shadows: bool = True
    ao: Literal["off", "horizon", "divergence", "multiscale"] = "horizon"
    ao_directions: Annotated[int, Field(ge=1, le=64)] = 8
    ao_radius: Annotated[float, Field(gt=0.0, le=1.0)] = 0.05
    ao_strength: Annotated[float, Field(ge=0.0, le=10.0)] = 1.0
    specular: bool = True
    reflection: bool = True
    refraction: bool = True
    layer_order: Literal["auto", "list", "depth"] = "auto"
    step_px: Annotated[float, Field(ge=0.05, le=2.0)] = 0.25
    shadow_step_px: Annotated[float, Field(ge=0.05, le=4.0)] = 0.5
    soft_shadow_rays: Annotated[int, Field(ge=2, le=256)] = 16


class Background(_Model):
    """What lies behind every layer: a colour, or an image stretched over the canvas."""

    color: Rgba = (1.0, 1.0, 1.0, 1.0)
    image: ImageKey | None = None


class Environment(_Model):
    """The reflected image EI (DESIGN.md §4): a colour, or an image."""

    color: Rgb = (0.55, 0.6, 0.7)
    image: ImageKey | None = None


class Document(_Model):
    """A mock-3D document: canvas, lights, layers (back to front) and settings."""

    schema_version: Literal[1] = 1
    id: Identifier
    title: Annotated[str, Field(max_length=500)] = ""
    canvas: Canvas
    background: Background = Background()
    environment: Environment = Environment()
    lights: Annotated[list[Light], Field(max_length=MAX_LIGHTS)] = []
    ambient: Unit = 0.0
    render: RenderSettings = RenderSettings()
    default_ray_angle_deg: Finite = 90.0
    layers: Annotated[list[Layer], Field(max_length=MAX_LAYERS)] = []
    version: Annotated[int, Field(ge=0)] = 0

    @field_validator("layers")
    @classmethod
    def _unique_layer_ids(cls, value: list[Layer]) -> list[Layer]:
        ids = [layer.id for layer in value]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"layer ids must be unique; repeated: {', '.join(duplicates)}")
        return value

    def image_keys(self) -> set[str]:
        """Every image key the document references."""
        keys = {key for layer in self.layers for key in layer.channels.values()}
        for ref in (self.background.image, self.environment.image):
            if ref is not None:
                keys.add(ref)
        return keys

    def rekeyed(self, mapping: dict[str, str]) -> Document:
        """A copy whose image keys are replaced through ``mapping`` (missing keys stay)."""
        layers = [
            layer.model_copy(
                update={"channels": {k: mapping.get(v, v) for k, v in layer.channels.items()}}
            )
            for layer in self.layers
        ]
        background = self.background.model_copy(
            update={"image": mapping.get(self.background.image or "", self.background.image)}
        )
        environment = self.environment.model_copy(
            update={"image": mapping.get(self.environment.image or "", self.environment.image)}
        )
        return self.model_copy(
            update={"layers": layers, "background": background, "environment": environment}
        )
