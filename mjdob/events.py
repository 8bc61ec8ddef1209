"""Event-trigger analytics for the event-based controller, eqs. (19)-(20).

A run of the event-based controller records, per tick, the planned flat outputs y_r(t_k)
the event test compared with (``Result.plan``, the plan in force before any replan at
t_k) and the deviation norm ``||y - y_r||`` (``Result.deviation``), beside the reference
r(t), the measurements and the inputs. Every event can be checked from those alone
(:func:`rebuild_events`: ``deviation > eps`` and, with a dwell, ``t - t_e >= min_dwell``).

``recorded(result)`` -> per tick: t, deviation, planned flat outputs, events, as recorded;
``replay(result)`` -> the same recovered independently by replaying a fresh observer and
controller (built from the result's spec, as ``tests/test_boundary.py`` does) on the
recorded measurements and inputs (it refuses if the replay departs from the recorded
inputs or events; for results saved before the plan was recorded);
``inter_event_stats(t_events)`` -> count, minimum, median, quantiles and a histogram of
the inter-event times. The controller's ``min_dwell`` (``controller.min_dwell``, s) is the
optional guard against Zeno behaviour: no event within ``min_dwell`` of the last one.
"""
from __future__ import annotations

import numpy as np

from .errors import ConfigError


def replay(result) -> dict:
    """Deviation norm, planned flat outputs and events per tick of an event-based run.

    Needs every tick recorded (``record_period = 0``). Returns a dict of arrays: ``t``
    (K,), ``deviation`` (K,), ``planned`` (K, n_out), ``event`` (K,) bool, ``eps`` and
    ``min_dwell`` (floats).
    """
    from .scenario import from_spec
    from .sim import _observe, build
    sc = from_spec(result.spec)
    if sc.record_every != 1:
        raise ConfigError("events: the replay needs every tick recorded (record_period = 0)")
    parts = build(sc)
    obs, ctrl = parts.observer, parts.controller
    if not hasattr(ctrl, "eps") or not hasattr(ctrl, "planned"):
        raise ConfigError(f"events: {type(ctrl).__name__} is not event-based control (19)-(20)")
    rho = len(parts.nominal.disturbance)
    lo, hi = parts.plant.input_low, parts.plant.input_high
    T = sc.dt_control
    # the controller's own output: the command where an actuator spec records it apart
    y_rec, u_rec = np.asarray(result.y, float), np.asarray(result.arrays.get("u_cmd", result.u),
                                                            float)
    K = len(result.t)
    dev = np.zeros(K)
    planned = np.zeros((K, len(ctrl.orders)))
    event = np.zeros(K, bool)
    u = np.zeros(u_rec.shape[1])
    for k in range(K):
        t = float(result.t[k])
        y = y_rec[k]
        est = _observe(obs, k, y, u, T, rho)
        if k == 0:
            ctrl.reset(t, y, est)
        planned[k] = [p[0] for p in ctrl.planned(t, 0)]  # the plan the event test compares
        out = ctrl.step(t, y, est)
        u = np.minimum(np.maximum(np.asarray(out.u, float), lo), hi)
        if not np.allclose(u, u_rec[k], rtol=1e-9, atol=1e-12):
            raise ConfigError(f"events: the replay departs from the recorded input at "
                              f"t = {t:g} s; the result does not come from this spec")
        dev[k], event[k] = float(ctrl.deviation), bool(out.event)
    rec_events = np.asarray(result.event) > 0
    if not np.array_equal(rec_events, event):
        raise ConfigError("events: the replayed events differ from the recorded ones")
    return {"t": np.asarray(result.t, float), "deviation": dev, "planned": planned,
            "event": event, "eps": float(ctrl.eps), "min_dwell": float(ctrl.min_dwell)}


def recorded(result) -> dict:
    """Deviation norm, planned flat outputs and events per row as the run recorded them
    (``Result.deviation``, ``Result.plan``, ``Result.event``), with ``eps`` and
    ``min_dwell`` from the result's spec; the keys of :func:`replay`."""
    dev = np.asarray(result.arrays.get("deviation", np.zeros((len(result.t), 0))), float)
    if dev.shape[1] == 0:
        raise ConfigError("events: the result records no deviation (not event-based "
                          "control (19)-(20), or saved before it was recorded: replay it)")
    ctrl = result.spec.get("controller", {})
    return {"t": np.asarray(result.t, float), "deviation": dev[:, 0],
            "planned": np.asarray(result.arrays["plan"], float),
            "event": np.asarray(result.event) > 0, "eps": float(ctrl["eps"]),
            "min_dwell": float(ctrl.get("min_dwell", 0.0))}


