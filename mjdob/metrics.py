"""Metrics: plain functions of a :class:`~mjdob.results.Result`.

Each returns a :class:`~mjdob.results.LabelledArray` (one value per signal, with labels
and units: ``rms_tracking_error(r)["x2"]``, and a numpy array otherwise) or, for counts, a
:class:`~mjdob.results.Count`.

``t_from`` / ``t_to`` restrict a metric to a time window (s); by default the whole run.
:func:`compute_all` gives every metric over the whole run, each value labelled with its
signal and unit (:data:`UNITS`), as ``summary.json`` stores them.
"""
from __future__ import annotations

import numpy as np

import functools

from .results import Count, Labelled, LabelledArray, Result
from .rows import row_seconds as _weights
from .rows import window as _window


def tracking_error(res: Result) -> np.ndarray:
    """Controlled outputs minus their reference, (T, q)."""
    return res.arrays["z"] - res.arrays["y_ref"]


def rms_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """RMS of each controlled output's tracking error, (q,)."""
    e = tracking_error(res)[_window(res, t_from, t_to)]
    return np.sqrt(np.mean(e**2, axis=0)) if len(e) else np.full(e.shape[1], np.nan)


def iae_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Integral of the absolute tracking error of each controlled output (rectangle rule)."""
    win = _window(res, t_from, t_to)
    return _weights(res, win) @ np.abs(tracking_error(res)[win])


def rms_estimation_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """RMS of ``w_hat - w`` per disturbance channel (NaN when no observer ran), (rho,)."""
    w = res.arrays["w"][_window(res, t_from, t_to)]
    w_hat = res.arrays["w_hat"][_window(res, t_from, t_to)]
    if w_hat.shape[1] == 0 or len(w) == 0:
        return np.full(w.shape[1], np.nan)
    return np.sqrt(np.mean((w_hat[:, : w.shape[1]] - w) ** 2, axis=0))


def control_energy(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Integral of u_i^2 dt for each input (input held over each period), (m,)."""
    win = _window(res, t_from, t_to)
    return _weights(res, win) @ res.arrays["u"][win] ** 2


