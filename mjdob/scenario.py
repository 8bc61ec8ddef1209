"""Scenario: a frozen, serialisable description of one closed-loop run.

A scenario names the plant kind and holds its nominal parameters, the plant's mismatch
(relative error of each true parameter: ``true = nominal * (1 + mismatch)``), the
disturbance terms, the measurement noise, the sensor and actuator imperfections
(``sensor``, ``actuator``: docs/PERTURBATIONS.md), the observer, controller and reference,
the horizon, the controller period, the physics step and the seed. All values are SI (s, m,
N, kg, K, rad) unless a field's docstring says otherwise.

The same spec loads from and saves to TOML (:func:`load_toml`, :func:`save_toml`), and
:func:`apply_overrides` applies ``key=value`` strings as given by ``--set``.
"""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import tomli_w

from . import actuators, sensors
from .disturbances import term_from_dict, term_to_dict
from .drift import drift_terms
from .errors import ConfigError
from .observers.spec import ObserverSpec  # lives beside the observers; re-exported here
from .registry import plant_kind
from .validation import (check_choice, check_int, check_known, check_name, check_positive,
                         check_real, check_string, from_dict, is_real, show, tagged_from_dict,
                         to_plain)

__all__ = ["ObserverSpec", "Scenario", "apply_overrides", "dumps_toml", "from_spec",
           "load_toml", "parse_value", "save_toml"]

TOP_FIELDS = ("name", "plant", "description", "tags", "params", "mismatch", "disturbances",
              "noise", "observer", "controller", "reference", "horizon", "dt_control",
              "dt_physics", "seed", "record_period", "sensor", "actuator", "drift")


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run. Built from a table with :func:`from_spec`, or directly; either
    way (and after ``dataclasses.replace``) every field is checked in ``__post_init__``,
    the sections given as tables or dataclass instances alike, so an invalid scenario
    cannot be made."""

    name: str
    plant: str
    params: Any
    controller: Any
    reference: Any
    observer: ObserverSpec = ObserverSpec()
    description: str = ""
    tags: tuple[str, ...] = ()
    mismatch: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    disturbances: tuple[Any, ...] = ()
    noise: tuple[float, ...] = ()   # measurement noise std per output (empty: none)
    horizon: float = 1.0           # s
    dt_control: float = 0.01       # s, controller period
    dt_physics: float = 0.001      # s, physics / ODE step
    seed: int = 0
    #: s between kept rows of the Result (0: every controller tick). Rows are every k-th
    #: tick with k = floor(record_period / dt_control) (at least 1), and always the last;
    #: the observer and controller still run every tick
    record_period: float = 0.0
    #: sensor imperfections per output (delay, bias, quantization, dropouts, outliers) and
    #: actuator limits per input (range, rate, delay): mjdob/sensors.py, mjdob/actuators.py
    sensor: sensors.SensorSpec = sensors.SensorSpec()
    actuator: actuators.ActuatorSpec = actuators.ActuatorSpec()
    #: schedules on true parameters during the run (mjdob.drift.DriftTerm, docs/DRIFT.md)
    drift: tuple[Any, ...] = ()

    def __post_init__(self):
        for name, value in _validated(self).items():
            object.__setattr__(self, name, value)

    # ---- derived -------------------------------------------------------------------------
    @property
    def kind(self):
        return plant_kind(self.plant)

    @property
    def substeps(self) -> int:
        """Physics steps per controller tick (checked whole at construction)."""
        return int(round(self.dt_control / self.dt_physics))

    @property
    def record_every(self) -> int:
        """Controller ticks between kept rows (see ``record_period``)."""
        return record_every(self.record_period, self.dt_control)

    @property
    def n_ticks(self) -> int:
        return int(math.floor(self.horizon / self.dt_control + 1e-9))

    def true_params(self):
        """The plant's parameters: nominal ones with the mismatch applied."""
        return _apply(self.params, self.mismatch)

    # ---- conversion ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {
            "name": self.name, "plant": self.plant, "description": self.description,
            "tags": list(self.tags), "horizon": self.horizon, "dt_control": self.dt_control,
            "dt_physics": self.dt_physics, "seed": self.seed, "noise": list(self.noise),
            "record_period": self.record_period,
            "params": to_plain(self.params), "mismatch": dict(self.mismatch),
            "observer": to_plain(self.observer),
            "controller": {"type": self.controller_type, **to_plain(self.controller)},
            "reference": {"type": self.reference_type, **to_plain(self.reference)},
            "disturbances": [term_to_dict(t) for t in self.disturbances],
            "sensor": to_plain(self.sensor), "actuator": to_plain(self.actuator),
            "drift": [to_plain(t) for t in self.drift],
        }
        return d

    @property
    def controller_type(self) -> str:
        return _name_of(self.kind.controllers, self.controller)

    @property
    def reference_type(self) -> str:
        return _name_of(self.kind.references, self.reference)


