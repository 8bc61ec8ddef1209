"""The critical sample period h* of a loop: measured on the nonlinear plant by bisection on
``dt_control``, and predicted from the eigenvalues of the discrete-time linearization of the
nominal closed loop around its operating point (``mjdob period NAME``, docs/SAMPLING.md).

Measured: ``dt_control = k * dt_physics`` for whole k (the plant's step stays fixed, so only
the controller's period changes). The loop is run on a coarse geometric grid of k until the
first period that misses the plant's specification (its PlantKind ``sampling`` hook), then bisected between
the last grid period that met it and that one. h* is the largest period found to meet the
specification with every grid period below it meeting it too: the specification is not
monotone in h (a limit cycle may happen to stay small at a longer period), so a pass far
beyond a failure is not counted.

Predicted: the closed-loop map ``S_k -> S_{k+1}`` over one period (measure, observer update,
controller, actuator limits, ``dt_control / dt_physics`` RK4 steps of the *nominal* model
with the disturbance held at its operating value), with ``S`` the plant state, the
observer's run state and the held input. Its fixed point is found by running the map from
the scenario's start, then refined by Newton (scipy ``fsolve``) at each period; the
Jacobian there is taken by central differences. Predicted h* is where its spectral radius
first reaches 1 (grid, then bisection). It predicts loss of *stability*; the measured h*
is loss of the *specification*, so measured <= predicted is the expected order.
Event-based control (19)-(20) carries a plan between events and has no static operating
point: its prediction is the spectral radius of the observer's own error map
(:func:`observer_radius`), an upper bound set by the estimate alone.

The linearizations are also state-space systems for python-control:
:mod:`mjdob.statespace` (``mjdob period NAME --statespace FILE``); ``--plot FILE`` draws
both h* (:func:`mjdob.viz.plots_sampling.h_star_figure`).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class SamplingSpec:
    """A plant's specification for h*: ``value(result) < bound``; text says what it is."""

    value: Callable
    bound: float
    text: str
    unit: str


def spec_of(plant: str) -> SamplingSpec:
    """The plant kind's specification for h* (its PlantKind ``sampling`` hook)."""
    from .registry import PLANTS
    kind = PLANTS.get(plant)
    if kind is None or kind.sampling is None:
        known = sorted(k for k, v in PLANTS.items() if v.sampling is not None)
        raise ConfigError(f"period: no sampling specification for plant {plant!r}; "
                          f"known: {', '.join(known)}")
    return kind.sampling


def with_period(scenario, k: int):
    """The scenario at ``dt_control = k * dt_physics``, one row per tick."""
    from .scenario import with_values
    h = k * scenario.dt_physics
    return with_values(scenario, {"dt_control": h, "record_period": h})


def measure(scenario, k: int) -> tuple[bool, float, str]:
    """(meets the spec, spec value (inf if failed), status) at ``dt_control = k dt_physics``."""
    from .sim import run
    spec = spec_of(scenario.plant)
    try:
        res = run(with_period(scenario, k))
    except ConfigError as err:  # e.g. the discrete design cannot be placed at this period
        return False, math.inf, f"not designable: {str(err)[:60]}"
    if not res.ok:
        return False, math.inf, res.status
    v = spec.value(res)
    return bool(v < spec.bound), v, res.status


def _grid(k_min: int, k_max: int) -> list[int]:
    ks, k = [], k_min
    while k < k_max:
        ks.append(k)
        k = max(k + 1, int(round(k * 1.5)))
    return ks + [k_max]


def _first_failure(ok: Callable[[int], bool], k_min: int,
                   k_max: int) -> tuple[int | None, int | None]:
    """(largest k meeting ``ok`` with all smaller grid points meeting it, first failing k),
    bisected on whole k; (None, k_min) when k_min fails, (k_max, None) when nothing fails."""
    last = None
    for k in _grid(k_min, k_max):
        if not ok(k):
            if last is None:
                return None, k
            lo, hi = last, k
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            return lo, hi
        last = k
    return last, None


def measured_h_star(scenario, k_max: int, log=None, k_min: int = 1) -> dict:
    """Measured h* (s) of ``scenario``: see the module docstring."""
    seen, designable = {}, {}

    def ok(k):
        if k not in seen:
            seen[k] = measure(scenario, k)
            if seen[k][2].startswith("not designable"):
                designable[k] = False
            if log:
                log(f"  h = {k * scenario.dt_physics:g} s: {seen[k][1]:.4g} ({seen[k][2]})")
        return seen[k][0]
    lo, hi = _first_failure(ok, k_min, k_max)
    dtp = scenario.dt_physics
    return {"h_star": None if lo is None else lo * dtp,
            "first_fail": None if hi is None else hi * dtp,
            "not_designable": hi is not None and hi in designable,
            "values": {k * dtp: v for k, (_, v, _) in sorted(seen.items())}}


