"""A user's observer written as two plain functions, so that it runs in the compiled loop.

The two functions work on their own arrays, in the subset of Python that numba compiles
(loops, arithmetic, ``math``, numpy array indexing)::

    start(params, state, y, w, xh)
        at t = 0, from the first measurement y (n,): fill ``state`` and the estimates
    step(params, state, T, u, y_prev, y, f0, fm, f1, w, xh)
        one controller period T (s) with the input u (m,) held, from y_prev to y (n,);
        f0, fm, f1 (n,) the nominal model's drift ``f(x, u)`` (w = 0) at y_prev, at the
        midpoint (y_prev + y) / 2 and at y, computed by the loop

``params`` (float64, the observer's numbers: gains, matrices, g2, ...), ``state`` (float64,
its own state), ``w`` (k rho,: the estimates w, w', ..., w^(k-1), channel by channel, as
``w_hat`` is recorded) and ``xh`` (its state estimate, possibly empty) are flat arrays the
functions read and write in place. The nominal drift is given, not computed by the
observer, so that the same two functions serve every plant whose kernel runs them (U-CAT,
:mod:`mjdob.kernels.ucat`): a kernel calls them through C function pointers
(:mod:`mjdob.kernels.user`), the generic loop calls them jitted (or as plain Python where
numba is absent or ``NUMBA_DISABLE_JIT=1``), so both loops run the same code on the same
numbers. An observer written as an arbitrary class still works, in the generic loop.

The observer gets what every observer gets: the measurement, the input and the nominal
model (its drift, evaluated by the loop, and what ``build`` put into ``params``).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import ConfigError
from ..signals import Estimate, NominalModel, Signals
from .base import Observer


def _compiled(fn):
    """``fn`` jitted (numba's dispatcher as it is), or ``fn`` itself without numba."""
    try:
        import numba
        from numba.core.registry import CPUDispatcher
    except ImportError:
        return fn
    return fn if isinstance(fn, CPUDispatcher) else numba.njit(fn)


def _plain(fn):
    """The Python function behind a jitted one (what a cfunc wrapper compiles)."""
    return getattr(fn, "py_func", fn)


class CompiledObserver(Observer):
    """An observer given as ``start`` / ``step`` functions (module docstring).

    Parameters
    ----------
    nominal : NominalModel
        Its ``dynamics(x, u, 0)`` is the drift the loop hands to ``step``.
    start, step : callables
        The two functions (plain Python, or already ``numba.njit``-ed).
    params : (p,) array
        The observer's numbers.
    state_size : int
        Length of its own state.
    order : int
        k: it estimates w, w', ..., w^(k-1) (``w`` has k rho entries).
    x_size : int
        Length of its state estimate ``xh`` (0: none); labelled ``state_signals``.
    on_period : callable T -> (p,) array, optional
        New ``params`` for the controller period T (s), asked once the period is known
        (e.g. matrices discretized at T); its length must stay p.
    signals, state_signals : Signals, optional
        Labels of the estimates (default: the nominal disturbance's, with ' per
        derivative) and of ``xh`` (default: the nominal state's when x_size = n).
    """

    def __init__(self, nominal: NominalModel, start: Callable, step: Callable, params,
                 state_size: int, order: int = 1, x_size: int = 0,
                 on_period: Callable | None = None, signals: Signals | None = None,
                 state_signals: Signals | None = None):
        self.nominal = nominal
        self.start, self.step = start, step
        self.params = np.ascontiguousarray(params, dtype=float).ravel()
        self.state_size, self.k, self.x_size = int(state_size), int(order), int(x_size)
        self.on_period = on_period
        self.n = len(nominal.state)
        self.rho = len(nominal.disturbance)
        self.m = len(nominal.inputs)
        self.signals = signals or _estimate_signals(nominal, self.k)
        if state_signals is None:
            state_signals = nominal.state if self.x_size == self.n else Signals(
                tuple(f"x_hat{i}" for i in range(self.x_size)), ("",) * self.x_size)
        self.state_signals = state_signals if self.x_size else Signals((), ())
        if len(self.signals) != self.k * self.rho:
            raise ConfigError(f"observer: {len(self.signals)} estimate labels for order "
                              f"{self.k} and {self.rho} channels ({self.k * self.rho})")
        self._T = None
        self._start, self._step = _compiled(start), _compiled(step)

    def params_for(self, T: float) -> np.ndarray:
        """``params`` for the controller period T (``on_period``'s, checked)."""
        if self.on_period is None:
            return self.params
        p = np.ascontiguousarray(self.on_period(T), dtype=float).ravel()
        if p.shape != self.params.shape:
            raise ConfigError(f"observer: on_period({T}) gave {p.size} params, the observer "
                              f"was built with {self.params.size}")
        return p

    def reset(self, y0, u0):
        y0 = np.ascontiguousarray(y0, dtype=float)
        if y0.shape != (self.n,):
            raise ConfigError(f"observer: needs the full state measured ({self.n} values), "
                              f"got {y0.size}")
        self.state = np.zeros(self.state_size)
        self.w = np.zeros(self.k * self.rho)
        self.xh = np.zeros(self.x_size)
        self.y_prev = y0.copy()
        self._start(self.params, self.state, y0, self.w, self.xh)

    def update(self, y, u, dt):
        if dt != self._T:
            self.params, self._T = self.params_for(dt), dt
        y = np.ascontiguousarray(y, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        zero = np.zeros(self.rho)
        f0 = np.ascontiguousarray(self.nominal.dynamics(self.y_prev, u, zero), dtype=float)
        fm = np.ascontiguousarray(self.nominal.dynamics(0.5 * (self.y_prev + y), u, zero),
                                  dtype=float)
        f1 = np.ascontiguousarray(self.nominal.dynamics(y, u, zero), dtype=float)
        self._step(self.params, self.state, float(dt), u, self.y_prev, y, f0, fm, f1,
                   self.w, self.xh)
        self.y_prev = y.copy()

    def estimate(self) -> Estimate:
        w = self.w.reshape(self.k, self.rho)
        return Estimate(w=w[0].copy(), derivatives=tuple(w[i].copy() for i in range(1, self.k)),
                        x=self.xh.copy() if self.x_size else None)


def _estimate_signals(nominal: NominalModel, k: int) -> Signals:
    d = nominal.disturbance
    labels, units = [], []
    for i in range(k):
        labels += [f"{lab}_hat{chr(39) * i}" for lab in d.labels]
        units += [u if i == 0 else f"{u}/s^{i}" if i > 1 else f"{u}/s" for u in d.units]
    return Signals(tuple(labels), tuple(units))