def record_every(record_period: float, dt_control: float) -> int:
    """Ticks between kept rows: ``floor(record_period / dt_control)``, at least 1."""
    return max(1, int(math.floor(record_period / dt_control + 1e-9)))


def _name_of(components, params) -> str:
    for name, comp in components.items():
        if type(params) is comp.params:
            return name
    raise ConfigError(f"no registered component takes parameters {type(params).__name__}")


def _typed_section(where: str, data: Any, components: dict) -> Any:
    return tagged_from_dict(data, where, "type", {k: c.params for k, c in components.items()})


def from_spec(data: Mapping[str, Any]) -> Scenario:
    """Validate a plain mapping (from TOML, JSON or Python) into a :class:`Scenario`."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"scenario: expected a table, got {type(data).__name__}")
    check_known("scenario", data, TOP_FIELDS)
    for req in ("name", "plant", "params", "controller", "reference"):
        if req not in data:
            raise ConfigError(f"scenario: missing required field {req!r}")
    return Scenario(**dict(data))


#: most physics steps per controller tick (the paper's plants use 1 to 10)
MAX_SUBSTEPS = 10**6
#: largest seed (numpy's SeedSequence takes any size; a TOML integer is 64-bit signed)
MAX_SEED = 2**63 - 1


def _validated(sc: Scenario) -> dict[str, Any]:
    """Every field of ``sc`` checked and normalized (the one validation path)."""
    out: dict[str, Any] = {}
    if not isinstance(sc.plant, str):
        raise ConfigError(f"plant: expected a plant name, got {show(sc.plant)}")
    kind = plant_kind(sc.plant)
    out["name"] = check_name("name", sc.name)
    out["description"] = check_string("description", sc.description)
    tags = sc.tags
    if isinstance(tags, str) or not isinstance(tags, (list, tuple)):
        raise ConfigError(f"tags: expected a list of strings, got {show(tags)}")
    out["tags"] = tuple(check_name(f"tags[{i}]", t, why="") for i, t in enumerate(tags))
    params = out["params"] = from_dict(kind.params, sc.params, "params")
    mismatch = out["mismatch"] = _mismatch(sc.mismatch, params)
    if mismatch:   # the true plant's parameters must be valid parameters too
        from_dict(kind.params, _apply(params, mismatch), "mismatch")
    terms = sc.disturbances
    if isinstance(terms, Mapping) or not isinstance(terms, (list, tuple)):
        raise ConfigError(f"disturbances: expected a list of tables, got {show(terms)}")
    out["disturbances"] = tuple(term_from_dict(t, f"disturbances[{i}]")
                                for i, t in enumerate(terms))
    noise = sc.noise
    if is_real(noise):
        noise = (noise,)
    if not isinstance(noise, (list, tuple)):
        raise ConfigError(f"noise: expected a list of standard deviations (one per output, "
                          f"or one for all), got {show(noise)}")
    noise = out["noise"] = tuple(check_real(f"noise[{i}]", v) for i, v in enumerate(noise))
    if any(v < 0 for v in noise):
        raise ConfigError(f"noise: standard deviations must be >= 0, got {list(noise)}")
    out["observer"] = from_dict(ObserverSpec, sc.observer, "observer")
    out["controller"] = _typed_section("controller", sc.controller, kind.controllers)
    out["reference"] = _typed_section("reference", sc.reference, kind.references)
    horizon = out["horizon"] = check_positive("horizon", sc.horizon)
    dt_c = out["dt_control"] = check_positive("dt_control", sc.dt_control)
    dt_p = out["dt_physics"] = check_positive("dt_physics", sc.dt_physics)
    ratio = dt_c / dt_p
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
        raise ConfigError(
            f"dt_control: must be a whole multiple of dt_physics ({dt_p} s); "
            f"got {dt_c} s = {ratio:.6g} physics steps")
    if dt_c > horizon:
        raise ConfigError(f"dt_control: must not exceed horizon ({horizon} s), got {dt_c} s")
    if round(ratio) > MAX_SUBSTEPS:
        raise ConfigError(f"dt_physics: {dt_p} s gives {ratio:.3g} physics steps per "
                          f"controller tick (dt_control / dt_physics), more than "
                          f"{MAX_SUBSTEPS:.0e}; raise dt_physics or lower dt_control")
    for i, term in enumerate(out["disturbances"]):
        # sampled per physics step: a sine's frequency or a chirp's f0 / f1 would alias
        for name in ("frequency", "f0", "f1"):
            f = getattr(term, name, None)
            if f is not None and f * dt_p >= 0.5:
                raise ConfigError(f"disturbances[{i}].{name}: {f} Hz is at or above the "
                                  f"physics step's Nyquist frequency 1 / (2 dt_physics) = "
                                  f"{0.5 / dt_p:.6g} Hz; the signal would alias")
    out["sensor"] = sensors.checked(sc.sensor, dt_p)
    out["actuator"] = actuators.checked(sc.actuator, dt_p)
    for sec in ("sensor", "actuator"):   # a delay of the whole run: nothing ever arrives
        for i, d in enumerate(out[sec].delay):
            if d >= horizon:
                raise ConfigError(f"{sec}.delay[{i}]: {d} s is not shorter than the run "
                                  f"(horizon = {horizon} s): the "
                                  f"{'controller would never see a measurement' if sec == 'sensor' else 'plant would never receive a command'}"
                                  "; allowed: 0 <= delay < horizon")
    out["drift"] = drift_terms(sc.drift, kind, params, _apply(params, mismatch), dt_p)
    out["seed"] = check_int("seed", sc.seed, 0, MAX_SEED)
    rec = out["record_period"] = check_real("record_period", sc.record_period)
    if rec < 0:
        raise ConfigError(f"record_period: expected seconds >= 0 between kept rows "
                          f"(0: every tick), got {show(sc.record_period)}")
    return out


def _mismatch(data: Any, params: Any) -> Mapping[str, float]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"mismatch: expected a table of parameter = relative error, "
                          f"got {show(data)}")
    allowed = [f.name for f in dataclasses.fields(params)
               if isinstance(getattr(params, f.name), float)]
    out = {}
    for k, v in data.items():
        check_choice("mismatch", k, allowed)
        rel = check_real(f"mismatch.{k}", v)
        if rel <= -1.0:
            raise ConfigError(f"mismatch.{k}: relative error must be > -1, got {show(v)}")
        out[k] = rel
    return MappingProxyType(out)


def _apply(params: Any, mismatch: Mapping[str, float]) -> Any:
    changes = {k: getattr(params, k) * (1.0 + v) for k, v in mismatch.items()}
    return dataclasses.replace(params, **changes)


# ---- TOML ------------------------------------------------------------------------------
def load_toml(path: str | Path) -> Scenario:
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise ConfigError(f"scenario file {path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"scenario file {path}: not UTF-8 text (byte {err.start}); a "
                          "TOML file is UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"scenario file {path}: malformed TOML: {err}") from None
    return from_spec(data)


def dumps_toml(scenario: Scenario, notes: bool = False) -> str:
    """The scenario as TOML. ``notes=True`` adds comments: the unit of each field where it
    is known, the value in hours (1/h, K/h, ...) where a time-based value is clearer so,
    and the parameter dataclass's own note (e.g. the paper's kWh or kg/h) where the
    value is the documented default. The comments do not change what the file loads as."""
    text = tomli_w.dumps(scenario.to_dict())
    return _annotate(text, _notes(scenario)) if notes else text


_TIME_FIELDS = {"horizon", "dt_control", "dt_physics", "record_period"}
_TERM_TIME = {"time", "start", "stop", "tau"}
_TERM_VALUE = {"value", "amplitude", "std"}


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.6g} h" if abs(seconds) >= 3600 else ""


def _per_hour(values, unit: str) -> str:
    """``values`` in ``unit`` (``X/s``) per hour instead, when that reads better."""
    vals = [values] if is_real(values) else list(values)
    if not unit.endswith("/s") or not vals or max(abs(v) for v in vals) >= 0.1 \
            or not any(vals):
        return ""
    per_h = ", ".join(f"{3600 * v:.6g}" for v in vals)
    return f"{per_h} {unit[:-2] or '1'}/h"


def _note(unit: str, extra: str) -> str:
    return f"{unit} = {extra}" if extra else unit


def _field_comments(cls: type) -> dict[str, str]:
    """``name: type = default  # comment`` lines of a dataclass's source: name -> comment."""
    import inspect
    import io
    import tokenize
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out, line_name = {}, {}
    try:
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.type == tokenize.NAME and tok.start[1] == 4 and tok.start[0] not in line_name:
                line_name[tok.start[0]] = tok.string
            elif tok.type == tokenize.COMMENT and tok.start[0] in line_name:
                out[line_name[tok.start[0]]] = " ".join(tok.string.lstrip("#").split())
    except (tokenize.TokenError, SyntaxError):
        return {}
    return out