# ---- the discrete-time linearization of the nominal closed loop ----------------------
_RUN_STATE = {"ESO": ("x_hat", "y_prev"), "BDO": ("z", "w_hat", "x_prev")}


class ClosedLoopMap:
    """One controller period of the nominal closed loop at ``dt_control = k dt_physics``
    (module docstring); ``S`` packs the plant state, the observer's run state and u."""

    def __init__(self, scenario, k: int):
        from .integrate import rk4_step
        from .sim import build
        sc = with_period(scenario, k)
        parts = build(sc)
        self.sc, self.nominal, self.obs, self.ctrl = sc, parts.nominal, parts.observer, \
            parts.controller
        self.rk4 = rk4_step
        self.T, self.sub, self.dtp = sc.dt_control, sc.substeps, sc.dt_physics
        self.lo, self.hi = parts.plant.input_low, parts.plant.input_high
        labels = list(parts.nominal.state.labels)
        self.meas = [labels.index(lab) for lab in parts.plant.output_signals.labels]
        self.n, self.m = len(labels), len(self.lo)
        name = type(self.obs).__name__ if self.obs is not None else None
        if self.obs is not None and name not in _RUN_STATE:
            raise ConfigError(f"period: no linearization for observer {name}")
        self.names = _RUN_STATE.get(name, ())
        self.x0 = np.asarray(parts.plant.state(), float)

    def _obs_state(self):
        return [np.asarray(getattr(self.obs, a), float) for a in self.names]

    def pack(self, x, u):
        parts = [np.asarray(x, float).ravel()] + [v.ravel() for v in self._obs_state()]
        return np.concatenate(parts + [np.asarray(u, float).ravel()])

    def unpack(self, S):
        x = S[:self.n]
        i = self.n
        for a, v in zip(self.names, self._obs_state()):
            setattr(self.obs, a, S[i:i + v.size].reshape(v.shape).copy())
            i += v.size
        return x, S[i:i + self.m]

    def _tick(self, x, u, t, w):
        y = x[self.meas]
        self.obs.update(y, u, self.T)
        est = self.obs.estimate()
        u = np.clip(np.asarray(self.ctrl.step(t, y, est).u, float), self.lo, self.hi)
        f = lambda x_, u_, w_: self.nominal.dynamics(x_, u_, w_)  # noqa: E731
        for _ in range(self.sub):
            x = self.rk4(f, x, self.dtp, u, w)
        return x, u

    def start(self, w, t_end):
        """Run the map from the scenario's start to ``t_end`` with w held: S there."""
        x = self.x0.copy()
        y = x[self.meas]
        u = np.zeros(self.m)
        self.obs.reset(y, u)
        est = self.obs.estimate()
        self.ctrl.reset(0.0, y, est)
        u = np.clip(np.asarray(self.ctrl.step(0.0, y, est).u, float), self.lo, self.hi)
        x = self._advance(x, u, w)
        for j in range(1, int(t_end / self.T)):
            x, u = self._tick(x, u, j * self.T, w)
        self.t_op = t_end
        return self.pack(x, u)

    def _advance(self, x, u, w):
        f = lambda x_, u_, w_: self.nominal.dynamics(x_, u_, w_)  # noqa: E731
        for _ in range(self.sub):
            x = self.rk4(f, x, self.dtp, u, w)
        return x

    def __call__(self, S, w):
        saved = [copy.copy(v) for v in self._obs_state()]
        x, u = self.unpack(np.asarray(S, float))
        x, u = self._tick(np.asarray(x, float).copy(), u, self.t_op, w)
        out = self.pack(x, u)
        for a, v in zip(self.names, saved):
            setattr(self.obs, a, v)
        return out


