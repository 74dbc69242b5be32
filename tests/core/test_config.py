"""`from_mapping`: config dataclasses from YAML mappings, with defaults or a base, `_deg` keys and key-path errors."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from forestnav.core.config import from_mapping
from forestnav.core.errors import ScenarioError


@dataclass(frozen=True)
class Mount:
    fwd_m: float = 0.9
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Box:
    name: str
    gain: float = 1.0
    limit_rad: float = 0.5
    mount: Mount = field(default_factory=Mount)
    weights: tuple[float, float, float] = (1.0, 2.0, 3.0)
    radius_m: float | None = None

    def __post_init__(self) -> None:
        if self.gain < 0.0:
            raise ValueError(f"gain must be >= 0, got {self.gain}")


def test_keys_not_given_keep_the_dataclass_defaults() -> None:
    assert from_mapping(Box, {"name": "b"}, "box", "f.yaml") == Box("b")


def test_keys_not_given_keep_the_base_values_and_a_nested_section_keeps_the_bases_nested_values() -> None:
    base = Box("b", gain=2.0, mount=Mount(fwd_m=1.2, yaw_rad=0.1), radius_m=3.0)
    out = from_mapping(Box, {"limit_rad": 0.2, "mount": {"yaw_rad": 0.3}}, "box", "f.yaml", base=base)
    assert out == Box("b", gain=2.0, limit_rad=0.2, mount=Mount(fwd_m=1.2, yaw_rad=0.3), radius_m=3.0)


def test_without_a_base_a_nested_section_keeps_the_fields_default() -> None:
    out = from_mapping(Box, {"name": "b", "mount": {"yaw_rad": 0.3}}, "box", "f.yaml")
    assert out.mount == Mount(fwd_m=0.9, yaw_rad=0.3)


def test_with_a_base_a_required_key_may_be_left_out() -> None:
    assert from_mapping(Box, {"gain": 3.0}, "box", "f.yaml", base=Box("b")).name == "b"


def test_a_deg_key_sets_the_rad_field_converted_once() -> None:
    out = from_mapping(Box, {"name": "b", "limit_deg": 30, "mount": {"yaw_deg": -90}}, "box", "f.yaml")
    assert out.limit_rad == math.radians(30)
    assert out.mount.yaw_rad == math.radians(-90)


@pytest.mark.parametrize(
    ("data", "path", "problem"),
    [
        ({"name": "b", "limit_deg": 30, "limit_rad": 0.5}, "box.limit_deg", "not both"),
        ({"gain": 1.0}, "box.name", "required key is missing"),
        ({"name": "b", "gian": 1.0}, "box.gian", "did you mean 'gain'"),
        ({"name": "b", "mount": {"fwd": 1.0}}, "box.mount.fwd", "did you mean 'fwd_m'"),
        ({"name": "b", "weights": [1, 2]}, "box.weights", "expected a list of 3 values, got 2"),
        ({"name": "b", "weights": [1, "x", 3]}, "box.weights[1]", "expected a number"),
        ({"name": "b", "gain": True}, "box.gain", "expected a number, got a boolean"),
        ({"name": "b", "gain": -1.0}, "box", "gain must be >= 0"),
        ({"name": 3}, "box.name", "expected a string"),
    ],
)
def test_a_bad_value_names_its_key_path(data: dict[str, object], path: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        from_mapping(Box, data, "box", "f.yaml")
    assert (exc.value.source, exc.value.key_path) == ("f.yaml", path)
    assert problem in exc.value.problem


def test_an_optional_value_may_be_null_or_a_number() -> None:
    assert from_mapping(Box, {"name": "b", "radius_m": None}, "box", "f.yaml").radius_m is None
    assert from_mapping(Box, {"name": "b", "radius_m": 2}, "box", "f.yaml").radius_m == 2.0
