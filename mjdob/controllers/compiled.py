"""A user's controller written as two plain functions, so that it runs in the compiled
(composed) loop, :mod:`mjdob.kernels.composed`.

The two functions work on their own arrays, in the subset of Python numba compiles::

    start(params, state, y, w)
        at the first tick, from the first measurement y (p,) and estimates w: fill state
    step(params, state, c, y, w, R, u)
        every tick: the input u (m,) from the time c[0] (s), the measurement y (p,), the
        estimates w (k rho,: w, w', ... channel by channel, as w_hat is recorded) and the
        reference's derivatives R ((order + 1) n_ref,: ``R[j n_ref + i]`` the j-th
        derivative of reference i, as Reference.derivatives lays them out)

``params`` (float64: gains, the nominal numbers the builder put there) and ``state`` are
the controller's own record. The generic loop calls the functions jitted (plain Python
without numba or with NUMBA_DISABLE_JIT=1), the composed loop through C function
addresses; both run the same code. Like every controller it sees measurements,
estimates, the reference and what its builder gave it from the nominal model: never the
plant.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..observers.compiled import _compiled
from .base import ControlOutput, Controller


class CompiledController(Controller):
    """A controller given as ``start`` / ``step`` functions (module docstring).

    Parameters
    ----------
    reference : Reference
        Its derivatives 0..``order`` are handed to ``step``.
    start, step : callables
    params : (q,) array
    state_size : int
    m : int
        Inputs.
    order : int
        Highest reference derivative ``step`` reads.
    """

    def __init__(self, reference, start: Callable, step: Callable, params, state_size: int,
                 m: int, order: int = 0):
        self.reference = reference
        self.start, self.step_fn = start, step
        self.params = np.ascontiguousarray(params, dtype=float).ravel()
        self.state_size, self.m, self.order = int(state_size), int(m), int(order)
        self._start, self._step = _compiled(start), _compiled(step)
        self.state = np.zeros(self.state_size)

    def reset(self, t, y, est):
        self.state = np.zeros(self.state_size)
        self._start(self.params, self.state, np.ascontiguousarray(y, dtype=float),
                    np.ascontiguousarray(est.flat(), dtype=float))

    def step(self, t, y, est):
        R = np.ascontiguousarray(self.reference.derivatives(t, self.order), float).ravel()
        u = np.zeros(self.m)
        self._step(self.params, self.state, np.array([float(t)]),
                   np.ascontiguousarray(y, dtype=float),
                   np.ascontiguousarray(est.flat(), dtype=float), R, u)
        return ControlOutput(u)
