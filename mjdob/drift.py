"""Parameter drift during a run, and what the loop does with the plant at every physics
step (drift, state-dependent disturbance terms). See docs/DRIFT.md.

A scenario's ``drift`` lists :class:`DriftTerm` tables (TOML ``[[drift]]``). Each acts on
one TRUE plant parameter ``p`` with a schedule ``s(t)`` (a relative change, no unit);
the terms on one parameter add up::

    p(t) = p_true * (1 + sum_i s_i(t)),      p_true = nominal * (1 + mismatch)

    tau = t - start;  s(t) = 0 for tau < 0, else
        step:  amount
        ramp:  amount * min(tau / duration, 1)
        sine:  amount * sin(2 pi tau / period)

So ``amount = 0.2`` is +20 % of the run's starting true value. The loop applies ``p(t_n)``
at the start of every physics step ``n`` (``t_n = n * dt_physics``) and holds it over the
step, as it holds the disturbance; the recorded ``theta`` at a kept tick ``t_k`` is
``p(t_k)``, the value over the tick's first physics step. Observers and controllers never
see it.

Only the parameters a plant lists in its parameter class's ``DRIFTING`` (name -> unit)
can drift: the plant's ``set_true_params(params)`` changes them mid-run (MuJoCo plants
write the model fields on a private copy of their model and call ``mj_setConst``).
"""
from __future__ import annotations

import copy
import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np

from .errors import ConfigError
from .signals import Signals
from .validation import check_choice, from_dict, show

SHAPES = ("step", "ramp", "sine")
#: at most this many drifting parameters (their extremes are checked in every combination)
MAX_PARAMS = 12


@dataclass(frozen=True)
class DriftTerm:
    """One schedule on one true parameter (see the module docstring for the formula).

    ``param``: a float field of the plant's parameters that the plant can change mid-run;
    ``shape``: step, ramp or sine; ``start`` (s); ``amount``: relative change (0.2 =
    +20 %); ``duration`` (s, ramp only); ``period`` (s, sine only)."""

    param: str
    shape: str = "step"
    start: float = 0.0
    amount: float = 0.0
    duration: float | None = None
    period: float | None = None

    def validate(self, where):
        check_choice(f"{where}.shape", self.shape, SHAPES)
        if self.start < 0:
            raise ConfigError(f"{where}.start: must be >= 0 s, got {self.start}")
        need = {"ramp": "duration", "sine": "period"}.get(self.shape)
        for name in ("duration", "period"):
            value = getattr(self, name)
            if name == need and (value is None or not value > 0):
                raise ConfigError(f"{where}.{name}: a {self.shape} needs {name} > 0 s, "
                                  f"got {show(value)}")
            if name != need and value is not None:
                raise ConfigError(f"{where}.{name}: only a {'ramp' if name == 'duration' else 'sine'} "
                                  f"takes {name}; shape is {self.shape!r}")
        lowest = -abs(self.amount) if self.shape == "sine" else self.amount
        if not lowest > -1.0:
            raise ConfigError(f"{where}.amount: the parameter would reach "
                              f"{1 + lowest:.6g} times its true value; it must stay > 0 "
                              f"(amount > -1{', |amount| < 1 for a sine' if self.shape == 'sine' else ''}), "
                              f"got {self.amount}")

    def relative(self, t: float) -> float:
        """``s(t)``: the relative change at time ``t`` (s); :func:`drift_relative`."""
        return drift_relative(SHAPES.index(self.shape), self.start, self.amount,
                              self.duration or 0.0, self.period or 1.0, t)

    def extremes(self) -> tuple[float, float]:
        """Lowest and highest ``s(t)`` over all t (a sine's full swing)."""
        if self.shape == "sine":
            return -abs(self.amount), abs(self.amount)
        return min(0.0, self.amount), max(0.0, self.amount)


def drift_terms(data: Any, kind, params, true_params, dt_physics: float) -> tuple:
    """The scenario's ``drift`` checked (the one validation path of :mod:`mjdob.scenario`):
    every term valid, its parameter one the plant can change mid-run and non-zero, and
    the plant's parameters valid at every combination of the schedules' extremes."""
    if isinstance(data, Mapping) or not isinstance(data, (list, tuple)):
        raise ConfigError(f"drift: expected a list of tables ([[drift]]), got {show(data)}")
    terms = tuple(from_dict(DriftTerm, t, f"drift[{i}]") for i, t in enumerate(data))
    if not terms:
        return ()
    floats = [f.name for f in dataclasses.fields(params)
              if isinstance(getattr(params, f.name), float)]
    drifting = getattr(type(params), "DRIFTING", None) or {}
    for i, term in enumerate(terms):
        where = f"drift[{i}]"
        check_choice(f"{where}.param", term.param, floats)
        if term.param not in drifting:
            can = ", ".join(sorted(drifting)) or "none"
            raise ConfigError(f"{where}.param: {term.param} of plant {kind.name!r} cannot "
                              f"change during a run; parameters that can: {can}")
        if getattr(true_params, term.param) == 0:
            raise ConfigError(f"{where}.param: {term.param} is 0 in the true plant, and a "
                              f"relative change leaves it 0; set params.{term.param} first")
        if term.shape == "sine" and term.period <= 2 * dt_physics:
            raise ConfigError(f"{where}.period: {term.period} s is at or below two physics "
                              f"steps (2 dt_physics = {2 * dt_physics:.6g} s); the schedule "
                              "would alias")
    _check_extremes(terms, kind, true_params)
    return terms


