"""The one fixed-step integrator of the ODE side models (HVAC eq. (21), the AMB's eq. (24)
engine): classical fourth-order Runge-Kutta on arrays.

Used for the truth side only (the observers discretize their own equations). Imports
only numpy.
"""
from __future__ import annotations

from typing import Callable

import numpy as np


def rk4_step(f: Callable[..., np.ndarray], x: np.ndarray, h: float, *args) -> np.ndarray:
    r"""One classical Runge-Kutta step of ``x' = f(x, *args)`` with ``args`` held.

    .. math::
        k_1 = f(x), \; k_2 = f(x + \tfrac h2 k_1), \; k_3 = f(x + \tfrac h2 k_2), \;
        k_4 = f(x + h k_3), \quad x_+ = x + \tfrac h6 (k_1 + 2 k_2 + 2 k_3 + k_4)

    Parameters
    ----------
    f : callable ``f(x, *args) -> (..., n) array``
        Right-hand side; it must broadcast over any leading axes of ``x``.
    x : (..., n) array
        State at the start of the step, in the units of ``f``'s state.
    h : float
        Step, s.
    *args
        Held inputs (e.g. ``u``, ``w``), passed to every evaluation of ``f``.

    Returns
    -------
    (..., n) array
        State after ``h`` s (a new array; ``x`` is not changed); inf/nan where the step
        overflowed.
    """
    # A diverging plant overflows to inf/nan here instead of raising (the loop runs under
    # errstate "raise"): the loop's checks then report it as the kernels do.
    with np.errstate(over="ignore", invalid="ignore"):
        k1 = f(x, *args)
        k2 = f(x + 0.5 * h * k1, *args)
        k3 = f(x + 0.5 * h * k2, *args)
        k4 = f(x + h * k3, *args)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
