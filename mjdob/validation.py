"""Small checks shared by every component: finite numbers, positive periods, known names.

Every check raises :class:`mjdob.errors.ConfigError` with a message naming the field.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from .errors import ConfigError


def check_choice(field: str, value: str, allowed: Iterable[str]) -> str:
    allowed = sorted(allowed)
    if value not in allowed:
        raise ConfigError(f"{field}: unknown value {value!r}; allowed: {', '.join(allowed)}")
    return value


def check_finite(field: str, value: Any) -> np.ndarray:
    """Return ``value`` as a float array, refusing NaN, inf and non-numbers."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a number or list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{field}: must be finite (no NaN or inf), got {value!r}")
    return arr


def check_positive(field: str, value: Any) -> float:
    v = float(check_finite(field, value))
    if v <= 0:
        raise ConfigError(f"{field}: must be > 0, got {value!r}")
    return v


def _coerce(field: str, tp: Any, value: Any) -> Any:
    """Coerce one TOML/JSON value to the dataclass field type ``tp``, checking it."""
    origin = typing.get_origin(tp)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{field}: expected true or false, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{field}: expected a number, got {value!r}")
        return float(check_finite(field, value))
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{field}: expected a whole number, got {value!r}")
        return int(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{field}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            value = [value] if isinstance(value, (int, float)) and not isinstance(value, bool) \
                else value
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{field}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{field}[{i}]", args[0], v) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{field}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(f"{field}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value)))
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        errors = []
        for a in args:
            try:
                return _coerce(field, a, value)
            except ConfigError as err:
                errors.append(str(err))
        raise ConfigError(errors[0])
    if tp is Any or tp is dict or origin is dict:
        return value
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, field)
    return value


def from_dict(cls: type, data: Mapping[str, Any] | None, where: str) -> Any:
    """Build the frozen dataclass ``cls`` from a mapping, refusing unknown or bad fields.

    ``where`` is the dotted path used in error messages (e.g. ``"observer"``).
    """
    if data is None:
        data = {}
    if dataclasses.is_dataclass(data):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table of fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ConfigError(
            f"{where}: unknown field(s) {', '.join(sorted(unknown))}; "
            f"allowed: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(f"{where}.{name}", hints[name], value)
    missing = [n for n, f in fields.items() if n not in kwargs
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{where}: missing required field(s) {', '.join(missing)}")
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        check(where)
    return obj


def tagged_from_dict(data: Any, where: str, tag: str, choices: Mapping[str, type]) -> Any:
    """A table whose ``tag`` field (e.g. ``type`` or ``kind``) picks the dataclass in
    ``choices`` that the remaining fields build; dataclass instances pass through."""
    if dataclasses.is_dataclass(data):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table with a '{tag}', got {data!r}")
    if tag not in data:
        raise ConfigError(f"{where}.{tag}: missing; allowed: {', '.join(sorted(choices))}")
    name = check_choice(f"{where}.{tag}", data[tag], choices)
    return from_dict(choices[name], {k: v for k, v in data.items() if k != tag}, where)


def to_plain(obj: Any) -> Any:
    """Dataclasses, tuples and numpy values -> plain dict/list/float for TOML and JSON."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if getattr(obj, f.name) is not None}
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and math.isnan(obj):
        return "nan"
    return obj