def peak_input(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """max ``|u_i|`` for each input, (m,)."""
    u = res.arrays["u"][_window(res, t_from, t_to)]
    return np.max(np.abs(u), axis=0) if len(u) else np.full(u.shape[1], np.nan)


def time_saturated(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Seconds each input spent at an actuator limit, (m,)."""
    win = _window(res, t_from, t_to)
    return _weights(res, win) @ res.arrays["saturated"][win]


def n_events(res: Result, t_from=None, t_to=None) -> int:
    """Number of events (replannings) of an event-based controller; 0 for others. (With
    ``record_period`` a row counts the events since the previous kept row.)"""
    return int(np.sum(res.arrays["event"][_window(res, t_from, t_to)]))


def max_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """max_k ``|e_i(t_k)|`` over the window for each controlled output, e = z - y_ref, (q,)
    (NaN per column for an empty window)."""
    e = tracking_error(res)[_window(res, t_from, t_to)]
    return np.max(np.abs(e), axis=0) if len(e) else np.full(e.shape[1], np.nan)


def settling_time(res: Result, t_from=None, t_to=None, band=None) -> np.ndarray:
    """Settling time of each controlled output, s: the time from which on ``|e_i| <= b_i``.

    With k* the last row of the window with ``|e_i(t_k*)| > b_i`` (the last time e leaves the
    band): t_s = t_(k*+1), the next row's time; t_s = t of the window's first row if no
    row is outside the band; and t_s = t_(last) + T (the end of the run, T = dt_control)
    if the last row is outside (never settled). ``band`` b (q,): default the plant's
    :func:`mjdob.kpis.settling_band` (documented there). NaN for an empty window."""
    win = _window(res, t_from, t_to)
    t = res.arrays["t"][win]
    e = np.abs(tracking_error(res)[win])
    if not len(t):
        return np.full(e.shape[1], np.nan)
    if band is None:
        from .kpis import settling_band
        band = settling_band(res)
    b = np.broadcast_to(np.asarray(band, dtype=float), (e.shape[1],))
    t_next = np.r_[t[1:], t[-1] + float(res.spec["dt_control"])]
    out = np.full(e.shape[1], t[0])
    for i in range(e.shape[1]):
        with np.errstate(invalid="ignore"):
            outside = np.flatnonzero(~(e[:, i] <= b[i]))   # NaN counts as outside
        if outside.size:
            out[i] = t_next[outside[-1]]
    return out


#: the steady-state window: the last third of the horizon
STEADY_SHARE = 1.0 / 3.0


def steady_window(res: Result, t_from=None, t_to=None) -> tuple[float, float | None]:
    """The window [t_from, t_to] cut to its steady part t >= (1 - 1/3) * horizon, s (the
    horizon of the spec, else the end of the last row), to within half a controller period
    T (so that the tick at 2 H / 3 is in whatever its rounding)."""
    t = res.arrays["t"]
    T = float(res.spec["dt_control"])
    horizon = res.spec.get("horizon")
    if horizon is None:
        horizon = t[-1] + T if len(t) else 0.0
    start = (1.0 - STEADY_SHARE) * float(horizon) - 0.5 * T
    return (start if t_from is None else max(start, t_from)), t_to


def steady_rms_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """RMS of each tracking error over the last third of the horizon, t >= 2 H / 3 (the
    steady state, once the initial transient is over), (q,); NaN if no row is there
    (a run that failed before)."""
    return rms_tracking_error(res, *steady_window(res, t_from, t_to))


def steady_max_tracking_error(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """max ``|e_i|`` over the last third of the horizon, t >= 2 H / 3, (q,): at most the band
    b_i exactly when the output has settled into the band by 2 H / 3 (NaN if no row)."""
    return max_tracking_error(res, *steady_window(res, t_from, t_to))


def inter_event_times(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """Delta_j = t_(j+1) - t_j between consecutive rows of the window whose ``event`` is
    nonzero, s (E - 1,). With ``record_period`` the events of one kept row count once:
    the times are then resolved to the record period."""
    win = _window(res, t_from, t_to)
    t = res.arrays["t"][win][res.arrays["event"][win] > 0]
    return np.diff(t)


def min_inter_event_time(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """min_j Delta_j of :func:`inter_event_times`, s, (1,); NaN with fewer than 2 events."""
    d = inter_event_times(res, t_from, t_to)
    return np.array([d.min() if d.size else np.nan])


def median_inter_event_time(res: Result, t_from=None, t_to=None) -> np.ndarray:
    """median_j Delta_j of :func:`inter_event_times`, s, (1,); NaN with fewer than 2
    events."""
    d = inter_event_times(res, t_from, t_to)
    return np.array([np.median(d) if d.size else np.nan])


ALL = {
    "rms_tracking_error": rms_tracking_error,
    "iae_tracking_error": iae_tracking_error,
    "rms_estimation_error": rms_estimation_error,
    "control_energy": control_energy,
    "peak_input": peak_input,
    "time_saturated": time_saturated,
    "n_events": n_events,
    "max_tracking_error": max_tracking_error,
    "settling_time": settling_time,
    "steady_rms_tracking_error": steady_rms_tracking_error,
    "steady_max_tracking_error": steady_max_tracking_error,
    "min_inter_event_time": min_inter_event_time,
    "median_inter_event_time": median_inter_event_time,
}


#: metric -> (the array whose signals it has one value for, the value's unit given the
#: signal's unit ``{}``)
UNITS = {
    "rms_tracking_error": ("z", "{}"),
    "iae_tracking_error": ("z", "{} s"),
    "rms_estimation_error": ("w", "{}"),
    "control_energy": ("u", "{}^2 s"),
    "peak_input": ("u", "{}"),
    "time_saturated": ("u", "s"),
    "n_events": ("event", "1"),
    "max_tracking_error": ("z", "{}"),
    "settling_time": ("z", "s"),
    "steady_rms_tracking_error": ("z", "{}"),
    "steady_max_tracking_error": ("z", "{}"),
    "min_inter_event_time": ("events", "s"),
    "median_inter_event_time": ("events", "s"),
}


def unit_of(metric: str, signal_unit: str) -> str:
    """The unit of ``metric`` for a signal in ``signal_unit`` (e.g. control energy of an
    input in N: ``N^2 s``; of one in kg/s: ``(kg/s)^2 s``)."""
    pattern = UNITS[metric][1]
    if "^" in pattern and any(c in signal_unit for c in "/ *^"):
        signal_unit = f"({signal_unit})"
    return pattern.format(signal_unit)


def labelled(res: Result, metric: str, value):
    """``value`` of ``metric`` with the labels and units of its signals."""
    array = UNITS[metric][0]
    if not isinstance(value, np.ndarray):
        return Count(int(value), "events", unit_of(metric, ""))
    if array == "events":  # one value over all events, not one per signal
        return Labelled(value.tolist(), ("events",), (unit_of(metric, ""),))
    sig = res.signals.get(array)
    n = len(value)
    if sig is not None and len(sig) == n:
        labels, units = sig.labels, sig.units
    else:   # a result without labels for that array (a synthetic one): numbered columns
        labels, units = tuple(f"{array}[{i}]" for i in range(n)), ("",) * n
    return Labelled(value.tolist(), labels, tuple(unit_of(metric, u) for u in units))


def labelled_array(res: Result, metric: str, value):
    """``value`` of ``metric`` as a LabelledArray (a Count for a count)."""
    if not isinstance(value, np.ndarray):
        return labelled(res, metric, value)
    lab = labelled(res, metric, value)
    return LabelledArray(np.asarray(value, float), lab.labels, lab.units)


def _returns_labelled(name: str, fn):
    @functools.wraps(fn)
    def metric(res: Result, *args, **kwargs):
        return labelled_array(res, name, fn(res, *args, **kwargs))
    return metric


# the public functions return labelled values (compute_all stores them as Labelled lists,
# the form summary.json and r.metrics have always had)
for _name, _fn in list(ALL.items()):
    ALL[_name] = globals()[_name] = _returns_labelled(_name, _fn)
del _name, _fn


def compute_all(res: Result) -> dict:
    """Every metric over the whole run, labelled by signal with its unit (a
    :class:`~mjdob.results.Labelled` list, or a :class:`~mjdob.results.Count`), then the
    plant kind's own KPIs (:func:`mjdob.kpis.compute`)."""
    from .kpis import compute
    out = {}
    for name, fn in ALL.items():
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged run may overflow
            value = fn(res)
        out[name] = labelled(res, name, value)
    out.update(compute(res))
    return out
