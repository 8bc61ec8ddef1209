"""The metrics of mjdob/metrics.py at their edges, on hand-built results whose answers are
known: times on a dyadic grid (T = 0.25 s, every time, bound and error exact in binary) so
that a row sits exactly on a window or band edge; windows inclusive at both ends; empty
windows (NaN per column, float); NaN errors; thinned records; runs with 0, 1 and 2 events;
the steady window's start 2 H / 3 - T / 2 from the spec's horizon or the last row; the
labels and units of every metric word for word. Expected values come from plain Python
loops written here (forward scans, row lists, ``statistics.median``), never from the
metric."""
import math
import statistics
import warnings

import numpy as np
import pytest

from mjdob import metrics
from mjdob.results import Count, Labelled, Result
from mjdob.signals import Signals

#: controller period, s (a power of two: every time below is exact)
T = 0.25


def result(e, *, t=None, event=None, u=None, spec=None, signals=None, saturated=None):
    """A result with tracking errors ``e`` (n, q): z = ref + e with a dyadic reference, so
    that z - ref is e exactly; rows at ``t`` (default k T)."""
    e = np.asarray(e, float)
    e = e[:, None] if e.ndim == 1 else e
    n, q = e.shape
    ref = 0.5 * np.arange(n * q, dtype=float).reshape(n, q)
    t = T * np.arange(n) if t is None else np.asarray(t, float)
    u = np.zeros((n, 1)) if u is None else np.asarray(u, float).reshape(n, -1)
    arrays = {"t": t, "z": ref + e, "y_ref": ref, "u": u,
              "saturated": (np.zeros(u.shape) if saturated is None
                            else np.asarray(saturated, float).reshape(n, -1)).astype(np.uint8),
              "w": np.zeros((n, 1)), "w_hat": np.zeros((n, 1)),
              "event": np.zeros(n) if event is None else np.asarray(event, float)}
    sp = {"plant": "toy", "dt_control": T, "record_period": 0.0}
    sp.update(spec or {})
    return Result(arrays=arrays, signals=signals or {}, spec=sp)


def rows(t, lo=None, hi=None):
    """Indices of the rows in [lo, hi], both ends included."""
    return [k for k, tk in enumerate(t) if (lo is None or tk >= lo) and (hi is None or tk <= hi)]


def assert_nan_floats(got, n):
    assert got.shape == (n,) and got.dtype == float and np.all(np.isnan(got))


# ---- max |e| -----------------------------------------------------------------------------
E_MAX = np.array([[3, 0], [-1, 0.5], [0.5, -4], [-2, 1], [0.25, 0.125], [1, -2.5],
                  [-0.75, -5], [0, 6]])


@pytest.mark.parametrize("lo, hi", [(None, None), (0.25, None), (None, 1.5), (0.75, 1.5),
                                    (0.75, 0.75)])
def test_max_tracking_error_per_column_over_an_inclusive_window(lo, hi):
    """max_k |e_i| per column over the rows with lo <= t <= hi (the edge rows 0.75 s and
    1.5 s hold a column's maximum)."""
    res = result(E_MAX)
    ks = rows(res.t, lo, hi)
    want = [max(abs(E_MAX[k, i]) for k in ks) for i in range(2)]
    got = metrics.max_tracking_error(res, lo, hi)
    assert got.shape == (2,)
    np.testing.assert_array_equal(got, want)


def test_max_tracking_error_of_an_empty_window_is_nan_per_column():
    res = result(E_MAX)
    assert_nan_floats(metrics.max_tracking_error(res, t_from=10.0), 2)
    assert_nan_floats(metrics.max_tracking_error(res, t_to=-1.0), 2)


# ---- settling time -----------------------------------------------------------------------
def settle_forward(t, e, b, T):
    """The earliest row time t_k from which on every |e_j| <= b (j >= k); the end of the run
    t_last + T if the last row is outside. NaN fails ``<=``, so it counts as outside."""
    for k in range(len(t)):
        if all(abs(x) <= b for x in e[k:]):
            return t[k]
    return t[-1] + T


