"""The plant KPIs of mjdob/kpis.py at their edges, on hand-built results whose answers are
known: dyadic times and values (every sum exact in binary), so the trapezoid rule and the
row weights give exact numbers; a sample exactly on the comfort band's edge or the
touchdown clearance; non-uniform and thinned records; runs of 0, 1 and 2 rows; the true
parameter from nominal and mismatch, and per row from a drifting ``theta``; the settling
bands per kind and output and the relative fallback (NaN ignored); every KPI's label and
unit word for word. Expected values come from plain Python written here (sums over row
pairs, counts of crossings), never from the module."""
import math

import numpy as np
import pytest

from mjdob import kpis
from mjdob.results import Count, Labelled, Result
from mjdob.signals import Signals


def result(t, *, plant="hvac", x1=None, u=None, ref=20.0, z=None, params=None,
           mismatch=None, theta=None, extra=None, dt=None, record_period=0.0, labels=None):
    """A result with rows at ``t``: x = (x1, 0), u (n, 1 or more), y_ref constant ``ref``
    (or an array), z = the reference plus ``z`` when given."""
    t = np.asarray(t, float)
    n = len(t)
    x1 = np.zeros(n) if x1 is None else np.asarray(x1, float)
    u = np.zeros((n, 1)) if u is None else np.asarray(u, float)
    u = u[:, None] if u.ndim == 1 else u
    y_ref = np.full((n, 1), ref) if np.ndim(ref) == 0 else np.asarray(ref, float)
    y_ref = y_ref[:, None] if y_ref.ndim == 1 else y_ref
    z = np.zeros((n, 1)) if z is None else np.asarray(z, float)
    zz = y_ref + (z[:, None] if z.ndim == 1 else z)
    arrays = {"t": t, "x": np.column_stack([x1, np.zeros(n)]), "u": u, "y_ref": y_ref,
              "z": zz}
    signals = {"x": Signals(("x1", "x2"), ("degC", "degC")),
               "z": Signals(labels or ("x2",) * zz.shape[1], ("degC",) * zz.shape[1])}
    if theta is not None:
        names, values = theta
        arrays["theta"] = np.asarray(values, float).reshape(n, -1)
        signals["theta"] = Signals(names, ("",) * len(names))
    if extra is not None:
        names, values = extra
        arrays["extra"] = np.asarray(values, float).reshape(n, -1)
        signals["extra"] = Signals(names, ("",) * len(names))
    spec = {"plant": plant, "dt_control": dt if dt is not None else 0.5,
            "record_period": record_period, "params": params or {"cp": 1000.0, "Ts": 16.0}}
    if mismatch is not None:
        spec["mismatch"] = mismatch
    return Result(arrays=arrays, signals=signals, spec=spec)


def trapezoid_by_hand(y, t):
    return sum((y[k] + y[k + 1]) / 2 * (t[k + 1] - t[k]) for k in range(len(t) - 1))


# ---- comfort band and thermal discomfort ---------------------------------------------------
def test_comfort_band_is_the_final_reference_plus_minus_one_kelvin():
    res = result([0.0, 1.0, 2.0], ref=[18.0, 19.0, 22.5])
    assert kpis.comfort_band(res) == (21.5, 23.5)
    assert kpis.COMFORT_HALF_WIDTH == 1.0


def test_tdis_counts_both_sides_of_the_band_on_a_non_uniform_grid():
    """Band 19..21 (reference 20); slack = 19 - x1 below, x1 - 21 above, 0 inside (the
    edges themselves give 0); trapezoid over uneven rows, / 3600."""
    t = [0.0, 1800.0, 2700.0, 3600.0, 7200.0, 9000.0]
    x1 = [18.0, 19.0, 20.0, 21.0, 23.5, 17.5]
    slack = [1.0, 0.0, 0.0, 0.0, 2.5, 1.5]
    res = result(t, x1=x1)
    want = trapezoid_by_hand(slack, t) / 3600.0
    assert want == (900.0 + 0 + 0 + 4500.0 + 3600.0) / 3600.0
    assert kpis.tdis_tot(res) == want


