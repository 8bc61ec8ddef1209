"""Scenario: a frozen, serialisable description of one closed-loop run.

A scenario names the plant kind and holds its nominal parameters, the plant's mismatch
(relative error of each true parameter: ``true = nominal * (1 + mismatch)``), the
disturbance terms, the measurement noise, the observer, controller and reference, the
horizon, the controller period, the physics step and the seed. All values are SI (s, m,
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

from .disturbances import term_from_dict, term_to_dict
from .errors import ConfigError
from .observers.spec import ObserverSpec  # lives beside the observers; re-exported here
from .registry import plant_kind
from .validation import (check_choice, check_finite, check_positive, from_dict,
                         tagged_from_dict, to_plain)

__all__ = ["ObserverSpec", "Scenario", "apply_overrides", "dumps_toml", "from_spec",
           "load_toml", "parse_value", "save_toml"]

TOP_FIELDS = ("name", "plant", "description", "tags", "params", "mismatch", "disturbances",
              "noise", "observer", "controller", "reference", "horizon", "dt_control",
              "dt_physics", "seed", "record_period")


@dataclass(frozen=True)
class Scenario:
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
        changes = {k: getattr(self.params, k) * (1.0 + v) for k, v in self.mismatch.items()}
        return dataclasses.replace(self.params, **changes)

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
    unknown = set(data) - set(TOP_FIELDS)
    if unknown:
        raise ConfigError(f"scenario: unknown field(s) {', '.join(sorted(unknown))}; "
                          f"allowed: {', '.join(TOP_FIELDS)}")
    for req in ("name", "plant", "params", "controller", "reference"):
        if req not in data:
            raise ConfigError(f"scenario: missing required field {req!r}")
    if not isinstance(data["plant"], str):
        raise ConfigError(f"plant: expected a plant name, got {data['plant']!r}")
    kind = plant_kind(data["plant"])
    params = from_dict(kind.params, data["params"], "params")
    mismatch = _mismatch(data.get("mismatch", {}), params)
    terms = data.get("disturbances", ())
    if not isinstance(terms, (list, tuple)):
        raise ConfigError("disturbances: expected a list of tables")
    dist = tuple(t if dataclasses.is_dataclass(t) else term_from_dict(t, f"disturbances[{i}]")
                 for i, t in enumerate(terms))
    noise = data.get("noise", ())
    noise = tuple(float(v) for v in check_finite("noise", noise).reshape(-1))
    if any(v < 0 for v in noise):
        raise ConfigError(f"noise: standard deviations must be >= 0, got {list(noise)}")
    horizon = check_positive("horizon", data.get("horizon", 1.0))
    dt_c = check_positive("dt_control", data.get("dt_control", 0.01))
    dt_p = check_positive("dt_physics", data.get("dt_physics", 0.001))
    ratio = dt_c / dt_p
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
        raise ConfigError(
            f"dt_control: must be a whole multiple of dt_physics ({dt_p} s); "
            f"got {dt_c} s = {ratio:.6g} physics steps")
    if dt_c > horizon:
        raise ConfigError(f"dt_control: must not exceed horizon ({horizon} s), got {dt_c} s")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed: expected a whole number >= 0, got {seed!r}")
    rec = check_finite("record_period", data.get("record_period", 0.0))
    if rec.size != 1 or rec.item() < 0:
        raise ConfigError(f"record_period: expected seconds >= 0 between kept rows "
                          f"(0: every tick), got {data.get('record_period')!r}")
    tags = data.get("tags", ())
    if isinstance(tags, str) or not all(isinstance(t, str) for t in tags):
        raise ConfigError(f"tags: expected a list of strings, got {tags!r}")
    return Scenario(
        name=_str("name", data["name"]), plant=data["plant"],
        description=_str("description", data.get("description", "")),
        tags=tuple(tags), params=params, mismatch=mismatch, disturbances=dist, noise=noise,
        observer=from_dict(ObserverSpec, data.get("observer", {}), "observer"),
        controller=_typed_section("controller", data["controller"], kind.controllers),
        reference=_typed_section("reference", data["reference"], kind.references),
        horizon=horizon, dt_control=dt_c, dt_physics=dt_p, seed=seed,
        record_period=float(rec.item()),
    )


def _str(field_name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{field_name}: expected a string, got {value!r}")
    return value


def _mismatch(data: Any, params: Any) -> Mapping[str, float]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"mismatch: expected a table of parameter = relative error, got {data!r}")
    allowed = [f.name for f in dataclasses.fields(params)
               if isinstance(getattr(params, f.name), float)]
    out = {}
    for k, v in data.items():
        check_choice("mismatch", k, allowed)
        rel = float(check_finite(f"mismatch.{k}", v))
        if rel <= -1.0:
            raise ConfigError(f"mismatch.{k}: relative error must be > -1, got {v!r}")
        out[k] = rel
    return MappingProxyType(out)


# ---- TOML ------------------------------------------------------------------------------
def load_toml(path: str | Path) -> Scenario:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"scenario file {path}: cannot read ({err.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"scenario file {path}: malformed TOML: {err}") from None
    return from_spec(data)


def dumps_toml(scenario: Scenario) -> str:
    return tomli_w.dumps(scenario.to_dict())


def save_toml(scenario: Scenario, path: str | Path) -> None:
    from .results import atomic_write_bytes
    atomic_write_bytes(Path(path), dumps_toml(scenario).encode())


# ---- --set key=value -------------------------------------------------------------------
_BARE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-.]*$")


def parse_value(text: str) -> Any:
    """A ``--set`` value: any TOML value (numbers, lists, strings, booleans), or a bare word."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE.match(text) and text.lower() not in ("nan", "inf"):
            return text
        raise ConfigError(f"--set: malformed value {text!r}: expected a TOML value such as "
                          "1.5, [-30, -35], true or \"name\"") from None


def apply_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """Apply ``key.sub=value`` strings; list items are addressed by index (``disturbances.0``)."""
    d = scenario.to_dict()
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set: expected key=value, got {item!r}")
        key, text = item.split("=", 1)
        _assign(d, key.strip(), parse_value(text.strip()))
    return from_spec(d)


def _assign(d: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ConfigError(f"--set: malformed key {key!r}")
    node: Any = d
    for i, p in enumerate(parts[:-1]):
        node = _child(node, p, ".".join(parts[: i + 1]), create=(i > 0 or p == "mismatch"))
    last = parts[-1]
    if isinstance(node, list):
        node[_index(node, last, key)] = value
    elif isinstance(node, dict):
        if node is d and last not in TOP_FIELDS:
            raise ConfigError(f"--set: unknown field {last!r}; allowed: {', '.join(TOP_FIELDS)}")
        node[last] = value
    else:
        raise ConfigError(f"--set: {key!r} does not name a field")


def _child(node: Any, p: str, path: str, create: bool) -> Any:
    if isinstance(node, list):
        return node[_index(node, p, path)]
    if not isinstance(node, dict):
        raise ConfigError(f"--set: {path!r} does not name a table")
    if p not in node:
        if not create:
            raise ConfigError(f"--set: unknown field {p!r}; allowed: {', '.join(TOP_FIELDS)}")
        node[p] = {}
    return node[p]


def _index(node: list, p: str, path: str) -> int:
    if not p.isdigit() or int(p) >= len(node):
        raise ConfigError(f"--set: {path!r}: index must be 0..{len(node) - 1}, got {p!r}")
    return int(p)
