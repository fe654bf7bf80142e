"""The document model: validation that names the field, and JSON round trips (DESIGN.md §5)."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from server.scene.model import (
    Canvas,
    DirectionalLight,
    Document,
    Layer,
    Material,
    PointLight,
)


def _document(**fields: object) -> Document:
    base: dict[str, object] = {"id": "d1", "canvas": {"width": 8, "height": 4}}
    base.update(fields)
    return Document.model_validate(base)


def test_document_json_round_trip_is_lossless() -> None:
    """model_dump → model_validate gives an equal document, lights and layers included."""
    document = _document(
        lights=[
            {"kind": "point", "position": (1, 2, 3), "radius_px": 2},
            {"kind": "directional", "direction": (1, 0, 1)},
        ],
        layers=[{"id": "a", "channels": {"shape": "s", "albedo": "t"}, "tilt": (0.1, 0.0)}],
    )
    again = Document.model_validate_json(document.model_dump_json())
    assert again == document
    assert isinstance(again.lights[0], PointLight) and isinstance(again.lights[1], DirectionalLight)


def test_directional_light_is_normalised_and_must_face_up() -> None:
    """direction is stored as a unit vector; z ≤ 0 is refused."""
    light = DirectionalLight(direction=(3.0, 0.0, 4.0))
    assert light.direction == pytest.approx((0.6, 0.0, 0.8))
    with pytest.raises(ValidationError, match="direction"):
        DirectionalLight(direction=(1.0, 0.0, -0.1))
    with pytest.raises(ValidationError, match="zero vector"):
        DirectionalLight(direction=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("fields", "where"),
    [
        ({"canvas": {"width": 0, "height": 4}}, "canvas.width"),
        ({"canvas": {"width": 8, "height": 99999}}, "canvas.height"),
        ({"id": "has space"}, "id"),
        ({"layers": [{"id": "a", "channels": {"albedo": "x"}}]}, "layers.0.channels"),
        (
            {"layers": [{"id": "a", "channels": {"shape": "s", "glow": "x"}}]},
            "layers.0.channels.glow",
        ),
        ({"layers": [{"id": "a", "channels": {"shape": "s", "dark": "x"}}]}, "layers.0.channels"),
        (
            {"layers": [{"id": "a", "channels": {"shape": "s"}, "material": {"s": 0}}]},
            "layers.0.material.s",
        ),
        (
            {"layers": [{"id": "a", "channels": {"shape": "s"}, "material": {"opacity": 2}}]},
            "layers.0.material.opacity",
        ),
        ({"layers": [{"id": "a", "channels": {"shape": "s"}, "colour": 1}]}, "layers.0.colour"),
        ({"lights": [{"kind": "spot", "position": (0, 0, 1)}]}, "lights.0"),
        (
            {"lights": [{"kind": "point", "position": (0, math.nan, 1)}]},
            "lights.0.point.position.1",
        ),
        ({"ambient": -0.5}, "ambient"),
        ({"schema_version": 2}, "schema_version"),
    ],
)
def test_document_validation_names_the_field(fields: dict[str, object], where: str) -> None:
    """Every bad field is a ValidationError (a ValueError) whose message names its path."""
    with pytest.raises(ValueError, match=where.replace(".", r"\.")):
        _document(**fields)


def test_layer_ids_must_be_unique() -> None:
    """Two layers with one id are refused, naming the id."""
    layer = {"id": "twin", "channels": {"shape": "s"}}
    with pytest.raises(ValidationError, match="repeated: twin"):
        _document(layers=[layer, layer])


def test_material_ramp_and_fresnel_knots_must_be_ordered() -> None:
    """ramp_hi > ramp_lo and fresnel_gamma ≥ fresnel_beta."""
    with pytest.raises(ValidationError, match="ramp_hi"):
        Material(ramp_lo=0.5, ramp_hi=0.5)
    with pytest.raises(ValidationError, match="fresnel_gamma"):
        Material(fresnel_beta=0.7, fresnel_gamma=0.2)


def test_models_are_immutable() -> None:
    """Documents change only through copies (version bumps are explicit)."""
    document = _document()
    with pytest.raises(ValidationError):
        document.title = "changed"  # type: ignore[misc]


def test_image_keys_and_rekeying() -> None:
    """image_keys lists every referenced image; rekeyed maps them all, nothing else changes."""
    document = _document(
        background={"image": "bg"},
        layers=[Layer(id="a", channels={"shape": "s", "light": "l", "dark": "d"})],
    )
    assert document.image_keys() == {"bg", "s", "l", "d"}
    moved = document.rekeyed({"bg": "B", "s": "S"})
    assert moved.image_keys() == {"B", "S", "l", "d"}
    assert moved.layers[0].id == "a" and moved.canvas == Canvas(width=8, height=4)


def test_layer_has_depth_only_with_z_tilt_or_depth_channel() -> None:
    """has_depth decides automatic per-pixel ordering (docs/conventions.md)."""
    assert not Layer(id="a", channels={"shape": "s"}).has_depth
    assert Layer(id="a", channels={"shape": "s"}, z=1.0).has_depth
    assert Layer(id="a", channels={"shape": "s"}, tilt=(0.0, 0.1)).has_depth
    assert Layer(id="a", channels={"shape": "s", "depth": "z"}).has_depth