def test_tdis_of_a_run_inside_the_band_and_of_short_runs_is_zero():
    assert kpis.tdis_tot(result([0.0, 10.0, 20.0], x1=[19.0, 21.0, 20.5])) == 0.0
    assert kpis.tdis_tot(result([0.0], x1=[30.0])) == 0.0
    assert kpis.tdis_tot(result([], x1=[])) == 0.0
    two = result([0.0, 3600.0], x1=[22.0, 22.0])               # 1 K above for 1 h
    assert kpis.tdis_tot(two) == 1.0
    below = result([0.0, 7200.0], x1=[17.0, 18.0])             # 2 K then 1 K below, 2 h
    assert kpis.tdis_tot(below) == 3.0


# ---- energy -----------------------------------------------------------------------------
def test_ener_uses_the_absolute_temperature_difference_and_the_first_input():
    """P = cp u |x1 - Ts|: the supply air warmer than the zone counts positive too; only
    u's first column (the mass flow) enters; / 3.6e6 J per kWh."""
    t = [0.0, 1800.0, 3600.0]
    x1 = [20.0, 12.0, 16.0]                       # Ts = 16: |.| = 4, 4, 0
    u = [[0.5, 9.0], [0.25, 9.0], [1.0, 9.0]]
    res = result(t, x1=x1, u=u)
    power = [1000.0 * 0.5 * 4.0, 1000.0 * 0.25 * 4.0, 0.0]
    want = trapezoid_by_hand(power, t) / 3.6e6
    assert kpis.ener_tot(res) == pytest.approx(want, rel=1e-15)
    assert kpis.J_PER_KWH == 3.6e6
    assert kpis.ener_tot(result([0.0], x1=[30.0], u=[1.0])) == 0.0
    assert kpis.ener_tot(result([], x1=[], u=np.zeros((0, 1)))) == 0.0


def test_ener_uses_the_true_cp_and_ts_from_nominal_times_one_plus_mismatch():
    t = [0.0, 3600.0]
    res = result(t, x1=[30.0, 30.0], u=[1.0, 1.0], params={"cp": 1000.0, "Ts": 20.0},
                 mismatch={"cp": 0.5, "Ts": -0.5})       # true cp 1500, Ts 10
    assert kpis.ener_tot(res) == pytest.approx(1500.0 * 20.0 * 3600.0 / 3.6e6, rel=1e-15)
    assert kpis.true_param(res, "cp") == 1500.0 and kpis.true_param(res, "Ts") == 10.0
    # a mismatch of another parameter, or none at all, leaves the nominal value
    other = result(t, params={"cp": 1000.0, "Ts": 20.0}, mismatch={"C1": 3.0})
    assert kpis.true_param(other, "cp") == 1000.0
    bare = result(t, params={"cp": 1000.0, "Ts": 20.0})
    assert "mismatch" not in bare.spec and kpis.true_param(bare, "Ts") == 20.0


def test_true_param_per_row_from_a_drifting_theta_column():
    t = [0.0, 1800.0, 3600.0]
    res = result(t, x1=[26.0, 26.0, 26.0], u=[1.0, 1.0, 1.0],
                 params={"cp": 1000.0, "Ts": 16.0}, mismatch={"cp": 1.0},
                 theta=(("R", "cp"), [[7.0, 1000.0], [7.0, 500.0], [7.0, 250.0]]))
    assert kpis.true_param(res, "cp").tolist() == [1000.0, 500.0, 250.0]
    assert kpis.true_param(res, "Ts") == 16.0              # not drifting: from the spec
    power = [c * 1.0 * 10.0 for c in (1000.0, 500.0, 250.0)]
    assert kpis.ener_tot(res) == pytest.approx(trapezoid_by_hand(power, t) / 3.6e6,
                                               rel=1e-15)
    # the signal without its array (a result whose arrays were pruned): the spec
    res.arrays.pop("theta")
    assert kpis.true_param(res, "cp") == 2000.0


