"""Build frozen config dataclasses from parsed YAML, validating as we go.

Every problem is a `ScenarioError` that names the source, the key path and the expected
form; a misspelt key suggests the closest known one. A field named `*_rad` may be given
in the file as `*_deg` (converted once here): people read and write degrees.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from forestnav.core.errors import ConfigError, ScenarioError
from forestnav.core.inputs import SEED_LIMIT as SEED_LIMIT
from forestnav.core.inputs import seed_ok as seed_ok

T = TypeVar("T")


def join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def suggest(key: str, known: list[str]) -> str:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean {close[0]!r}?"
    return f"unknown key; known keys: {', '.join(sorted(known))}"


def check_keys(data: Mapping[str, Any], known: list[str], path: str, source: str) -> None:
    for key in data:
        if not isinstance(key, str):
            raise ScenarioError(source, join(path, str(key)), "keys must be strings")
        if key not in known:
            raise ScenarioError(source, join(path, key), suggest(key, known))


def expect_mapping(value: Any, path: str, source: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(source, path, f"expected a mapping of keys, got {describe(value)}")
    return value


def expect_list(value: Any, path: str, source: str) -> list[Any]:
    if not isinstance(value, list):
        raise ScenarioError(source, path, f"expected a list, got {describe(value)}")
    return value


def describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, int | float):
        return f"a number ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "a mapping"
    return type(value).__name__


def to_float(value: Any, path: str, source: str, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(source, path, f"expected a number, got {describe(value)}")
    try:
        out = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise ScenarioError(source, path, "expected a finite number, got an integer too large for one") from None
    if not math.isfinite(out):
        raise ScenarioError(source, path, f"expected a finite number, got {value}")
    if minimum is not None and out < minimum:
        raise ScenarioError(source, path, f"expected a number >= {minimum}, got {value}")
    return out


def to_int(value: Any, path: str, source: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(source, path, f"expected an integer, got {describe(value)}")
    return int(value)


def to_str(value: Any, path: str, source: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(source, path, f"expected a string, got {describe(value)}")
    return value


def to_bool(value: Any, path: str, source: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(source, path, f"expected true or false, got {describe(value)}")
    return value


def to_point(value: Any, path: str, source: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(source, path, f"expected a point [x, y] in metres, got {describe(value)}")
    return to_float(value[0], join(path, 0), source), to_float(value[1], join(path, 1), source)


def _convert(value: Any, hint: Any, path: str, source: str, base: Any = None) -> Any:
    origin = typing.get_origin(hint)
    if hint is float:
        return to_float(value, path, source)
    if hint is int:
        return to_int(value, path, source)
    if hint is bool:
        return to_bool(value, path, source)
    if hint is str:
        return to_str(value, path, source)
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return from_mapping(hint, value, path, source, base=base if isinstance(base, hint) else None)
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], path, source)
    if origin is tuple:
        targs = typing.get_args(hint)
        seq = expect_list(value, path, source)
        if len(targs) == 2 and targs[1] is Ellipsis:
            return tuple(_convert(v, targs[0], join(path, i), source) for i, v in enumerate(seq))
        if len(seq) != len(targs):
            raise ScenarioError(source, path, f"expected a list of {len(targs)} values, got {len(seq)}")
        return tuple(_convert(v, a, join(path, i), source) for i, (v, a) in enumerate(zip(seq, targs, strict=True)))
    if origin is dict:
        return dict(expect_mapping(value, path, source))
    raise TypeError(f"config type {hint!r} at {path} is not supported")  # a programming error, not input


def _field_default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def from_mapping(cls: type[T], data: Any, path: str, source: str, *, base: T | None = None) -> T:
    """Build dataclass `cls` from a mapping; missing keys keep their defaults, or `base`'s values.

    A nested section keeps the values of its parent's default for the keys it does not give
    (`mounts: {lidar: {up_m: 1.2}}` keeps the LiDAR's default forward offset).
    """
    mapping = expect_mapping(data, path, source)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    known = list(fields) + [n[: -len("_rad")] + "_deg" for n in fields if n.endswith("_rad")]
    check_keys(mapping, known, path, source)
    kwargs: dict[str, Any] = {}
    for key, value in mapping.items():
        if key.endswith("_deg") and key not in fields:
            name = key[: -len("_deg")] + "_rad"
            if name in mapping:
                raise ScenarioError(source, join(path, key), f"give either {key!r} or {name!r}, not both")
            kwargs[name] = math.radians(to_float(value, join(path, key), source))
        else:
            hint = hints[key]
            sub_base = None
            if dataclasses.is_dataclass(hint):
                sub_base = getattr(base, key) if base is not None else _field_default(fields[key])
            kwargs[key] = _convert(value, hint, join(path, key), source, sub_base)
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs
        and base is None
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ScenarioError(source, join(path, missing[0]), "required key is missing")
    try:
        if base is not None:
            return dataclasses.replace(base, **kwargs)  # type: ignore[type-var]
        return cls(**kwargs)
    except (ValueError, ConfigError) as err:  # __post_init__ range checks
        raise ScenarioError(source, path, str(err)) from None
