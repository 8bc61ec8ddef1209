"""Aggregates over runs leave failed runs out, or count them, as documented (issue 23,
item 8, class 4). Each set holds failed runs whose metric values (finite, and far off)
would move the statistic if they were included:

- sweep.summarize (report.md): "mean / quantiles / CVaR of every metric over the ok
  runs"; failed runs counted in ``failed`` and P(fail);
- robust_doc.summarize_study (robust summary.md): headline quantiles over the finished
  runs; a failed run counts as lost (spec ratio inf) and is left out of the ratio
  quantiles; the paired ratios only over pairs where both runs finished;
- margins: margin.Requirement of a failed run has error inf (never holds);
- compare-observers (compare._measure): no measure from a failed run."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from mjdob import compare, robust, robust_doc, sweep
from mjdob.margin import Requirement
from mjdob.results import Result
from mjdob.signals import Signals

METRIC = "rms_tracking_error.x2 [degC]"


def test_summarize_leaves_failed_runs_out_of_every_statistic():
    ok = [1.0, 2.0, 4.0]
    rows = [{"run": i, "d": 1, "status": "ok", "failure": "", METRIC: v}
            for i, v in enumerate(ok)]
    rows += [{"run": 5 + i, "d": 1, "status": "failed", "failure": "diverged", METRIC: v}
             for i, v in enumerate([1e6, 0.0])]
    (e,) = sweep.summarize(rows, ["d"], 0.5)
    assert (e["runs"], e["failed"], e["p_fail"]) == (5, 2, 0.4)
    s = e[METRIC]
    q = np.quantile(ok, [0.05, 0.5, 0.95])
    assert s["mean"] == pytest.approx(np.mean(ok)) and s["q50"] == 2.0
    assert (s["q05"], s["q95"]) == pytest.approx((q[0], q[2]))
    assert s["cvar0.5"] == pytest.approx(3.0)                  # ceil(1.5) = 2 largest
    # only failed runs: no statistics at all
    (e,) = sweep.summarize(rows[3:], ["d"], 0.5)
    assert e["failed"] == 2 and METRIC not in e


HEAD = "steady_rms_tracking_error.x1 [m]"
ERR = "steady_max_tracking_error.x1 [m]"


def row(i, design, head, err, status="ok"):
    return {"run": i, "replicate": i, "controller.use_estimate": design, "status": status,
            HEAD: head, ERR: err, "touchdowns [1]": 0}


def test_the_robust_summary_counts_failed_runs_as_lost_and_keeps_their_numbers_out():
    suite = robust.load_plant("amb", "quick")
    rows = [row(0, "none", 1e-6, 1e-5), row(1, "none", 2e-6, 1e-5),
            row(2, "none", 3e-6, 1e-5),
            row(3, "none", 1e3, 1e-9, "failed"),          # small error, yet failed
            row(0, "continuous", 0.5e-6, 5e-6), row(1, "continuous", 1e-6, 5e-6),
            row(2, "continuous", 1e-9, 1e-9, "failed"),   # would be the best pair
            row(3, "continuous", 1e-9, 1e-9)]
    study = SimpleNamespace(spec=SimpleNamespace(grid={}), name="s", group="mc20",
                            title="t", question="q", param=None)
    s = robust_doc.summarize_study(suite, study, rows)
    b = s["per_design"]["none"]
    assert (b["runs"], b["failed"], b["lost"], b["p_fail"]) == (4, 1, 1, 0.25)
    assert b["headline"]["q50"] == pytest.approx(2e-6)          # of 1, 2, 3e-6 only
    assert b["headline"]["q95"] == pytest.approx(np.quantile([1e-6, 2e-6, 3e-6], 0.95))
    assert b["ratio"]["q05"] == pytest.approx(0.5)              # 1e-5 / 2e-5; no inf
    assert b["ratio"]["q95"] == pytest.approx(0.5)
    c = s["per_design"]["continuous"]
    assert (c["failed"], c["lost"]) == (1, 1)
    assert c["headline"]["q50"] == pytest.approx(np.median([0.5e-6, 1e-6, 1e-9]))
    p = s["paired"]["continuous"]
    assert p["pairs"] == 2                                       # replicates 0 and 1
    assert (p["q05"], p["q50"], p["q95"]) == pytest.approx((2.0, 2.0, 2.0))


def test_a_failed_run_never_holds_a_margin_requirement():
    t = np.array([0.0, 0.5, 1.0])
    arrays = {"t": t, "z": np.zeros((3, 1)), "y_ref": np.zeros((3, 1))}
    sig = {"z": Signals(("x1",), ("m",)), "y_ref": Signals(("x1",), ("m",))}
    req = Requirement("z", "x1", 1.0)
    ok = Result(arrays=arrays, signals=sig, spec={})
    failed = Result(arrays=arrays, signals=sig, spec={}, status="failed")
    assert req.holds(ok) and req.error(ok) == 0.0
    assert req.error(failed) == math.inf and not req.holds(failed)


def stand_in(ok, w_hat_shift=0.0):
    t = np.arange(0.0, 2.0, 0.01)
    w = np.sin(3 * t)[:, None]
    return SimpleNamespace(ok=ok, status="ok" if ok else "failed",
                           failure="" if ok else "diverged", t=t, w=w,
                           w_hat=np.sin(3 * t - 0.3)[:, None] + w_hat_shift,
                           spec={"dt_control": 0.01})


def test_compare_observers_measures_nothing_from_a_failed_run():
    v = SimpleNamespace(label="bdo", observer={"type": "bdo"})
    base, k_s = stand_in(True), 100
    good = compare._measure(v, base, stand_in(True, 0.01), stand_in(True, 0.5), 0.1, k_s, 0.1)
    m = good["channels"][0]
    assert good["status"] == "ok"
    assert all(math.isfinite(m[k]) for k in ("rms", "lag", "noise_gain"))
    # a failed noisy run with the same rows: no noise gain; a failed step run: no step
    bad = compare._measure(v, base, stand_in(False, 0.01), stand_in(False, 0.5), 0.1, k_s,
                           0.1)
    m = bad["channels"][0]
    assert bad["status"].startswith("failed (2 of 3)")
    assert m["rms"] == good["channels"][0]["rms"]
    assert math.isnan(m["noise_gain"]) and math.isnan(m["t63"]) and math.isnan(m["overshoot"])
    # a failed base: nothing at all
    none = compare._measure(v, stand_in(False), stand_in(True, 0.01), stand_in(True, 0.5),
                            0.1, k_s, 0.1)
    assert none["status"].startswith("failed (1 of 3)")
    assert all(math.isnan(x) for x in none["channels"][0].values())