#: three outputs, rows at 1 + k T: excursions at rows 1, 3, 5 and |e| = b exactly at row 7
#: (inside); always inside, |e| = b at rows 0, 1; outside only at the last row
E_SETTLE = np.array([[0, 0.5, 0], [1, -0.5, 0], [0, 0.25, 0], [-1, 0, 0], [0, 0, 0],
                     [0.75, 0, 0], [0, 0, 0], [-0.5, 0, 0], [0.25, 0, 0], [0, 0, 2]])


def test_settling_time_band_edges_and_last_excursion():
    t = 1.0 + T * np.arange(len(E_SETTLE))
    res = result(E_SETTLE, t=t)
    got = metrics.settling_time(res, band=0.5)
    assert got.dtype == float and got.shape == (3,)
    # by hand: the row after the last excursion (row 5), the first row, the end of the run
    assert list(got) == [t[6], t[0], t[-1] + T] == [2.5, 1.0, 3.5]
    assert list(got) == [settle_forward(t, E_SETTLE[:, i], 0.5, T) for i in range(3)]
    # just below the band's edge, row 7 (|e| = 0.5) and row 0 of column 1 are outside
    below = metrics.settling_time(res, band=0.4375)
    assert list(below) == [t[8], t[2], t[-1] + T]


@pytest.mark.parametrize("lo, hi", [(None, None), (1.5, None), (None, 2.5), (2.25, 2.5),
                                    (2.5, 3.0), (2.75, 3.25)])
def test_settling_time_over_a_window(lo, hi):
    """Only the window's rows count: an excursion before it gives the window's first row, one
    after it is not seen; the end of the run is the window's last row + T."""
    e = np.array([2, 0, 0, 2, 0, 0, 0, 2, 0, 0], float)
    t = 1.0 + T * np.arange(len(e))
    res = result(e, t=t)
    ks = rows(t, lo, hi)
    want = settle_forward(t[ks], e[ks], 0.5, T)
    assert metrics.settling_time(res, lo, hi, band=0.5)[0] == want


