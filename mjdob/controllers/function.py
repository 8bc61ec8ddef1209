"""Controllers given as values: a Python function, or a python-control system.

``mjdob.run(scenario, controller=c)`` runs ``c`` in place of the scenario's own
controller (:func:`as_controller` wraps it). What ``c`` sees is what any controller sees:
time, the measurement, the observer's estimate and the reference, never the plant.

* a function ``f(t, y, estimate, reference) -> u``: ``t`` in s, ``y`` the (p,)
  measurement, ``estimate`` the observer's :class:`~mjdob.signals.Estimate` (``w``,
  ``derivatives``, ``x``), ``reference`` the scenario's reference object
  (``reference(t)`` the (q,) value, ``reference.derivatives(t, r)`` the (r+1, q) rows
  r, r', ..., r^(r)); returns the (m,) input (or a ControlOutput).
* a python-control ``StateSpace`` or ``NonlinearIOSystem`` whose inputs are ``y``
  (p of them), ``y`` then ``y_ref`` (p + q), or ``y``, ``y_ref`` then the flat estimate
  ``w_hat`` (p + q + len(w_hat)), and whose m outputs are the plant's inputs. A
  continuous-time system is discretized at the control period T with the input held
  (zero-order hold): ``StateSpace.sample(T, "zoh")``, exact; a nonlinear one by
  :data:`RK4_STEPS` classical Runge-Kutta steps per period. A discrete-time system must
  have ``dt`` = T (or ``dt=True``). Its state starts at zero; at tick k,
  ``u_k = h(t_k, xc_k, v_k)`` and then ``xc_{k+1} = f(t_k, xc_k, v_k)``.

No compiled kernel runs these (their ``unsupported`` names the controller's type): such
runs take the generic loop, with a one-line notice.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..errors import ConfigError
from ..signals import ControlOutput
from .base import Controller

#: classical RK4 steps per control period for a continuous-time nonlinear system
RK4_STEPS = 10


class FunctionController(Controller):
    """``u = f(t, y, estimate, reference)`` each tick (see the module)."""

    def __init__(self, f: Callable, reference, m: int):
        self.f, self.reference, self.m = f, reference, m

    def reset(self, t, y, est):
        pass

    def step(self, t, y, est):
        out = self.f(t, y, est, self.reference)
        if isinstance(out, ControlOutput):
            return out
        u = np.asarray(out, dtype=float).reshape(-1)
        if u.size != self.m:
            raise ConfigError(f"controller: the function returned {u.size} value(s); the "
                              f"plant has {self.m} input(s)")
        return ControlOutput(u)


class SystemController(Controller):
    """A discrete-time system ``xc+ = f(t, xc, v)``, ``u = h(t, xc, v)`` with
    ``v = (y, y_ref, w_hat)[:n_in]`` (see the module)."""

    def __init__(self, update: Callable, output: Callable, nstates: int, parts: int,
                 reference):
        self.update, self.output, self.nstates = update, output, nstates
        self.parts, self.reference = parts, reference
        self.xc = np.zeros(nstates)

    def reset(self, t, y, est):
        self.xc = np.zeros(self.nstates)

    def _inputs(self, t, y, est) -> np.ndarray:
        pieces = [np.asarray(y, float)]
        if self.parts >= 2:
            pieces.append(np.asarray(self.reference(t), float).reshape(-1))
        if self.parts >= 3:
            pieces.append(np.asarray(est.flat(), float))
        return np.concatenate(pieces)

    def step(self, t, y, est):
        v = self._inputs(t, y, est)
        u = np.asarray(self.output(t, self.xc, v), float).reshape(-1)
        if self.nstates:
            self.xc = np.asarray(self.update(t, self.xc, v), float).reshape(-1)
        return ControlOutput(u)


def _is_control_system(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "control"


def as_controller(obj: Any, reference, sizes: dict[str, int], T: float) -> Controller:
    """``obj`` (a function or a python-control system) as a Controller for a plant with
    ``sizes`` = {"y": p, "y_ref": q, "w_hat": k, "u": m} at control period ``T`` s."""
    if _is_control_system(obj):
        return _from_system(obj, reference, sizes, T)
    if isinstance(obj, Controller):
        return obj
    if not callable(obj):
        raise ConfigError(f"controller: expected a function f(t, y, estimate, reference) "
                          f"-> u, a python-control StateSpace or NonlinearIOSystem, or a "
                          f"mjdob Controller; got a {type(obj).__name__}")
    return FunctionController(obj, reference, sizes["u"])


def _from_system(sys, reference, sizes: dict[str, int], T: float) -> Controller:
    import control as ct
    p, q, k, m = sizes["y"], sizes["y_ref"], sizes["w_hat"], sizes["u"]
    allowed = {p: 1, p + q: 2, p + q + k: 3}
    if sys.ninputs not in allowed:
        raise ConfigError(f"controller: the system has {sys.ninputs} inputs; allowed: {p} "
                          f"(y), {p + q} (y, y_ref) or {p + q + k} (y, y_ref, w_hat)")
    if sys.noutputs != m:
        raise ConfigError(f"controller: the system has {sys.noutputs} outputs; the plant "
                          f"has {m} input(s)")
    parts = allowed[sys.ninputs]
    dt = sys.dt
    if dt not in (0, None, True) and not np.isclose(dt, T, rtol=1e-9, atol=0.0):
        raise ConfigError(f"controller: a discrete-time system with dt = {dt!r} s; the "
                          f"control period is {T!r} s (use dt=True, or a continuous-time "
                          "system, which is discretized at the control period)")
    continuous = dt in (0, None)
    if isinstance(sys, ct.StateSpace):
        if continuous:
            sys = sys.sample(T, method="zoh")
        A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
        return SystemController(lambda t, x, v: A @ x + B @ v,
                                lambda t, x, v: C @ x + D @ v, A.shape[0], parts, reference)
    params = getattr(sys, "params", {}) or {}
    f = (lambda t, x, v: sys.updfcn(t, x, v, params)) if sys.nstates else None
    h = ((lambda t, x, v: sys.outfcn(t, x, v, params)) if sys.outfcn is not None
         else (lambda t, x, v: x))
    if continuous and f is not None:
        f = _held_rk4(f, T)
    return SystemController(f, h, sys.nstates, parts, reference)


def _held_rk4(f: Callable, T: float) -> Callable:
    """x(t + T) of ``x' = f(t, x, v)`` with ``v`` held: :data:`RK4_STEPS` RK4 steps."""
    h = T / RK4_STEPS

    def step(t, x, v):
        x = np.asarray(x, float)
        for i in range(RK4_STEPS):
            s = t + i * h
            k1 = np.asarray(f(s, x, v), float)
            k2 = np.asarray(f(s + h / 2, x + h / 2 * k1, v), float)
            k3 = np.asarray(f(s + h / 2, x + h / 2 * k2, v), float)
            k4 = np.asarray(f(s + h, x + h * k3, v), float)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
    return step
