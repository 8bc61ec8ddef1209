"""The ``[tune]`` table of a tune spec and the design variables it may change.

A tune spec is a sweep spec (:mod:`mjdob.sweep`: ``base``, ``[set]``, ``[random]`` — the
uncertainty set — and ``[[requirement]]``) without ``[grid]`` and ``replicates``, plus::

    [tune]
    train = 32            # N training draws of [random], common random numbers
    validate = 200        # M validation draws, a separate seed stream
    beta = 0.05           # the certificate's confidence is 1 - beta
    objective = "cvar"    # "cvar": CVaR at level alpha of the spec ratio; "soft": the
                          # share of failures with each run's step softened (width)
    alpha = 0.8           # cvar: its level
    width = 0.1           # soft: the logistic's width in ln(spec ratio)
    cap = 10.0            # the spec ratio counted at most this (a failed run counts cap)
    popsize = 8           # candidates per generation (one batch of popsize x train runs)
    sigma = 0.25          # CMA-ES initial step, in the unit box of the variables
    seed = 1              # the optimizer's seed
    budget = 2048         # training runs of the search (--budget overrides)
    margin = ["C2"]       # optional: margins of the tuned and starting design
    [tune.vars]
    "observer.bandwidth" = { low = 0.005, high = 0.2, log = true }
    "controller.eps" = { low = 0.01, high = 0.1 }
    "observer.order" = { values = [1, 2, 3] }

Only belief-side settings may change (:func:`check_path`): fields of ``observer`` and
``controller`` (poles, gains, order, form, eps, K, ...), the reference's speed
(``reference.duration``, ``.omega``, ``.psi_duration``), and two derived pairs,
``observer.bandwidth`` / ``observer.spread`` and ``controller.bandwidth`` /
``controller.spread``: the section's poles become ``-bandwidth (1 + spread i)``, i = 0, 1,
... (the paper's HVAC ESO, -60, -70, -80 1/h, is bandwidth 60 1/h, spread 1/6). A true
parameter, a mismatch, a disturbance or any other truth-side field is refused by name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import ConfigError
from .validation import check_known

FIELDS = ("train", "validate", "beta", "objective", "alpha", "width", "cap", "popsize",
          "sigma", "seed", "budget", "margin", "vars")
#: the objectives: CVaR of the spec ratio, or the soft share of failures
OBJECTIVES = ("cvar", "soft")
#: the reference's speed: the only reference fields a design may change (its path and
#: end points are the task)
REFERENCE_SPEED = ("duration", "omega", "psi_duration")
#: derived variables: the poles of the section as -bandwidth (1 + spread i)
DERIVED = ("bandwidth", "spread")
ALLOWED_WORDS = ("observer.*, controller.*, observer.bandwidth / .spread, "
                 "controller.bandwidth / .spread, "
                 + ", ".join(f"reference.{f}" for f in REFERENCE_SPEED))
#: what a truth-side path is, in the refusal
TRUTH = {"params": "a true parameter of the plant",
         "mismatch": "a mismatch (the error of the engineer's model: the uncertainty set "
                     "the design must survive, stated in [random])",
         "disturbances": "a disturbance acting on the plant"}


def check_path(path: str) -> None:
    """Refuse a variable that is not a belief-side setting, naming it and why."""
    head, _, rest = path.partition(".")
    if head in ("observer", "controller") and rest:
        return
    if head == "reference" and rest in REFERENCE_SPEED:
        return
    if head in TRUTH:
        what = TRUTH[head]
    elif head == "reference":
        what = "the reference's path (the task, not its speed)"
    else:
        what = "not a belief-side setting"
    raise ConfigError(f"tune.vars.{path}: refused: {what}; only belief-side settings may "
                      f"be tuned: {ALLOWED_WORDS}")


@dataclass(frozen=True)
class Var:
    """One design variable: a box [low, high] (log: uniform in log) or a list of values."""

    path: str
    low: float = math.nan
    high: float = math.nan
    log: bool = False
    values: tuple = ()

    def decode(self, u: float):
        """The value at ``u`` in the unit interval."""
        u = min(1.0, max(0.0, float(u)))
        if self.values:
            return self.values[min(len(self.values) - 1, int(u * len(self.values)))]
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high)
                                                            - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def encode(self, value) -> float:
        """The unit coordinate of ``value`` (clipped into the box; a value not among
        ``values``: the middle)."""
        if self.values:
            i = self.values.index(value) if value in self.values else len(self.values) // 2
            return (i + 0.5) / len(self.values)
        v = min(self.high, max(self.low, float(value)))
        if self.log:
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)

    def to_dict(self) -> dict:
        if self.values:
            return {"values": list(self.values)}
        return {"low": self.low, "high": self.high, "log": self.log}


@dataclass(frozen=True)
class TuneSettings:
    vars: tuple[Var, ...]
    train: int = 32
    validate: int = 200
    beta: float = 0.05
    objective: str = "cvar"
    alpha: float = 0.8
    width: float = 0.1
    cap: float = 10.0
    popsize: int = 8
    sigma: float = 0.25
    seed: int = 1
    budget: int = 2048
    margin: tuple[str, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"train": self.train, "validate": self.validate, "beta": self.beta,
                "objective": self.objective, "alpha": self.alpha, "width": self.width,
                "cap": self.cap, "popsize": self.popsize,
                "sigma": self.sigma, "seed": self.seed, "budget": self.budget,
                "margin": list(self.margin), "vars": {v.path: v.to_dict() for v in self.vars}}


def _whole(where: str, v: Any, low: int, high: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and v > high):
        rng = f">= {low}" if high is None else f"in {low} .. {high}"
        raise ConfigError(f"{where}: expected a whole number {rng}, got {v!r}")
    return v


def _number(where: str, v: Any, low: float, high: float | None = None,
            open_low: bool = True) -> float:
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and \
        (v > low if open_low else v >= low) and (high is None or v < high)
    if not ok:
        rng = f"{'>' if open_low else '>='} {low:g}" + ("" if high is None else f" and < {high:g}")
        raise ConfigError(f"{where}: expected a number {rng}, got {v!r}")
    return float(v)


def parse_var(path: str, spec: Any) -> Var:
    where = f"tune.vars.{path}"
    check_path(path)
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{where}: expected {{ low = ..., high = ... }} (log = true for a "
                          f"log scale) or {{ values = [...] }}, got {spec!r}")
    if "values" in spec:
        check_known(where, spec, ("values",))
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"{where}.values: expected a non-empty list, got {vals!r}")
        return Var(path, values=tuple(vals))
    check_known(where, spec, ("low", "high", "log"))
    for k in ("low", "high"):
        if k not in spec:
            raise ConfigError(f"{where}: needs low and high (or values = [...])")
    low = _number(f"{where}.low", spec["low"], -math.inf)
    high = _number(f"{where}.high", spec["high"], -math.inf)
    if not low < high:
        raise ConfigError(f"{where}: low must be < high, got {low:g} and {high:g}")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log: expected true or false, got {log!r}")
    if log and not low > 0:
        raise ConfigError(f"{where}: a log scale needs low > 0, got {low:g}")
    return Var(path, low, high, log)


def parse(table: Any) -> TuneSettings:
    """The ``[tune]`` table; every problem a ConfigError naming the field."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"tune: expected a [tune] table, got {table!r}")
    check_known("tune", table, FIELDS)
    vs = table.get("vars")
    if not isinstance(vs, Mapping) or not vs:
        raise ConfigError("tune.vars: expected a table of at least one variable, e.g. "
                          "\"observer.bandwidth\" = { low = 0.01, high = 0.1, log = true }")
    out = tuple(parse_var(k, v) for k, v in vs.items())
    margin = table.get("margin", [])
    if not isinstance(margin, list) or not all(isinstance(m, str) and m for m in margin):
        raise ConfigError(f"tune.margin: expected a list of parameter names, got {margin!r}")
    t = table.get
    objective = t("objective", "cvar")
    if objective not in OBJECTIVES:
        raise ConfigError(f"tune.objective: expected one of {', '.join(OBJECTIVES)}, got "
                          f"{objective!r}")
    return TuneSettings(
        out, train=_whole("tune.train", t("train", 32), 1, 100_000),
        validate=_whole("tune.validate", t("validate", 200), 1, 100_000),
        beta=_number("tune.beta", t("beta", 0.05), 0.0, 1.0),
        objective=objective,
        alpha=_number("tune.alpha", t("alpha", 0.8), 0.0, 1.0, open_low=False),
        width=_number("tune.width", t("width", 0.1), 0.0),
        cap=_number("tune.cap", t("cap", 10.0), 1.0),
        popsize=_whole("tune.popsize", t("popsize", 8), 2),
        sigma=_number("tune.sigma", t("sigma", 0.25), 0.0, 1.0),
        seed=_whole("tune.seed", t("seed", 1), 1, 2 ** 31 - 1),
        budget=_whole("tune.budget", t("budget", 2048), 1), margin=tuple(margin))