# ---- touchdowns -----------------------------------------------------------------------------
AMB = {"clearance": 0.25}


def amb(x1, **kw):
    n = len(x1)
    return result(0.5 * np.arange(n), plant="amb", x1=x1, params=AMB, **kw)


def landings_by_hand(x1, c):
    touching = [abs(v) >= c for v in x1]
    return sum(1 for k, on in enumerate(touching) if on and (k == 0 or not touching[k - 1])), \
        touching


def test_touchdowns_from_rows_count_landings_and_touching_time():
    """|x1| >= c (the clearance itself touches); a run that starts touching lands at row
    0; each touching row counts dt_control when every tick is kept."""
    x1 = [0.25, 0.5, 0.0, -0.25, -0.125, 0.0, 0.3, 0.24, 0.26]
    res = amb(x1)
    n, touching = landings_by_hand(x1, 0.25)
    assert n == 4 and sum(touching) == 5
    assert kpis.touchdowns(res) == (4, 5 * 0.5)
    got = kpis.touchdowns(res)
    assert type(got[0]) is int and type(got[1]) is float
    assert kpis.touchdowns(amb([0.0, 0.1, -0.2])) == (0, 0.0)
    assert kpis.touchdowns(amb([])) == (0, 0.0)
    assert kpis.touchdowns(amb([1.0])) == (1, 0.5)


def test_touchdown_time_of_a_thinned_record_weights_rows_by_the_time_to_the_next():
    """record_period 1 s of T = 0.5 s: each row stands for the time to the next row, the
    last for one controller period."""
    t = [0.0, 1.0, 2.0, 3.5, 4.0]
    x1 = [0.3, 0.0, 0.3, 0.3, 0.3]
    res = result(t, plant="amb", x1=x1, params=AMB, dt=0.5, record_period=1.0)
    weights = [1.0, 1.0, 1.5, 0.5, 0.5]
    assert kpis.touchdowns(res) == (2, sum(w for w, v in zip(weights, x1) if v >= 0.25))


def test_touchdown_clearance_is_the_true_one():
    x1 = [0.2, 0.26, 0.2]
    assert kpis.touchdowns(result([0, 1, 2], plant="amb", x1=x1, params=AMB, dt=1.0)) == (1, 1.0)
    shrunk = result([0, 1, 2], plant="amb", x1=x1, params=AMB, dt=1.0,
                    mismatch={"clearance": -0.2})          # true c = 0.2: all touch
    assert kpis.touchdowns(shrunk) == (1, 3.0)


def test_touchdowns_from_the_plants_counters_need_both_labels():
    x1 = [0.3, 0.0, 0.3]
    counters = result([0, 1, 2], plant="amb", x1=x1, params=AMB, dt=1.0,
                      extra=(("touchdowns", "touchdown_time"), [[0, 0], [4, 0.5], [9, 1.25]]))
    assert kpis.touchdowns(counters) == (9, 1.25)
    got = kpis.touchdowns(counters)
    assert type(got[0]) is int and type(got[1]) is float
    one = result([0, 1, 2], plant="amb", x1=x1, params=AMB, dt=1.0,
                 extra=(("touchdowns", "force"), [[0, 0], [4, 0.5], [9, 1.25]]))
    assert kpis.touchdowns(one) == (2, 2.0)                 # from the rows