def _notes(sc: Scenario) -> dict[str, str]:
    """Comment per TOML key path (``params.C2``, ``disturbances.1.value``)."""
    notes: dict[str, str] = {}
    for k in _TIME_FIELDS:
        notes[k] = _note("s", _hours(getattr(sc, k)))
    comments = _field_comments(type(sc.params))
    default = type(sc.params)()  if _has_defaults(type(sc.params)) else None
    for f in dataclasses.fields(sc.params):
        c = comments.get(f.name)
        if c and default is not None and getattr(default, f.name) == getattr(sc.params, f.name):
            notes[f"params.{f.name}"] = c
    if sc.mismatch:
        notes["mismatch"] = "relative error of each true parameter: true = nominal (1 + e)"
    if sc.observer.poles:
        notes["observer.poles"] = _note("1/s", _per_hour(sc.observer.poles, "1/s"))
    for section in ("controller", "reference"):
        obj = getattr(sc, section)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if f.name == "poles" and v:
                notes[f"{section}.poles"] = _note("1/s", _per_hour(v, "1/s"))
            elif f.name in ("duration", "period", "time") and is_real(v):
                notes[f"{section}.{f.name}"] = _note("s", _hours(v))
    notes.update(sensors.toml_notes(sc.kind.plant))
    units = _channel_units(sc)
    for i, term in enumerate(sc.disturbances):
        unit = units.get(term.channel, "")
        for f in dataclasses.fields(term):
            v, key = getattr(term, f.name), f"disturbances.{i}.{f.name}"
            if f.name in _TERM_TIME and is_real(v):
                notes[key] = _note("s", _hours(v))
            elif f.name == "frequency" and v:
                notes[key] = _note("Hz", f"period {_hours(1 / v)}" if 1 / v >= 3600 else "")
            elif f.name == "phase":
                notes[key] = "rad"
            elif f.name in _TERM_VALUE | {"slope"} and unit:
                u = f"{unit}/s" if f.name == "slope" else unit
                notes[key] = _note(u, _per_hour(v, u))
    return notes


