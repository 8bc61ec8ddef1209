"""Event-trigger analytics (mjdob.events): the deviation norm and the plan recorded in the
result (and recovered by a replay), every event rebuilt from them, inter-event times, and
the optional minimum dwell time.

Measured on ucat-paper (seed 0): 8 events, inter-event times 1.94 s minimum, 6.48 s
median; with eps = 0.01: 18 events, minimum 0.90 s; adding min_dwell = 1 s keeps 18 events
with minimum 1.00 s and lets the deviation reach 0.0132 (> eps) while it waits."""
from __future__ import annotations

import numpy as np
import pytest

import mjdob
from mjdob import events, sim
from mjdob.errors import ConfigError
from mjdob.kernels import ucat as ucat_kernel


def run(*sets):
    return mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), list(sets)))


def test_replay_recovers_deviation_plan_and_events_from_the_result():
    res = run()
    a = events.replay(res)
    a["stats"] = events.inter_event_stats(a["t"][a["event"]])
    ev = a["event"]
    assert ev.sum() == res.metrics["n_events"] == 8
    # an event exactly where the deviation exceeds eps, and nowhere else
    np.testing.assert_array_equal(ev, a["deviation"] > a["eps"])
    # the deviation is the distance of the measured flat outputs from the recorded plan
    z = np.asarray(res.z, float)
    np.testing.assert_allclose(np.linalg.norm(z - a["planned"], axis=1)[1:],
                               a["deviation"][1:], rtol=1e-9, atol=1e-12)
    s = a["stats"]
    assert s["n_intervals"] == 7 and 1.5 < s["min"] < 2.5 and s["min"] <= s["median"]
    assert sum(s["hist_counts"]) == 7


@pytest.mark.parametrize("sets", [(), ("controller.use_estimate=events",),
                                  ("controller.eps=0.01", "controller.min_dwell=1.0")])
def test_every_event_is_rebuilt_from_the_recorded_deviation_and_threshold(sets, tmp_path):
    """Eqs. (19)-(20) from the saved result alone: the recorded deviation is the distance
    of the measured flat outputs (X, Y, psi) from the recorded plan, an event fires
    exactly where it exceeds eps (and the dwell has passed), and the recorded plan is the
    one an independent replay of the controller makes (kernel runs for the first two,
    the generic loop with a dwell)."""
    res = mjdob.Result.load(run(*sets).save(tmp_path / "r"))
    eps = res.spec["controller"]["eps"]
    dwell = res.spec["controller"].get("min_dwell", 0.0)
    dev, plan = res.deviation[:, 0], res.plan
    assert res.signals["plan"].labels == ("X_r", "Y_r", "psi_r")
    y = res.y[:, [res.signals["y"].labels.index(k) for k in ("X", "Y", "psi")]]
    np.testing.assert_allclose(dev, np.sqrt(np.sum((y - plan) ** 2, axis=1)),
                               rtol=1e-12, atol=1e-15)
    rebuilt = events.rebuild_events(res.t, dev, eps, dwell)
    assert rebuilt.sum() >= 5
    np.testing.assert_array_equal(rebuilt, res.event > 0)
    if dwell:   # the dwell holds events back: the bare threshold would fire more often
        assert (dev > eps).sum() > rebuilt.sum()
    rep = events.replay(res)
    np.testing.assert_allclose(rep["planned"], plan, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rep["deviation"][1:], dev[1:], rtol=1e-9, atol=1e-12)


def test_rebuild_events_by_hand():
    t = np.arange(6) * 0.5
    dev = np.array([0.0, 0.2, 0.3, 0.05, 0.4, 0.3])
    np.testing.assert_array_equal(events.rebuild_events(t, dev, 0.1),
                                  [0, 1, 1, 0, 1, 1])
    # dwell 1 s from the first plan at t = 0: 0.5 is too early, 1.0 fires, 1.5 is below eps,
    # 2.0 fires, 2.5 is too early
    np.testing.assert_array_equal(events.rebuild_events(t, dev, 0.1, 1.0),
                                  [0, 0, 1, 0, 1, 0])


def test_other_controllers_record_no_plan_and_old_results_still_load(tmp_path):
    res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("ucat-flatness"),
                                          ["horizon=0.5"]))
    assert "plan" not in res.arrays and "deviation" not in res.arrays
    with pytest.raises(ConfigError, match="records no deviation"):
        events.recorded(res)
    # a result saved before plan/deviation existed: no such arrays, no such columns
    folder = run("horizon=1.0").save(tmp_path / "old")
    import json
    summary = json.loads((folder / "summary.json").read_text())
    for k in ("plan", "deviation"):
        del summary["columns"][k]
    (folder / "summary.json").write_text(json.dumps(summary))
    with np.load(folder / "result.npz") as data:
        arrays = {k: data[k] for k in data.files if k not in ("plan", "deviation")}
    np.savez(folder / "result.npz", **arrays)
    old = mjdob.Result.load(folder)
    assert "deviation" not in old.arrays
    assert events.analyze(old)["event"].sum() == old.event.sum()   # through the replay


def test_min_dwell_bounds_the_inter_event_time():
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"),
                               ["controller.eps=0.01", "controller.min_dwell=1.0"])
    assert ucat_kernel.supports(sim.build(sc), sc)     # (the kernel runs the dwell)
    base = events.analyze(run("controller.eps=0.01"))["stats"]
    a = events.analyze(mjdob.run(sc))
    s = a["stats"]
    assert base["min"] < 1.0 <= s["min"] + 1e-9        # measured 0.90 s -> 1.00 s
    assert a["deviation"].max() > a["eps"]             # the price: it waits beyond eps
    assert abs(s["n_events"] - base["n_events"]) <= 3


def test_bad_dwell_and_thinned_records_are_refused():
    with pytest.raises(ConfigError, match="controller.min_dwell"):
        run("controller.min_dwell=-1.0")
    with pytest.raises(ConfigError, match="every tick recorded"):
        events.replay(run("record_period=0.1"))
    with pytest.raises(ConfigError, match="not event-based"):
        events.replay(mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                                                      ["horizon=60.0", "record_period=0.0"])))


def test_inter_event_stats_by_hand():
    s = events.inter_event_stats([0.0, 1.0, 3.0, 3.5])
    assert (s["n_events"], s["n_intervals"], s["min"], s["median"]) == (4, 3, 0.5, 1.0)
    assert events.inter_event_stats([2.0]) == {"n_events": 1, "n_intervals": 0}


def test_pareto_front_over_eps_and_K():
    """A smaller eps buys tracking with events (ucat-paper, K = 2: eps 0.01 -> 18 events,
    3.2 mm RMS in the second half; eps 0.2 -> 4 events, 49 mm)."""
    rows = events.pareto(mjdob.get_scenario("ucat-paper"), [0.01, 0.2], [2.0])
    lo, hi = sorted(rows, key=lambda r: r["eps"])
    assert lo["n_events"] > 3 * hi["n_events"] and lo["tracking"] * 5 < hi["tracking"]
    assert lo["pareto"] and hi["pareto"]


def test_pareto_figure_draws_the_front(tmp_path):
    from mjdob.viz.plots_sampling import pareto_figure
    rows = [{"eps": e, "K": k, "n_events": n, "tracking": err, "pareto": p}
            for e, k, n, err, p in [(0.01, 2.0, 18, 0.003, True), (0.2, 2.0, 4, 0.05, True),
                                    (0.2, 0.5, 4, 0.09, False)]]
    rows.append({"eps": 0.1, "K": 9.0, "n_events": None, "tracking": None, "pareto": False})
    path = pareto_figure(rows, tmp_path / "p.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
