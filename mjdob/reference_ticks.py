"""References as compiled ticks: ``tick(rp, c, R)`` fills R ((r_max + 1) * n_out,), the
derivatives 0..r_max of each reference at time ``c[0]`` laid out as
``Reference.derivatives(t, r_max)`` flattened, from the reference's record ``rp``.

A reference class gets compiled runs by registering its tick and record maker here
(:func:`register_reference_tick`); others keep the generic loop, with the reason said.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .references import Constant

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


def tick_of(ref) -> tuple[Callable, Callable] | None:
    """(tick, record maker) of a reference, or None (it has no compiled tick)."""
    return REFERENCE_TICKS.get(type(ref))
