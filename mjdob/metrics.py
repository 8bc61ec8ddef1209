"""Metrics: plain functions of a :class:`~mjdob.results.Result`.

``t_from`` / ``t_to`` restrict a metric to a time window (s); by default the whole run.
"""
from __future__ import annotations

import numpy as np

from .results import Result


def _window(res: Result, t_from: float | None, t_to: float | None) -> np.ndarray:
    t = res.arrays["t"]
    lo = -np.inf if t_from is None else t_from
    hi = np.inf if t_to is None else t_to
    return (t >= lo - 1e-12) & (t <= hi + 1e-12)


def _dt(res: Result) -> float:
    return float(res.spec["dt_control"])


def tracking_error(res: Result) -> np.ndarray:
    """Controlled outputs minus their reference, (T, q)."""
    return res.arrays["z"] - res.arrays["y_ref"]


def rms_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """RMS of each controlled output's tracking error, (q,)."""
    e = tracking_error(res)[_window(res, t_from, t_to)]
    return np.sqrt(np.mean(e**2, axis=0)) if len(e) else np.full(e.shape[1], np.nan)


def iae_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Integral of the absolute tracking error of each controlled output (rectangle rule)."""
    e = tracking_error(res)[_window(res, t_from, t_to)]
    return np.sum(np.abs(e), axis=0) * _dt(res)


def rms_estimation_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """RMS of ``w_hat - w`` per disturbance channel (NaN when no observer ran), (rho,)."""
    w = res.arrays["w"][_window(res, t_from, t_to)]
    w_hat = res.arrays["w_hat"][_window(res, t_from, t_to)]
    if w_hat.shape[1] == 0 or len(w) == 0:
        return np.full(w.shape[1], np.nan)
    return np.sqrt(np.mean((w_hat[:, : w.shape[1]] - w) ** 2, axis=0))


def control_energy(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Integral of u_i^2 dt for each input (input held over each period), (m,)."""
    u = res.arrays["u"][_window(res, t_from, t_to)]
    return np.sum(u**2, axis=0) * _dt(res)


def peak_input(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """max |u_i| for each input, (m,)."""
    u = res.arrays["u"][_window(res, t_from, t_to)]
    return np.max(np.abs(u), axis=0) if len(u) else np.full(u.shape[1], np.nan)


def time_saturated(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Seconds each input spent at an actuator limit, (m,)."""
    s = res.arrays["saturated"][_window(res, t_from, t_to)]
    return np.sum(s, axis=0) * _dt(res)


def n_events(res: Result, t_from=None, t_to=None) -> int:
    """Number of events (replannings) of an event-based controller; 0 for others."""
    return int(np.sum(res.arrays["event"][_window(res, t_from, t_to)] > 0))


ALL = {
    "rms_tracking_error": rms_tracking_error,
    "iae_tracking_error": iae_tracking_error,
    "rms_estimation_error": rms_estimation_error,
    "control_energy": control_energy,
    "peak_input": peak_input,
    "time_saturated": time_saturated,
    "n_events": n_events,
}


def compute_all(res: Result) -> dict:
    """Every metric over the whole run, as plain lists/numbers for summary.json."""
    out = {}
    for name, fn in ALL.items():
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged run may overflow
            value = fn(res)
        out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return out