def _has_defaults(cls: type) -> bool:
    return all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
               for f in dataclasses.fields(cls) if f.init)


def _channel_units(sc: Scenario) -> dict[str, str]:
    """Disturbance channel -> unit (of its first component; the components of a channel
    may differ, e.g. N and N m: then all are listed)."""
    channels = getattr(sc.kind.plant, "channels", ())
    out = {}
    for ch in channels if isinstance(channels, tuple) else ():
        units = tuple(dict.fromkeys(ch.signals.units))
        out[ch.name] = units[0] if len(units) == 1 else ", ".join(ch.signals.units)
    return out


def _annotate(text: str, notes: dict[str, str]) -> str:
    """Append ``# note`` to the TOML lines whose key path has one."""
    lines, section, counts = [], "", {}
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("[[") and stripped.endswith("]]"):
            name = stripped[2:-2].strip()
            counts[name] = counts.get(name, -1) + 1
            section = f"{name}.{counts[name]}"
        elif stripped.startswith("[") and stripped.endswith("]") and " = " not in line:
            section = stripped[1:-1].strip()
            if section in notes:
                line = f"{line}  # {notes[section]}"
        elif " = " in line and not line.startswith(" "):
            key = line.split(" = ", 1)[0].strip()
            path = f"{section}.{key}" if section else key
            if path in notes and notes[path]:
                line = f"{line}  # {notes[path]}"
        lines.append(line)
    return "\n".join(lines) + "\n"


