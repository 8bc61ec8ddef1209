"""Which recorded rows a time window holds, and the seconds each row stands for: what
every time-weighted metric (:mod:`mjdob.metrics`) and KPI (:mod:`mjdob.kpis`) weighs by.
A module of its own so that neither of those imports the other for it."""
from __future__ import annotations

import numpy as np

from .results import Result


def window(res: Result, t_from: float | None, t_to: float | None) -> np.ndarray:
    """Rows with t_from <= t <= t_to (None: unbounded), 1e-12 s of slack at each end."""
    t = res.arrays["t"]
    lo = -np.inf if t_from is None else t_from
    hi = np.inf if t_to is None else t_to
    return (t >= lo - 1e-12) & (t <= hi + 1e-12)


def row_seconds(res: Result, window: np.ndarray) -> np.ndarray:
    """Seconds each row stands for (rectangle rule, input held): the time to the next
    kept row, one controller period for the last. Every row when all ticks are kept."""
    t = res.arrays["t"]
    T = float(res.spec["dt_control"])
    from .scenario import record_every
    if record_every(float(res.spec.get("record_period", 0.0)), T) == 1:
        return np.full(int(window.sum()), T)
    return np.diff(t, append=t[-1] + T)[window] if len(t) else np.zeros(0)