# ---- settling bands ------------------------------------------------------------------------
def test_settling_bands_per_kind_and_output_and_the_relative_fallback():
    e = [[0.5, -2.0, 1.0], [-4.0, 0.25, float("nan")], [1.0, 1.0, 3.0]]
    ref = np.full((3, 3), 8.0)                 # |z - ref| is e exactly; |z + ref| is not
    hv = result([0, 1, 2], plant="ucat", z=e, ref=ref, labels=("X", "speed", "psi"))
    assert kpis.settling_band(hv).tolist() == [0.05, 0.02 * 2.0, 0.1]
    toy = result([0, 1, 2], plant="toy", z=e, ref=ref, labels=("X", "Y", "psi"))
    assert kpis.settling_band(toy).tolist() == [0.02 * 4.0, 0.02 * 2.0, 0.02 * 3.0]
    a = result([0, 1, 2], plant="amb", z=[[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]],
               ref=np.zeros((3, 2)), labels=("x1", "x4"))
    assert kpis.settling_band(a).tolist() == [2e-5, 2e-5]
    h = result([0, 1, 2], plant="hvac", z=[3.0, 0.0, 0.0], ref=np.zeros(3))
    assert kpis.settling_band(h).tolist() == [0.5]
    assert kpis.RELATIVE_BAND == 0.02


def test_settling_band_without_rows_or_labels():
    empty = result([], plant="toy", z=np.zeros((0, 2)), ref=np.zeros((0, 2)),
                   labels=("a", "b"))
    band = kpis.settling_band(empty)
    assert band.tolist() == [0.0, 0.0] and band.dtype == float
    res = result([0, 1], plant="hvac", z=[1.0, -2.0], ref=np.full(2, 20.0))
    res.signals.pop("z")                                    # no labels: the fallback
    assert kpis.settling_band(res).tolist() == [0.04]
    all_nan = result([0, 1], plant="toy", z=[np.nan, np.nan], ref=np.zeros(2),
                     labels=("a",))
    with pytest.warns(RuntimeWarning, match="All-NaN"), np.errstate(all="raise"):
        assert np.isnan(kpis.settling_band(all_nan)[0])       # numpy's warning, no error


# ---- the table ------------------------------------------------------------------------------
def test_compute_labels_and_units_per_kind():
    h = result([0.0, 3600.0], x1=[22.0, 22.0], u=[1.0, 1.0],
               params={"cp": 1000.0, "Ts": 20.0})
    got = kpis.compute(h)
    assert list(got) == ["tdis_tot", "ener_tot"]
    assert isinstance(got["tdis_tot"], Labelled) and got["tdis_tot"] == [1.0]
    assert (got["tdis_tot"].labels, got["tdis_tot"].units) == (("x1",), ("K h",))
    assert got["ener_tot"] == [pytest.approx(1000.0 * 2.0 * 3600.0 / 3.6e6, rel=1e-15)]
    assert (got["ener_tot"].labels, got["ener_tot"].units) == (("u",), ("kWh",))
    a = kpis.compute(amb([0.3, 0.0, 0.3]))
    assert list(a) == ["touchdowns", "touchdown_time"]
    assert isinstance(a["touchdowns"], Count) and a["touchdowns"] == 2
    assert (a["touchdowns"].labels, a["touchdowns"].units) == (("touchdowns",), ("1",))
    assert a["touchdown_time"] == [1.0]
    assert (a["touchdown_time"].labels, a["touchdown_time"].units) == (("x1",), ("s",))
    assert kpis.compute(result([0.0, 1.0], plant="ucat")) == {}
    assert kpis.compute(result([0.0, 1.0], plant="toy")) == {}
    from mjdob.registry import PLANTS
    assert {k for k, v in PLANTS.items() if v.kpis is not None} >= {"hvac", "amb"}


def quiet_compute(res):
    """kpis.compute with every warning an error and every float error raised."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return kpis.compute(res)


def test_compute_keeps_overflow_and_invalid_quiet():
    """A diverged run (x1 near the float limit): the power overflows to inf, and -inf +
    inf in the trapezoid gives NaN, without a warning or error."""
    h = result([0.0, 1.0], x1=[1e308, 1e308], u=[1e10, 1e10],
               params={"cp": 1000.0, "Ts": 20.0})
    assert math.isinf(quiet_compute(h)["ener_tot"][0])
    h = result([0.0, 1.0], x1=[1e308, 1e308], u=[-1e10, 1e10],
               params={"cp": 1000.0, "Ts": 20.0})
    assert math.isnan(quiet_compute(h)["ener_tot"][0])
