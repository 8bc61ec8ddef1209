"""The one validation path: typed fields of frozen dataclasses, numbers, names and choices.

Every value a user gives — from the registry, a TOML file, ``--set``, a JSON table or a
dataclass built in Python — goes through :func:`from_dict`, which checks each field
against its type annotation and then calls the dataclass's own ``validate(where)``.
Checks are strict: where a number is expected only a real number is taken (no ``true``,
no ``"100"``); a whole number must be an integer; a string must be a string. The only
conversions are the lossless ones: an integer where a float is expected, a list where a
tuple is expected, and one number where a list of numbers is (the documented broadcast).

Every check raises :class:`mjdob.errors.ConfigError` with a one-line message naming the
field, what was given and what is allowed.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import re
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from .errors import ConfigError

#: longest shown value in a message (longer ones are cut with "...")
_SHOW = 60


def show(value: Any) -> str:
    """``repr(value)`` on one line, cut to a readable length (for error messages)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001  (a foreign object's repr may fail)
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= _SHOW else text[:_SHOW - 3] + "..."


def is_real(value: Any) -> bool:
    """A real number: int or float (numpy's too), not a bool, a string or anything else."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def check_choice(field: str, value: Any, allowed: Iterable[str]) -> str:
    allowed = sorted(allowed)
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(f"{field}: unknown value {show(value)}; allowed: {', '.join(allowed)}")
    return value


def check_real(field: str, value: Any) -> float:
    """One finite real number, as a float."""
    if not is_real(value):
        raise ConfigError(f"{field}: expected a number, got {show(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{field}: must be finite (no NaN or inf), got {show(value)}")
    return v


def check_int(field: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """A whole number (an integer, not ``1.0`` or ``true``) in ``[low, high]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{field}: expected a whole number, got {show(value)}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        rng = (f">= {low}" if high is None else f"<= {high}" if low is None
               else f"in {low}..{high}")
        raise ConfigError(f"{field}: must be {rng}, got {v}")
    return v


def env_whole_number(name: str) -> int | None:
    """The environment variable ``name`` as a whole number >= 1, None when unset or blank;
    ConfigError naming it otherwise."""
    import os
    value = os.environ.get(name, "").strip()
    if not value:
        return None
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(f"{name}: expected a whole number >= 1, got {value!r}")
    return n


def check_known(where: str, keys: Iterable[Any], allowed: Iterable[str]) -> None:
    """ConfigError naming the keys not in ``allowed`` and listing ``allowed`` in the order
    given (the caller sorts it where it wants it sorted)."""
    allowed = list(allowed)
    unknown = [k for k in keys if k not in allowed]
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {', '.join(sorted(map(str, unknown)))}; "
                          f"allowed: {', '.join(allowed)}")


def _reals(field: str, value: Any, depth: int = 0) -> None:
    """Every leaf of a nested list is a real number (raises ConfigError naming it)."""
    if isinstance(value, (list, tuple)):
        if depth > 3:
            raise ConfigError(f"{field}: lists nested too deeply, got {show(value)}")
        for v in value:
            _reals(field, v, depth + 1)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ConfigError(f"{field}: expected numbers, got an array of {value.dtype}")
    elif not is_real(value):
        raise ConfigError(f"{field}: expected a number or list of numbers, got {show(value)}")


def check_finite(field: str, value: Any) -> np.ndarray:
    """``value`` (a real number or a list of them) as a float array; NaN, inf, booleans,
    strings and ragged lists are refused."""
    _reals(field, value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{field}: expected a number or a list of numbers of equal "
                          f"lengths, got {show(value)}") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{field}: must be finite (no NaN or inf), got {show(value)}")
    return arr


def check_positive(field: str, value: Any) -> float:
    v = check_real(field, value)
    if v <= 0:
        raise ConfigError(f"{field}: must be > 0, got {show(value)}")
    return v


def check_string(field: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{field}: expected a string, got {show(value)}")
    return value


#: names become folder names (out/NAME) and labels: an identifier, never a path
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,99}$")


def check_name(field: str, value: Any, why: str = "since it names the output folder") -> str:
    """A name that is safe as one folder name: letters, digits, ``_ . + -``, starting with
    a letter or digit, at most 100 characters (no ``/``, no ``..``, no spaces)."""
    check_string(field, value)
    if not NAME_RE.match(value) or ".." in value:
        raise ConfigError(f"{field}: {show(value)} is not a valid name: use 1-100 letters, "
                          "digits and _ . + - (starting with a letter or digit; no '/', "
                          f"'..' or spaces){', ' + why if why else ''}")
    return value