def save_toml(scenario: Scenario, path: str | Path) -> None:
    from .results import atomic_write_bytes
    atomic_write_bytes(Path(path), dumps_toml(scenario).encode())


# ---- --set key=value -------------------------------------------------------------------
_BARE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-.]*$")
_DIGITS = re.compile(r"^[0-9]+$")


def parse_value(text: str) -> Any:
    """A ``--set`` value: one TOML value (numbers, lists, tables, strings, booleans), or a
    bare word (taken as a string)."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        if _BARE.match(text) and text.lower() not in ("nan", "inf"):
            return text
        raise ConfigError(f"--set: malformed value {show(text)}: expected a TOML value such "
                          "as 1.5, [-30, -35], true or \"name\"") from None
    if set(parsed) != {"v"}:   # "1\nhorizon = 5" is two assignments, not one value
        raise ConfigError(f"--set: malformed value {show(text)}: expected one TOML value")
    return parsed["v"]


def apply_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """Apply ``key.sub=value`` strings; list items are addressed by index (``disturbances.0``;
    the index one past the end adds an item)."""
    if isinstance(overrides, str):
        raise ConfigError(f"--set: expected a list of key=value strings, got {show(overrides)}")
    d = scenario.to_dict()
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigError(f"--set: expected key=value, got {show(item)}")
        key, text = item.split("=", 1)
        _assign(d, key.strip(), parse_value(text.strip()))
    return from_spec(d)


def with_values(scenario: Scenario, values: dict[str, Any]) -> Scenario:
    """The scenario with the fields named by dotted keys set to Python values, e.g.
    ``with_values(sc, {"mismatch.R": 0.05, "observer.poles": [-30.0]})``: what the package
    uses inside (sweeps, margins, the suite, baselines, sampling), so no value is written
    as text to be parsed back; ``apply_overrides`` is the same for ``--set`` strings.
    Checked like any scenario (``from_spec``); keys as in ``--set``."""
    from .validation import to_plain
    d = scenario.to_dict()
    for key, value in values.items():
        if not isinstance(key, str):
            raise ConfigError(f"with_values: keys are dotted field names, got {show(key)}")
        _assign(d, key.strip(), to_plain(value))
    return from_spec(d)


def _assign(d: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ConfigError(f"--set: malformed key {show(key)}")
    node: Any = d
    for i, p in enumerate(parts[:-1]):
        node = _child(node, p, ".".join(parts[: i + 1]), create=(i > 0 or p == "mismatch"))
    last = parts[-1]
    if isinstance(node, list):
        i = _index(node, last, key)
        if i == len(node):
            node.append(value)
        else:
            node[i] = value
    elif isinstance(node, dict):
        if node is d and last not in TOP_FIELDS:
            raise ConfigError(f"--set: unknown field {show(last)}; "
                              f"allowed: {', '.join(TOP_FIELDS)}")
        node[last] = value
    else:
        raise ConfigError(f"--set: {show(key)} does not name a field")


def _child(node: Any, p: str, path: str, create: bool) -> Any:
    if isinstance(node, list):
        i = _index(node, p, path)
        if i == len(node):
            node.append({})
        return node[i]
    if not isinstance(node, dict):
        raise ConfigError(f"--set: {show(path)} does not name a table")
    if p not in node:
        if not create:
            raise ConfigError(f"--set: unknown field {show(p)}; allowed: {', '.join(TOP_FIELDS)}")
        node[p] = {}
    return node[p]


def _index(node: list, p: str, path: str) -> int:
    """List index ``p`` of ``node``: an existing item, or ``len(node)`` to add one."""
    n = len(node)
    if _DIGITS.match(p) and int(p) <= n:
        return int(p)
    if n == 0:
        raise ConfigError(f"--set: {show(path)}: the list is empty; index must be 0 to add "
                          f"an item, got {show(p)}")
    items = f"0..{n - 1}" if n > 1 else "0"
    raise ConfigError(f"--set: {show(path)}: index must be {items} (or {n} to add an item), "
                      f"got {show(p)}")