def central_jacobian(fn: Callable, S: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    """Jacobian of ``fn`` at ``S`` by central differences, steps ``rel * max(1, |S_i|)``."""
    S = np.asarray(S, float)
    cols = []
    for i in range(S.size):
        h = rel * max(1.0, abs(S[i]))
        e = np.zeros(S.size)
        e[i] = h
        with np.errstate(all="ignore"):
            cols.append((np.asarray(fn(S + e), float) - np.asarray(fn(S - e), float)) / (2 * h))
    return np.stack(cols, axis=-1)


def closed_loop_jacobian(scenario, k: int, S0, w, t_op):
    """The closed-loop map at ``dt_control = k dt_physics``, its fixed point near ``S0``
    (Newton) and the Jacobians there: ``(F, S, J = dF/dS, Jw = dF/dw)``; None when the
    design cannot be made at this period. Raises :class:`NoFixedPoint`."""
    import scipy.optimize
    F = ClosedLoopMap(scenario, k)
    try:
        F.start(w, 2 * F.T)  # reset the observer and controller, discretize at this period
    except ConfigError:
        return None  # not designable at this period (e.g. ill-conditioned placement)
    F.t_op = t_op
    w = np.asarray(w, float)
    with np.errstate(all="ignore"):
        S, info, ier, _ = scipy.optimize.fsolve(lambda s: F(s, w) - s, S0, full_output=True,
                                                xtol=1e-12)
    scale = 1e-6 * (1.0 + np.abs(S))
    if ier != 1 and not np.all(np.abs(F(S, w) - S) < scale):
        raise NoFixedPoint(f"no fixed point of the closed-loop map at T = {F.T:g} s")
    J = central_jacobian(lambda s: F(s, w), S)
    Jw = central_jacobian(lambda v: F(S, v), w) if w.size else np.zeros((S.size, 0))
    return F, S, J, Jw


def spectral_radius(scenario, k: int, S0, w, t_op) -> float:
    """Spectral radius of the Jacobian of the closed-loop map at its fixed point near S0
    (nan: not designable at this period, inf: the map overflows there)."""
    out = closed_loop_jacobian(scenario, k, S0, w, t_op)
    if out is None:
        return math.nan
    J = out[2]
    if not np.all(np.isfinite(J)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def observer_radius(scenario, k: int) -> float:
    """Spectral radius of the observer's own update map over one period at
    ``dt_control = k dt_physics``, with the measurement and the input held at the start
    (y(0), u = 0): the estimation error's discrete dynamics (e.g. the BDO's ``I + T (S -
    L g2)`` for the predictive form, ``Phi - Lc H`` for the current one), which do not
    depend on where y and u are held. nan: not designable at this period."""
    F = ClosedLoopMap(scenario, k)
    y, u = F.x0[F.meas], np.zeros(F.m)
    try:
        F.obs.reset(y, u)
        F.obs.update(y, u, F.T)     # the current form discretizes at its first update
    except ConfigError:
        return math.nan
    x = F.x0

    def step(s):
        F.unpack(np.concatenate([x, s, u]))
        F.obs.update(y, u, F.T)
        return F.pack(x, u)[F.n:-F.m or None]
    s0 = F.pack(x, u)[F.n:-F.m or None]
    J = central_jacobian(step, s0)
    if not np.all(np.isfinite(J)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(J))))


class NoFixedPoint(Exception):
    """The nominal closed loop has no operating point to linearize around (a moving
    reference, an event-based controller with its own plan)."""


def predicted_h_star(scenario, k_max: int, w, log=None, k_min: int = 1) -> dict:
    """Predicted h* (s): the first period at which the linearized loop's spectral radius
    reaches 1 (``w``: the nominal disturbance at the operating point). Event-based control
    (19)-(20) has no static operating point (the loop carries a plan between events): there
    the prediction is that of the observer's error map alone (:func:`observer_radius`,
    ``basis = "observer"``), which bounds h* from above."""
    w = np.asarray(w, float)
    F = ClosedLoopMap(scenario, k_min)
    event = type(F.ctrl).__name__ == "EventFlatness"
    if event and F.obs is None:
        raise NoFixedPoint("event-based control (19)-(20) without an observer: the loop "
                           "carries a plan between events, so it has no static operating "
                           "point")
    t_op = scenario.horizon
    S0 = None if event else F.start(w, t_op)
    seen = {}

    def radius(k):
        if event:
            return observer_radius(scenario, k)
        return spectral_radius(scenario, k, S0, w, t_op)

    def ok(k):
        if k not in seen:
            seen[k] = radius(k)
            if log:
                log(f"  h = {k * scenario.dt_physics:g} s: spectral radius {seen[k]:.6f}"
                    + (" (not designable)" if math.isnan(seen[k]) else ""))
        return seen[k] < 1.0   # nan (not designable) counts as a failure
    lo, hi = _first_failure(ok, k_min, k_max)
    dtp = scenario.dt_physics
    return {"h_star": None if lo is None else lo * dtp,
            "first_fail": None if hi is None else hi * dtp,
            "not_designable": hi is not None and math.isnan(seen[hi]),
            "basis": "observer" if event else "closed loop",
            "radius": {k * dtp: v for k, v in sorted(seen.items())}}