def _is_union(tp: Any) -> bool:
    origin = typing.get_origin(tp)
    return origin is typing.Union or str(origin) == "<class 'types.UnionType'>"


def describe(tp: Any) -> str:
    """A type annotation in a user's words, for messages."""
    if tp is float:
        return "a number"
    if tp is int:
        return "a whole number"
    if tp is str:
        return "a string"
    if tp is bool:
        return "true or false"
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {describe(args[0]).removeprefix('a ')}s"
        return f"a list of {len(args)} values"
    if _is_union(tp):
        parts = [describe(a) for a in typing.get_args(tp) if a is not type(None)]
        return " or ".join(parts)
    if dataclasses.is_dataclass(tp):
        return "a table of fields"
    return getattr(tp, "__name__", str(tp))


def _coerce(field: str, tp: Any, value: Any) -> Any:
    """Check one value against the dataclass field type ``tp``; return it in that type
    (only lossless conversions: int -> float, list -> tuple, number -> 1-tuple)."""
    origin = typing.get_origin(tp)
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{field}: expected true or false, got {show(value)}")
        return bool(value)
    if tp is float:
        return check_real(field, value)
    if tp is int:
        return check_int(field, value)
    if tp is str:
        return check_string(field, value)
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, np.ndarray) and value.ndim == 1:
            value = list(value)
        if is_real(value):
            value = [value]   # one number where a list of numbers is asked: a 1-list
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{field}: expected {describe(tp)}, got {show(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{field}[{i}]", args[0], v) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{field}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(f"{field}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value)))
    if _is_union(tp):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return None
        if value is None:
            raise ConfigError(f"{field}: expected {describe(tp)}, got None")
        errors = {}
        for a in args:
            try:
                return _coerce(field, a, value)
            except ConfigError as err:
                errors[a] = str(err)
        # a list given: the list alternative's error says what is wrong inside it
        if isinstance(value, (list, tuple)):
            for a, msg in errors.items():
                if typing.get_origin(a) is tuple:
                    raise ConfigError(msg)
        raise ConfigError(next(iter(errors.values())))
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, field)
    if tp is dict or origin is dict or origin is Mapping:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{field}: expected a table, got {show(value)}")
        return value
    return value   # Any, or a type this module does not know: the class's validate decides


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001  (a user's class with unresolvable annotations)
        return {f.name: Any for f in dataclasses.fields(cls)}


def fields_of(obj: Any) -> dict[str, Any]:
    """The init fields of a dataclass instance as a plain mapping (no conversion)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}


def from_dict(cls: type, data: Any, where: str) -> Any:
    """Build the frozen dataclass ``cls`` from a mapping, refusing unknown or bad fields.

    An instance of ``cls`` itself (built in Python, e.g. with ``dataclasses.replace``) is
    checked the same way, field by field, and comes back normalized. ``where`` is the
    dotted path used in error messages (e.g. ``"observer"``).
    """
    if data is None:
        data = {}
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        if type(data) is not cls:
            raise ConfigError(f"{where}: expected {cls.__name__} (or a table of its fields), "
                              f"got a {type(data).__name__}")
        data = fields_of(data)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table of fields, got {show(data)}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    check_known(where, data, sorted(fields))
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(f"{where}.{name}", hints.get(name, Any), value)
    missing = [n for n, f in fields.items() if n not in kwargs
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{where}: missing required field(s) {', '.join(missing)}")
    try:
        obj = cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as err:   # a class's own __post_init__ refusing it
        raise ConfigError(f"{where}: {err}") from None
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check(where)
        except ConfigError:
            raise
        except (TypeError, ValueError, ArithmeticError) as err:  # a user's own validate
            raise ConfigError(f"{where}: {err}") from None
    return obj


def tagged_from_dict(data: Any, where: str, tag: str, choices: Mapping[str, type]) -> Any:
    """A table whose ``tag`` field (e.g. ``type`` or ``kind``) picks the dataclass in
    ``choices`` that the remaining fields build. An instance of one of those dataclasses
    is checked like a table of its fields."""
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        if type(data) not in choices.values():
            allowed = ", ".join(c.__name__ for c in choices.values())
            raise ConfigError(f"{where}: a {type(data).__name__} is not one of the "
                              f"registered kinds ({allowed})")
        return from_dict(type(data), data, where)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a table with a '{tag}', got {show(data)}")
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
    return obj


def strict_json(obj: Any) -> Any:
    """``obj`` with every value JSON can hold strictly: NaN and infinities become ``null``
    (strict parsers refuse bare ``NaN``), numpy values plain numbers and lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    if isinstance(obj, np.generic):
        return strict_json(obj.item())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return strict_json(to_plain(obj))
    return obj