def rebuild_events(t, deviation, eps: float, min_dwell: float = 0.0,
                   t0: float | None = None) -> np.ndarray:
    """The ticks the rule of eqs. (19)-(20) fires at, from the deviation alone: an event
    where ``deviation > eps`` and, with ``min_dwell > 0``, at least ``min_dwell`` s after
    the last event (the first plan, at ``t0`` = ``t[0]``, counts as one). Every tick must
    be given (a thinned record hides the deviations between its rows)."""
    t, dev = np.asarray(t, float), np.asarray(deviation, float)
    fire = dev > eps
    if min_dwell <= 0:
        return fire
    out = np.zeros(len(t), bool)
    t_e = t[0] if t0 is None else t0
    for k in np.flatnonzero(fire):
        if t[k] - t_e >= min_dwell - 1e-9:   # the controller's own tolerance
            out[k], t_e = True, t[k]
    return out


def inter_event_stats(t_events, bins: int = 10) -> dict:
    """Inter-event times of the event times ``t_events`` (s): count, min, median, mean,
    5 / 95 % quantiles and a histogram (``bins`` equal bins from 0 to the maximum)."""
    t = np.sort(np.asarray(t_events, float))
    d = np.diff(t)
    if d.size == 0:
        return {"n_events": int(t.size), "n_intervals": 0}
    counts, edges = np.histogram(d, bins=bins, range=(0.0, float(d.max())))
    return {"n_events": int(t.size), "n_intervals": int(d.size), "min": float(d.min()),
            "median": float(np.median(d)), "mean": float(d.mean()),
            "q05": float(np.quantile(d, 0.05)), "q95": float(np.quantile(d, 0.95)),
            "hist_counts": counts.tolist(), "hist_edges": edges.tolist()}


def analyze(result) -> dict:
    """:func:`recorded` (or :func:`replay` for a result that records no deviation) plus
    the inter-event statistics and the largest deviation."""
    has = np.shape(result.arrays.get("deviation", ()))[1:] not in ((), (0,))
    r = recorded(result) if has else replay(result)
    stats = inter_event_stats(r["t"][r["event"]])
    stats["max_deviation"] = float(r["deviation"].max())
    return {**r, "stats": stats}


def pareto(scenario, eps_values, K_values) -> list[dict]:
    """Events versus tracking error over a grid of ``controller.eps`` and ``controller.K``
    (one K for every output): one row per pair with ``n_events`` (whole run), ``tracking``
    (RMS of the position tracking error over the second half, m) and ``pareto`` (no other row has fewer or
    equal events *and* a smaller or equal error, one of them strictly). The grid runs as
    one batch."""
    from .batch import run_batch
    from .scenario import with_values
    pairs = [(float(e), float(k)) for e in eps_values for k in K_values]
    n_out = len(np.atleast_1d(scenario.controller.K))
    scs = [with_values(scenario, {"controller.eps": e, "controller.K": [k] * n_out})
           for e, k in pairs]
    rows = []
    for (e, k), res in zip(pairs, run_batch(scs)):
        if not res.ok:
            rows.append({"eps": e, "K": k, "n_events": None, "tracking": None})
            continue
        half = res.t >= 0.5 * res.t[-1]   # after the approach, which K alone sets
        err = np.asarray(res.z, float)[half, :2] - np.asarray(res.y_ref, float)[half, :2]
        rows.append({"eps": e, "K": k, "n_events": int(np.sum(np.asarray(res.event))),
                     "tracking": float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))})
    ok = [r for r in rows if r["n_events"] is not None]
    for r in rows:
        r["pareto"] = r["n_events"] is not None and not any(
            o["n_events"] <= r["n_events"] and o["tracking"] <= r["tracking"]
            and (o["n_events"] < r["n_events"] or o["tracking"] < r["tracking"]) for o in ok)
    return rows
