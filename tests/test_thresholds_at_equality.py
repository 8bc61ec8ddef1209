"""Thresholds at equality (issue 23, item 8, class 1): each bound is tried just below, at
and just above, and the documented side decides what equality means.

- a requirement clause (``robust.spec_ratio`` / ``robust.lost``): "value / bound (> 1:
  lost)": a value equal to its bound is not lost, one ulp above is;
- ``margin.Requirement.holds``: "stays within ``bound``": max |e| == bound holds;
- the memory limit (``preflight.check_memory``): "refuse the run if its estimate is
  *above* the limit": an estimate equal to the limit runs; ``identify_ucat``'s own
  memory check likewise; ``parse_bytes``: "a size > 0" (0 refused, 1 byte taken).

Already tested at equality elsewhere (not repeated here): the event trigger ``dev > eps``
and ``min_dwell`` (tests/test_flatness_closed_forms.py), the settling band
(tests/test_metrics_edges.py), the touchdown clearance (tests/test_kpi_edges.py), the
saturation flags of the loops and the actuator (tests/test_loop_contract.py,
tests/test_perturbation_edges.py)."""
import math

import numpy as np
import pytest

import mjdob
from mjdob import preflight, robust
from mjdob.errors import ConfigError
from mjdob.margin import Requirement
from mjdob.results import Result
from mjdob.signals import Signals

# ---- the requirement of a robustness suite ---------------------------------------------
BOUND = 2e-5      # amb: max |x1 - r| over the last third <= 2e-5 m; touchdowns <= 0
COL = "steady_max_tracking_error.x1 [m]"


def amb_row(err, touchdowns=0):
    return {"status": "ok", COL: err, "touchdowns [1]": touchdowns}


def test_a_clause_value_equal_to_its_bound_is_not_lost():
    suite = robust.load_plant("amb", "quick")
    assert dict(robust.requirement_columns(suite, amb_row(0.0))) == {
        COL: BOUND, "touchdowns [1]": 0.0}
    below, above = np.nextafter(BOUND, 0.0), np.nextafter(BOUND, 1.0)
    assert robust.spec_ratio(suite, amb_row(BOUND)) == 1.0
    assert not robust.lost(suite, amb_row(below))
    assert not robust.lost(suite, amb_row(BOUND))          # at the bound: kept
    assert robust.lost(suite, amb_row(above))               # one ulp above: lost
    # a bound of 0 (touchdowns): 0 is at the bound (kept), any value above it is lost
    assert robust.spec_ratio(suite, amb_row(BOUND / 2, 0)) == 0.5
    assert robust.spec_ratio(suite, amb_row(BOUND / 2, 1)) == math.inf
    assert robust.lost(suite, amb_row(BOUND / 2, 1))


# ---- margin.Requirement ----------------------------------------------------------------
def run_with_error(e, t):
    n = len(t)
    ref = np.full((n, 1), 0.5)
    arrays = {"t": np.asarray(t, float), "z": ref + np.asarray(e, float)[:, None],
              "y_ref": ref}
    signals = {"z": Signals(("x1",), ("m",)), "y_ref": Signals(("x1",), ("m",))}
    return Result(arrays=arrays, signals=signals, spec={"dt_control": 0.25})


def test_a_margin_requirement_holds_with_the_error_equal_to_its_bound():
    """max |e| over t >= 0.5 s is 0.25 exactly (dyadic); the earlier 1.0 is outside."""
    res = run_with_error([1.0, 0.125, -0.25, 0.0625], [0.0, 0.25, 0.5, 0.75])
    req = Requirement("z", "x1", 0.25, None, 0.5)
    assert req.error(res) == 0.25
    assert req.holds(res)                                            # at the bound
    assert Requirement("z", "x1", np.nextafter(0.25, 1.0), None, 0.5).holds(res)
    assert not Requirement("z", "x1", np.nextafter(0.25, 0.0), None, 0.5).holds(res)
    # a row exactly at t_from is inside the window
    assert Requirement("z", "x1", 0.25, None, 0.25).error(res) == 0.25
    assert Requirement("z", "x1", 1.0, None, 0.0).error(res) == 1.0


# ---- the memory limit ------------------------------------------------------------------
def toy():
    from toy_plant import toy_spec
    return mjdob.from_spec(toy_spec(horizon=0.5))


def test_an_estimate_equal_to_the_memory_limit_runs_one_byte_less_refuses():
    sc = toy()
    args = (sc, 5, 1, 1, 0)
    total = sum(preflight.estimate(*args).values())
    assert total == int(total)          # bytes: whole numbers here
    total = int(total)
    assert preflight.check_memory(*args, max_memory=total) == total      # at the limit
    assert preflight.check_memory(*args, max_memory=total + 1) == total
    with pytest.raises(ConfigError, match="above the limit"):
        preflight.check_memory(*args, max_memory=total - 1)


def test_a_size_must_be_above_zero():
    assert preflight.parse_bytes("m", 1) == 1
    assert preflight.parse_bytes("m", "1K") == 1024
    for bad in (0, 0.0, "0", "0G", -1):
        with pytest.raises(ConfigError, match="must be a size > 0"):
            preflight.parse_bytes("m", bad)


class _Stop(Exception):
    pass


def test_identification_runs_at_its_memory_limit(monkeypatch):
    """need = profiles x (n + 1) x 8 x 51 bytes (identify.py): the limit equal to it
    passes the check (and reaches the first open-loop run), one byte less is refused."""
    from mjdob import identify
    from mjdob.sim import build
    parts = build(mjdob.get_scenario("ucat-paper"))
    plant = parts.plant
    try:
        duration = 20.0
        n = int(round(duration / plant.dt))
        need = len(identify.default_profiles()) * (n + 1) * 8 * (6 + 3 + 3 * 2 * 7)

        def stop(*a, **k):
            raise _Stop
        monkeypatch.setattr(identify, "log_open_loop", stop)
        monkeypatch.setenv(preflight.ENV, str(need))
        with pytest.raises(_Stop):
            identify.identify_ucat(plant, None, duration=duration)
        monkeypatch.setenv(preflight.ENV, str(need - 1))
        with pytest.raises(ConfigError, match="memory, above the limit"):
            identify.identify_ucat(plant, None, duration=duration)
    finally:
        plant.close()


# ---- the event rule replayed from the recorded deviation -------------------------------
def test_rebuild_events_fires_strictly_above_eps_and_at_exactly_min_dwell():
    """events.rebuild_events: "an event where deviation > eps and, with min_dwell > 0, at
    least min_dwell s after the last event" (dyadic times and deviations: exact)."""
    from mjdob.events import rebuild_events
    eps = 0.5
    t = 0.25 * np.arange(6)
    dev = [0.0, np.nextafter(eps, 0.0), eps, np.nextafter(eps, 1.0), 0.75, eps]
    assert rebuild_events(t, dev, eps).tolist() == [False, False, False, True, True, False]
    assert rebuild_events(t, dev, eps, 0.0).tolist() == [False, False, False, True, True,
                                                         False]
    # dwell 0.75 s from t0 = 0: tick 3 (t = 0.75, exactly the dwell) fires, tick 4 (0.25 s
    # after it) is held back
    assert rebuild_events(t, dev, eps, 0.75).tolist() == [False, False, False, True, False,
                                                          False]
    # a dwell just longer than 0.75 s holds tick 3 back too; tick 4 (1 s) fires
    assert rebuild_events(t, dev, eps, 0.75 + 1e-6).tolist() == [False, False, False, False,
                                                                 True, False]