def operating_disturbance(scenario, k: int = 1) -> np.ndarray:
    """The nominal disturbance w at the end of the horizon (the operating point), from a
    run at ``dt_control = k dt_physics``."""
    from .sim import run
    res = run(with_period(scenario, k))
    return np.asarray(res.w[-1], float)


def check_options(scenario, forms, k_min: int, k_max: int) -> None:
    """The options of :func:`period_table` (``mjdob period``), before any work: whole
    ``1 <= k_min <= k_max`` with ``k_max dt_physics`` within the horizon, and forms that
    the scenario's observer takes."""
    from .scenario import with_values
    for name, k in (("--k-min", k_min), ("--k-max", k_max)):
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ConfigError(f"period {name}: expected a whole number of physics steps "
                              f">= 1, got {k!r}")
    if k_max < k_min:
        raise ConfigError(f"period --k-max: must be >= --k-min ({k_min}), got {k_max}")
    if k_max * scenario.dt_physics > scenario.horizon:
        raise ConfigError(f"period --k-max: {k_max} physics steps = "
                          f"{k_max * scenario.dt_physics:g} s, longer than the horizon "
                          f"({scenario.horizon:g} s); allowed: k_max <= "
                          f"{int(scenario.horizon / scenario.dt_physics)}")
    if isinstance(forms, str) or not forms:
        raise ConfigError(f"period --forms: expected FORM[:HOLD], comma-separated, got "
                          f"{forms!r}")
    for entry in forms:
        form, _, hold = str(entry).partition(":")
        try:
            with_values(scenario, {"observer.form": form, "observer.hold": hold})
        except ConfigError as err:
            raise ConfigError(f"period --forms: {entry!r}: {err}") from None


def period_table(scenario, forms=("predictive", "current:zoh", "current:foh"), k_max: int = 60,
                 log=None, k_min: int = 1) -> list[dict]:
    """One row per observer form: measured and predicted h* (s) with their brackets."""
    from .scenario import with_values
    check_options(scenario, forms, k_min, k_max)
    spec = spec_of(scenario.plant)
    w = operating_disturbance(scenario, k_min)
    rows = []
    for entry in forms:
        form, _, hold = entry.partition(":")
        sc = with_values(scenario, {"observer.form": form, "observer.hold": hold})
        if log:
            log(f"{form}: measured ({spec.text})")
        meas = measured_h_star(sc, k_max, log, k_min)
        if log:
            log(f"{form}: predicted (linearization)")
        try:
            pred = predicted_h_star(sc, k_max, w, log, k_min)
        except NoFixedPoint as err:
            pred = {"h_star": None, "first_fail": None, "na": str(err)}
        from .observers.eso import ESO
        default = ESO.FORMS.get(form, ("",))[0] if scenario.observer.type == "eso" else "foh"
        rows.append({"form": form, "hold": sc.observer.hold or default,
                     "measured": meas, "predicted": pred})
    return rows


def markdown(scenario, rows) -> str:
    spec = spec_of(scenario.plant)

    def fmt(d):
        if "na" in d:
            return "n/a"
        if d["h_star"] is None:
            return f"< {d['first_fail']:g} s"
        if d["first_fail"] is None:
            return f">= {d['h_star']:g} s"
        why = ": not designable" if d.get("not_designable") else ""
        return f"{d['h_star']:g} s (fails at {d['first_fail']:g}{why})"

    def pred(d):
        return fmt(d) + (" [observer error map]" if d.get("basis") == "observer" else "")
    lines = [f"{scenario.name or scenario.plant}: spec {spec.text}; dt_physics = "
             f"{scenario.dt_physics:g} s", "",
             "| form | hold | measured h* | predicted h* (spectral radius < 1) |",
             "|---|---|---|---|"]
    if any(r["predicted"].get("basis") == "observer" for r in rows):
        lines[0] += ("; event-based control has no static operating point: its prediction "
                     "is the observer's error map alone")
    for r in rows:
        lines.append(f"| {r['form']} | {r['hold']} | {fmt(r['measured'])} | "
                     f"{pred(r['predicted'])} |")
    return "\n".join(lines) + "\n"