def _check_extremes(terms, kind, true_params) -> None:
    names = list(dict.fromkeys(t.param for t in terms))
    if len(names) > MAX_PARAMS:
        raise ConfigError(f"drift: at most {MAX_PARAMS} parameters may drift, got "
                          f"{len(names)} ({', '.join(names)})")
    ranges = {}
    for name in names:
        lows, highs = zip(*(t.extremes() for t in terms if t.param == name))
        lo, hi = 1.0 + sum(lows), 1.0 + sum(highs)
        if not lo > 0:
            raise ConfigError(f"drift: the terms on {name} together reach {lo:.6g} times its "
                              "true value; it must stay > 0")
        ranges[name] = (lo, hi)
    for corner in itertools.product(*(ranges[n] for n in names)):
        values = {n: getattr(true_params, n) * f for n, f in zip(names, corner)}
        try:
            from_dict(kind.params, dataclasses.replace(true_params, **values), "params")
        except ConfigError as err:
            # the drift made the parameters invalid: name the drift terms, not the field
            # that the plant's own check reports (e.g. clearance against a drifting s0)
            amounts = ", ".join(f"drift[{i}].amount" for i, t in enumerate(terms)
                                if t.param in names)
            at = ", ".join(f"{n} = {v:.6g} ({f:.6g} x its true value)"
                           for (n, v), f in zip(values.items(), corner))
            raise ConfigError(f"{amounts}: at the drift's extreme {at} the plant is "
                              f"invalid ({err}); drift less") from None


# ---- the schedule's tick, written once -------------------------------------------------
# Plain functions in the subset of Python that numba compiles: DriftTerm and Schedule call
# them as they are (the generic loop), the compiled kernels their jitted versions.
def drift_relative(shape, start, amount, duration, period, t):
    """``s(t)`` of one term (see the module docstring); ``shape``: SHAPES' index."""
    tau = t - start
    if tau < 0:
        return 0.0
    if shape == 0:
        return amount
    if shape == 1:
        return amount * min(tau / duration, 1.0)
    return amount * math.sin(2.0 * math.pi * tau / period)


class DriftArrays(NamedTuple):
    """A schedule as arrays (per member, stacked, in a kernel): per term its parameter's
    index in ``base``, shape (SHAPES' index), start, amount, duration, period; ``base``:
    each drifting parameter's value at the start. Padding terms have amount 0."""

    param: np.ndarray
    shape: np.ndarray
    start: np.ndarray
    amount: np.ndarray
    duration: np.ndarray
    period: np.ndarray
    base: np.ndarray


def drift_values(param, shape, start, amount, duration, period, base, t, rel, values):
    """Each drifting parameter at time ``t`` into ``values`` (``rel``: scratch of the
    same size): the terms on one parameter add up, then ``base (1 + sum)``."""
    for i in range(len(base)):
        rel[i] = 0.0
    for j in range(len(param)):
        rel[param[j]] += drift_relative(shape[j], start[j], amount[j], duration[j],
                                        period[j], t)
    for i in range(len(base)):
        values[i] = base[i] * (1.0 + rel[i])


class Schedule:
    """The drift of one run: the true parameters at a time, and which of them drift."""

    def __init__(self, terms, true_params):
        self.base = true_params
        self.names = tuple(dict.fromkeys(t.param for t in terms))
        self._terms = [(self.names.index(t.param), t) for t in terms]
        self.base_values = [float(getattr(true_params, n)) for n in self.names]
        self.arrays = DriftArrays(
            np.array([i for i, _ in self._terms], dtype=np.int64),
            np.array([SHAPES.index(t.shape) for _, t in self._terms], dtype=np.int64),
            *(np.array([float(getattr(t, f) or d) for _, t in self._terms])
              for f, d in (("start", 0.0), ("amount", 0.0), ("duration", 0.0),
                           ("period", 1.0))),
            np.array(self.base_values, dtype=float))
        # the same numbers as Python lists: the generic loop's arithmetic stays on Python
        # floats (numpy scalars would raise under its errstate where floats do not)
        self._lists = tuple(x.tolist() for x in self.arrays)
        units = getattr(type(true_params), "DRIFTING", {})
        self.signals = Signals(self.names, tuple(units.get(n, "") for n in self.names))

    def values(self, t: float) -> tuple[float, ...]:
        """Each drifting parameter at time ``t`` (its own unit); :func:`drift_values`."""
        n = len(self.names)
        rel, out = [0.0] * n, [0.0] * n
        drift_values(*self._lists, t, rel, out)
        return tuple(out)

    def params(self, values) -> Any:
        """The true parameters with the drifting ones at ``values`` (checked valid at
        every extreme by :func:`drift_terms`; a copy, as ``dataclasses.replace`` would
        make, without its per-call cost at every physics step)."""
        if not hasattr(self.base, "__dict__"):   # a user's slotted dataclass
            return dataclasses.replace(self.base, **dict(zip(self.names, values)))
        new = object.__new__(type(self.base))
        new.__dict__.update(self.base.__dict__)
        new.__dict__.update(zip(self.names, values))
        return new


