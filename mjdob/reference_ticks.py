"""References as compiled ticks: ``tick(rp, c, R)`` fills R ((r_max + 1) * n_out,), the
derivatives 0..r_max of each reference at time ``c[0]`` laid out as
``Reference.derivatives(t, r_max)`` flattened, from the reference's record ``rp``.

A reference class gets compiled runs by registering its tick and record maker here
(:func:`register_reference_tick`); others keep the generic loop, with the reason said.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .references import Constant, Quintic, derivative_coefficients, quintic_coefficients

#: reference class -> (tick, record(reference) -> float array)
REFERENCE_TICKS: dict[type, tuple[Callable, Callable]] = {}


def register_reference_tick(cls: type, tick: Callable, record: Callable) -> None:
    """Make references of exactly ``cls`` run in the composed loop."""
    REFERENCE_TICKS[cls] = (tick, record)


def constant_tick(rp, c, R):
    """:class:`~mjdob.references.Constant`: the values, then zero derivatives."""
    n_out = rp.shape[0]
    for i in range(R.shape[0]):
        R[i] = rp[i] if i < n_out else 0.0


def _constant_record(ref) -> np.ndarray:
    return np.asarray(ref.value, float).ravel()


register_reference_tick(Constant, constant_tick, _constant_record)

#: Quintic's record: duration, end, then p, p', ..., p^(5)'s coefficients (6 + 5 + ... + 1)
QUINTIC_SIZE = 2 + 21


def quintic_tick(rp, c, R):
    """:class:`~mjdob.references.Quintic` (one signal): p^(i)(t) by Horner on [0,
    duration), then held at ``end``; derivatives above the fifth are zero."""
    t, dur = c[0], rp[0]
    s = max(t, 0.0)
    lo = 2
    for i in range(R.shape[0]):
        n = 6 - i
        if t >= dur or n <= 0:
            R[i] = rp[1] if (i == 0 and t >= dur) else 0.0
        else:
            acc = 0.0
            for j in range(lo + n - 1, lo - 1, -1):
                acc = acc * s + rp[j]
            R[i] = acc
        lo += max(n, 0)


def _quintic_record(ref) -> np.ndarray:
    dc = derivative_coefficients(quintic_coefficients(ref.start, ref.end, ref.duration), 5)
    return np.array([float(ref.duration), float(ref.end)] + [v for row in dc for v in row])


register_reference_tick(Quintic, quintic_tick, _quintic_record)


def tick_of(ref) -> tuple[Callable, Callable] | None:
    """(tick, record maker) of a reference, or None (it has no compiled tick)."""
    return REFERENCE_TICKS.get(type(ref))