def test_settling_time_counts_nan_as_outside_without_warnings():
    t = T * np.arange(4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = metrics.settling_time(result([[np.nan, 0], [0, 0], [0, 0], [0, np.nan]], t=t),
                                    band=0.5)
    assert list(got) == [t[1], t[-1] + T]


def test_settling_time_of_an_empty_window_is_nan_per_column():
    res = result(E_SETTLE)
    assert_nan_floats(metrics.settling_time(res, t_from=100.0, band=0.5), 3)
    assert_nan_floats(metrics.settling_time(res, t_from=100.0), 3)


def test_settling_time_band_given_per_column_or_broadcast():
    e = np.array([[4, 4], [0.125, 0.75], [0.0625, 0.5], [0, 0]])
    t = T * np.arange(4)
    res = result(e, t=t)
    assert list(metrics.settling_time(res, band=0.25)) == [t[1], t[3]]
    assert list(metrics.settling_time(res, band=[0.25, 1.0])) == [t[1], t[1]]
    assert list(metrics.settling_time(res, band=(0.0625, 0.5))) == [t[2], t[2]]


def test_settling_time_default_band():
    """Without ``band``: a kind without a settling_bands hook gets 2 % of each
    output's largest |e| (here 0.08 and 0.02); HVAC's x2 has the fixed 0.5 K."""
    e = np.array([[4, 1], [0.125, 0.015625], [0.0625, 0.03125], [0, 0], [0.0625, 0]])
    t = T * np.arange(5)
    res = result(e, t=t)
    assert list(metrics.settling_time(res)) == [t[2], t[3]]
    # a given band wins over the default one
    assert list(metrics.settling_time(res, band=0.25)) == [t[1], t[1]]
    # HVAC x2: 0.5 K (2 % of 3 K would leave rows 2 and 3 outside: never settled)
    hv = result([3, 0.75, 0.5, 0.25], t=t[:4], spec={"plant": "hvac"},
                signals={"z": Signals(("x2",), ("degC",))})
    assert metrics.settling_time(hv)[0] == t[2]


# ---- the steady window -------------------------------------------------------------------
H = 6.0
START = 2 * H / 3 - T / 2           # 3.875 s: the tick at 2 H / 3 = 4 s is in, 3.75 s is out


def test_steady_window_from_the_spec_horizon_or_the_last_row():
    full = result(np.zeros(24), spec={"horizon": H})                    # rows 0 .. 5.75 s
    assert metrics.steady_window(full) == (pytest.approx(START, abs=1e-12), None)
    # a run that stopped at 2.75 s: the spec's horizon, not the last row, sets the window
    failed = result(np.zeros(12), spec={"horizon": H})
    assert metrics.steady_window(failed) == (pytest.approx(START, abs=1e-12), None)
    # no horizon in the spec: the end of the last row, t_last + T = 6 s
    bare = result(np.zeros(24))
    assert metrics.steady_window(bare) == (pytest.approx(START, abs=1e-12), None)
    bare_short = result(np.zeros(12))                                   # ends at 3 s
    assert metrics.steady_window(bare_short) == (pytest.approx(2 * 3.0 / 3 - T / 2,
                                                               abs=1e-12), None)
    # no rows and no horizon: horizon 0
    assert metrics.steady_window(result(np.zeros((0, 1)))) == (pytest.approx(-T / 2), None)
    assert metrics.steady_window(result(np.zeros((0, 1)), spec={"horizon": H}))[0] == \
        pytest.approx(START)


def test_steady_window_cut_by_a_given_window():
    res = result(np.zeros(24), spec={"horizon": H})
    assert metrics.steady_window(res, t_from=4.5) == (4.5, None)
    assert metrics.steady_window(res, t_from=1.0) == (pytest.approx(START, abs=1e-12), None)
    assert metrics.steady_window(res, t_to=5.0) == (pytest.approx(START, abs=1e-12), 5.0)
    assert metrics.steady_window(res, 4.5, 5.0) == (4.5, 5.0)
    assert metrics.steady_window(res, 1.0, 5.0)[1] == 5.0


def steady_errors():
    """Two outputs over 0 .. 5.75 s: a large transient before 2 H / 3, distinct errors on
    the edge rows 3.75 s (out), 4 s (in), 4.5 s and 5 s, and after 5 s."""
    e = np.zeros((24, 2))
    e[:15] = [[8.0, -16.0]]                       # the transient, up to 3.5 s
    e[15] = [4.0, 4.0]                            # 3.75 s: outside the steady window
    e[16] = [2.0, -0.5]                           # 4 s = 2 H / 3: the first steady row
    e[17] = [-0.25, 0.125]
    e[18] = [0.5, 1.0]                            # 4.5 s
    e[20] = [-1.0, 0.25]                          # 5 s
    e[22] = [0.125, -1.5]                         # after 5 s
    e[23] = [0.0625, 0.75]
    return e


@pytest.mark.parametrize("lo, hi", [(None, None), (4.5, None), (None, 5.0), (4.5, 5.0),
                                    (1.0, None), (1.0, 4.5)])
def test_steady_rms_and_max_over_the_last_third(lo, hi):
    e = steady_errors()
    res = result(e, spec={"horizon": H})
    t = res.t
    ks = [k for k in rows(t, lo, hi) if t[k] >= 2 * H / 3]
    assert ks[0] >= 16 and (lo is not None or ks[0] == 16)
    rms = [math.sqrt(sum(e[k, i] ** 2 for k in ks) / len(ks)) for i in range(2)]
    mx = [max(abs(e[k, i]) for k in ks) for i in range(2)]
    np.testing.assert_allclose(metrics.steady_rms_tracking_error(res, lo, hi), rms,
                               rtol=1e-14)
    np.testing.assert_array_equal(metrics.steady_max_tracking_error(res, lo, hi), mx)


def test_steady_metrics_of_a_run_that_stopped_before_the_last_third():
    res = result(steady_errors()[:12], spec={"horizon": H})          # rows to 2.75 s
    assert_nan_floats(metrics.steady_rms_tracking_error(res), 2)
    assert_nan_floats(metrics.steady_max_tracking_error(res), 2)


# ---- events ------------------------------------------------------------------------------
#: rows of a thinned record and the events each counts (two in row 3 and three in row 13:
#: each such row is one event time)
EVENTS = {2: 1, 3: 2, 7: 1, 12: 1, 13: 3}


def event_result(events, n=16):
    ev = np.zeros(n)
    for k, c in events.items():
        ev[k] = c
    return result(np.zeros(n), event=ev)


@pytest.mark.parametrize("lo, hi", [(None, None), (0.75, 3.0), (None, 1.75), (1.75, None),
                                    (0.75, None), (None, 3.0)])
def test_inter_event_times_over_an_inclusive_window(lo, hi):
    res = event_result(EVENTS)
    times = [T * k for k in sorted(EVENTS) if (lo is None or T * k >= lo)
             and (hi is None or T * k <= hi)]
    gaps = [b - a for a, b in zip(times, times[1:])]
    got = metrics.inter_event_times(res, lo, hi)
    np.testing.assert_array_equal(got, gaps)
    assert metrics.min_inter_event_time(res, lo, hi).tolist() == [min(gaps)]
    assert metrics.median_inter_event_time(res, lo, hi).tolist() == [statistics.median(gaps)]
    assert metrics.n_events(res, lo, hi) == sum(c for k, c in EVENTS.items() if T * k in times)


def test_inter_event_times_whole_run_by_hand():
    res = event_result(EVENTS)
    assert metrics.inter_event_times(res).tolist() == [0.25, 1.0, 1.25, 0.25]
    assert metrics.median_inter_event_time(res).tolist() == [0.625]
    assert metrics.median_inter_event_time(res, 0.75, 3.0).tolist() == [1.125]


@pytest.mark.parametrize("events", [{}, {5: 1}, {5: 2}, {3: 1, 9: 1}])
def test_runs_with_zero_one_and_two_events(events):
    res = event_result(events)
    times = [T * k for k in sorted(events)]
    d = metrics.inter_event_times(res)
    assert d.shape == (max(len(times) - 1, 0),)
    for fn in (metrics.min_inter_event_time, metrics.median_inter_event_time):
        got = fn(res)
        assert got.shape == (1,) and got.dtype == float
        if len(times) < 2:
            assert np.isnan(got[0])
        else:
            assert got[0] == times[1] - times[0] == 1.5


# ---- thinned records: weights ------------------------------------------------------------
@pytest.mark.parametrize("period", [0.5, 0.6])
def test_integrals_of_a_record_kept_every_second_tick(period):
    """record_period = 2 T (or anything that floors to 2 ticks): each row stands for 2 T, the
    last for one period T."""
    u = np.arange(1.0, 7.0)
    sat = [1, 0, 1, 0, 0, 1]
    t = 2 * T * np.arange(6)
    res = result(u, t=t, u=u, saturated=sat, spec={"record_period": period})
    w = [2 * T] * 5 + [T]
    assert metrics.control_energy(res)[0] == sum(wi * ui ** 2 for wi, ui in zip(w, u)) == 36.5
    assert metrics.iae_tracking_error(res)[0] == sum(wi * ui for wi, ui in zip(w, u))
    assert metrics.time_saturated(res)[0] == sum(wi * s for wi, s in zip(w, sat)) == 1.25
    assert metrics.control_energy(res, t_from=1.0)[0] == 0.5 * (9 + 16 + 25) + 0.25 * 36


# ---- units and labels --------------------------------------------------------------------
@pytest.mark.parametrize("metric, unit, want", [
    ("control_energy", "N", "N^2 s"),
    ("control_energy", "V", "V^2 s"),
    ("control_energy", "kg/s", "(kg/s)^2 s"),
    ("control_energy", "N m", "(N m)^2 s"),
    ("control_energy", "N*m", "(N*m)^2 s"),
    ("control_energy", "m^2", "(m^2)^2 s"),
    ("rms_tracking_error", "kg/s", "kg/s"),
    ("rms_tracking_error", "N m", "N m"),
    ("peak_input", "m^2", "m^2"),
    ("iae_tracking_error", "m", "m s"),
    ("iae_tracking_error", "N m", "N m s"),
    ("iae_tracking_error", "m/s", "m/s s"),
    ("time_saturated", "kg/s", "s"),
    ("settling_time", "degC", "s"),
    ("n_events", "", "1"),
    ("min_inter_event_time", "", "s"),
    ("steady_max_tracking_error", "Wb", "Wb"),
])
def test_unit_of_word_for_word(metric, unit, want):
    assert metrics.unit_of(metric, unit) == want


def test_unit_of_and_labelled_refuse_an_unknown_metric():
    with pytest.raises(KeyError) as exc:
        metrics.unit_of("nope", "m")
    assert exc.value.args == ("nope",)
    with pytest.raises(KeyError) as exc:
        metrics.labelled(result(np.zeros(3)), "nope", np.zeros(1))
    assert exc.value.args == ("nope",)


SIGNALS = {"z": Signals(("X", "psi"), ("m", "rad")), "u": Signals(("Fx", "Mz"), ("N", "N m")),
           "w": Signals(("Fd",), ("N",))}
#: metric -> (labels, units), by hand from the signals above
LABELS = {
    "rms_tracking_error": (("X", "psi"), ("m", "rad")),
    "iae_tracking_error": (("X", "psi"), ("m s", "rad s")),
    "rms_estimation_error": (("Fd",), ("N",)),
    "control_energy": (("Fx", "Mz"), ("N^2 s", "(N m)^2 s")),
    "peak_input": (("Fx", "Mz"), ("N", "N m")),
    "time_saturated": (("Fx", "Mz"), ("s", "s")),
    "max_tracking_error": (("X", "psi"), ("m", "rad")),
    "settling_time": (("X", "psi"), ("s", "s")),
    "steady_rms_tracking_error": (("X", "psi"), ("m", "rad")),
    "steady_max_tracking_error": (("X", "psi"), ("m", "rad")),
    "min_inter_event_time": (("events",), ("s",)),
    "median_inter_event_time": (("events",), ("s",)),
}


def labelled_result():
    n = 8
    ev = np.zeros(n)
    ev[[2, 5, 6]] = 1
    return result(np.ones((n, 2)), u=np.ones((n, 2)), event=ev, signals=SIGNALS,
                  spec={"horizon": n * T})


def test_compute_all_labels_every_metric_by_signal_with_its_unit():
    out = metrics.compute_all(labelled_result())
    assert set(out) == set(LABELS) | {"n_events"}
    for key, (labels, units) in LABELS.items():
        assert isinstance(out[key], Labelled), key
        assert (out[key].labels, out[key].units) == (labels, units), key
        assert len(out[key]) == len(labels), key
    n = out["n_events"]
    assert isinstance(n, Count) and int(n) == 3
    assert (n.labels, n.units) == (("events",), ("1",))
    assert n.by_label() == {"events": {"value": 3, "unit": "1"}}
    assert out["min_inter_event_time"].by_label() == {"events": {"value": 0.25, "unit": "s"}}
    assert out["control_energy"]["Mz"] == 8 * T
    with pytest.raises(KeyError) as exc:
        out["rms_tracking_error"]["Y"]
    assert exc.value.args == ("no signal 'Y'; signals: X, psi",)


def test_labelled_keeps_the_values_as_plain_floats():
    res = labelled_result()
    got = metrics.labelled(res, "control_energy", np.array([1.5, 2.25]))
    assert list(got) == [1.5, 2.25] and all(type(v) is float for v in got)
    assert got.by_label() == {"Fx": {"value": 1.5, "unit": "N^2 s"},
                              "Mz": {"value": 2.25, "unit": "(N m)^2 s"}}
    ev = metrics.labelled(res, "median_inter_event_time", np.array([0.5]))
    assert (list(ev), ev.labels, ev.units) == ([0.5], ("events",), ("s",))
    c = metrics.labelled(res, "n_events", np.int64(4))
    assert isinstance(c, Count) and int(c) == 4 and (c.labels, c.units) == (("events",), ("1",))


@pytest.mark.parametrize("signals", [{}, {"z": Signals(("a", "b", "c"), ("m", "m", "m")),
                                          "u": Signals((), ())}])
def test_labelled_numbers_the_columns_of_an_unlabelled_array(signals):
    """No signals for the array, or signals of another length: columns ``z[0]``, ``z[1]``..
    with an empty signal unit."""
    res = result(np.zeros((3, 2)), signals=signals)
    got = metrics.labelled(res, "rms_tracking_error", np.array([1.0, 2.0]))
    assert (list(got), got.labels, got.units) == ([1.0, 2.0], ("z[0]", "z[1]"), ("", ""))
    got = metrics.labelled(res, "time_saturated", np.array([0.5]))
    assert (got.labels, got.units) == (("u[0]",), ("s",))
    got = metrics.labelled(res, "peak_input", np.array([0.5]))
    assert (got.labels, got.units) == (("u[0]",), ("",))