class LiveTruth:
    """What the generic loop does with the plant before each physics step ``n``:

    1. drift: ``plant.set_true_params(p(t_n))`` when a drifting value changed;
    2. state-dependent disturbance terms: their value at the plant's current state is
       added to the step's disturbance row (so ``d`` is recorded as applied).

    Built by :func:`live_truth` only when a scenario has drift or such a term; the
    observer and controller never get it."""

    def __init__(self, schedule: Schedule | None, disturbances, dt: float):
        self.schedule, self.dist, self.dt = schedule, disturbances, dt
        #: the drifting parameters now (what is recorded as ``theta``), or None
        self.theta = tuple(schedule.base_values) if schedule is not None else None
        self._last = None

    def signals(self) -> dict[str, Signals]:
        """The extra recorded array: ``theta`` (the drifting true parameters)."""
        return {"theta": self.schedule.signals} if self.schedule is not None else {}

    def before_step(self, plant, n: int, row: np.ndarray) -> None:
        """Apply the drift of physics step ``n`` and add the state-dependent terms' values
        to ``row`` (this step's disturbance, the plant's channels concatenated), in place.
        Step 0 finds the plant reset to its built parameters."""
        t = n * self.dt
        s = self.schedule
        if s is not None:
            if n == 0:
                self._last = tuple(s.base_values)
            values = s.values(t)
            if values != self._last:
                plant.set_true_params(s.params(values))
                self._last = values
            self.theta = values
        if self.dist.state_dependent:
            self.dist.add_state(row, plant, t)

    def record(self, arrays: dict, i: int) -> None:
        if self.theta is not None:
            arrays["theta"][i] = self.theta


def live_truth(scenario, plant, disturbances) -> LiveTruth | None:
    """The scenario's :class:`LiveTruth`, or None when it has neither drift nor a
    state-dependent disturbance term (then the loop is exactly what it was)."""
    if not scenario.drift and not disturbances.state_dependent:
        return None
    schedule = None
    if scenario.drift:
        if not callable(getattr(plant, "set_true_params", None)):
            raise ConfigError(f"drift: the {type(plant).__name__} of plant "
                              f"{scenario.plant!r} cannot change its parameters during a "
                              "run (it has no set_true_params)")
        schedule = Schedule(scenario.drift, scenario.true_params())
    disturbances.check_plant(plant)
    return LiveTruth(schedule, disturbances, plant.dt)


def runs_in_loop(scenario) -> bool:
    """Whether a scenario needs the generic loop for its drift or state-dependent terms
    (the compiled kernels and the lockstep batch loop implement neither)."""
    return bool(scenario.drift) or any(getattr(t, "state_dependent", False)
                                       for t in scenario.disturbances)


# ---- helpers for MuJoCo plants ----------------------------------------------------------
def writable_model(plant):
    """The plant's own copy of its MjModel (made on the first call): models are shared
    read-only between plants (:func:`mjdob.paths.shared_model`), so a drifting plant must
    not write into the shared one."""
    if not getattr(plant, "_own_model", False):
        import mujoco
        plant.model = copy.copy(plant.model)   # mj_copyModel: every array copied
        plant._scratch = mujoco.MjData(plant.model)
        plant._own_model = True
    return plant.model


def refresh_constants(plant) -> None:
    """Recompute what MuJoCo caches from masses and geometry (``mj_setConst``: dof_M0,
    invweights, subtree masses, actuator_acc0, ...) on a scratch MjData (it poses the
    model at qpos0, which would clobber the run's own data), and ``stat.meaninertia``
    (the compiler's mean of dof_M0, which mj_setConst leaves as it was)."""
    import mujoco
    model = plant.model
    mujoco.mj_setConst(model, plant._scratch)
    if model.nv:
        model.stat.meaninertia = sum(model.dof_M0.tolist()) / model.nv
