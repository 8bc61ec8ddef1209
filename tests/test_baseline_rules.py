"""The stored tolerance rules of mjdob/baselines.py recomputed from the documented rule
(issue 23, item 8, class 5), on inputs made here, compared with what ``--update`` would
write (robust_kpis / scenario_tolerances feed update_robust / update_scenarios):

- P(fail) of a study of n runs: (runs with |spec ratio - 1| <= 1e-6, plus one) / n;
- a margin: the bisection's tol; NaN when the nominal run already fails;
- a scenario KPI: max(4 x the largest deviation of the variants, 1e-9 |value|, 1e-300,
  the KPI's time step), exactly 0 for a count that did not move (4 x the deviation if it
  moved), inf for a deviation that is inf."""
import json
import math

import pytest

import mjdob
from mjdob import baselines as bl
from mjdob import robust

ERR = "steady_max_tracking_error.x1 [m]"
BAND = 2e-5


def runs_csv(path, errs):
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = ["run", "replicate", "controller.use_estimate", "status", "failure", ERR,
            "touchdowns [1]"]
    lines = [",".join(cols)]
    for i, (d, e, st) in enumerate(errs):
        lines.append(f"{i},{i},{d},{st},,{e!r},0")
    path.write_text("\n".join(lines) + "\n")


def test_the_pfail_and_margin_tolerances_follow_the_rule(tmp_path):
    suite = robust.load_plant("amb", "quick")
    # design none: ratios 1 (near), 1 + 5e-7 (near), 1 + 2e-6 (not), 0.5, failed (inf)
    errs = [("none", BAND, "ok"), ("none", BAND * (1 + 5e-7), "ok"),
            ("none", BAND * (1 + 2e-6), "ok"), ("none", BAND / 2, "ok"),
            ("none", BAND, "failed"),
            ("continuous", BAND / 4, "ok"), ("continuous", BAND / 8, "ok")]
    runs_csv(tmp_path / "amb" / "mc20" / "runs.csv", errs)
    near = {"none": 2, "continuous": 0}
    n = {"none": 5, "continuous": 2}
    summary = {"size": "quick", "plants": [{
        "plant": "amb", "designs": ["none", "continuous"],
        "studies": [{"name": "mc20", "group": "mc20", "per_design": {
            d: {"p_fail": 0.1, "p_lo": 0.01, "p_hi": 0.3} for d in n}},
                    {"name": "noise", "group": "noise", "per_design": {}}],
        "margins": {"none": {"m": {"nominal_holds": False, "neg": 0.0, "pos": 0.0}},
                    "continuous": {"m": {"nominal_holds": True, "neg": -0.25,
                                         "pos": 0.5}}},
        "margin_settings": {"tol": 0.005}}]}
    for d in n:   # the rows the rule reads: ratios near 1 by hand
        assert sum(abs(robust.spec_ratio(suite, {"status": st, ERR: e,
                                                 "touchdowns [1]": 0}) - 1) <= 1e-6
                   for dd, e, st in errs if dd == d) == near[d]
    values, tols = bl.robust_kpis(summary, tmp_path)
    v, t = values["amb"], tols["amb"]
    for d in n:
        for q in ("p_fail", "p_lo", "p_hi"):
            assert t[f"{q} mc20 {d}"] == (near[d] + 1) / n[d]
    assert t["p_fail mc20 none"] == 3 / 5 and t["p_fail mc20 continuous"] == 1 / 2
    assert not any(" noise " in k for k in v)                  # not a Monte Carlo study
    assert t["margin m neg continuous"] == t["margin m pos none"] == 0.005
    assert (v["margin m neg continuous"], v["margin m pos continuous"]) == (-0.25, 0.5)
    assert math.isnan(v["margin m neg none"]) and math.isnan(v["margin m pos none"])
    # and update_robust writes exactly those
    path = bl.update_robust({**summary, "versions": {}}, tmp_path, folder=tmp_path)
    stored = json.loads(path.read_text())["entries"]["amb"]["kpis"]
    assert stored["p_fail mc20 none"] == {"value": 0.1, "tol": 0.6}
    assert stored["margin m pos none"] == {"value": "nan", "tol": 0.005}


def test_the_scenario_tolerance_rule(monkeypatch):
    """A named scenario, its variant KPIs (numpy loop, perturbed truth, perturbed design)
    set here."""
    sc = mjdob.get_scenario("hvac-paper")
    row_step = sc.record_every * sc.dt_control
    base = {"hvac-paper": {"status": "ok", "kpis": {
        "rms_tracking_error.x2 [degC]": 2.0,
        "max_tracking_error.x2 [degC]": 3.0,
        "settling_time.x2 [s]": 7200.0,
        "events [1]": 5, "touchdowns [1]": 2,
        "gone [m]": 1.0, "nan [m]": math.nan}}}
    numpy_loop = {"rms_tracking_error.x2 [degC]": 2.0 + 1e-6,
                  "max_tracking_error.x2 [degC]": 3.0 + 1e-12,
                  "settling_time.x2 [s]": 7200.0, "events [1]": 5, "touchdowns [1]": 3,
                  "gone [m]": math.inf, "nan [m]": math.nan}
    perturbed = {"rms_tracking_error.x2 [degC]": 2.0 - 3e-6,
                 "max_tracking_error.x2 [degC]": 3.0,
                 "settling_time.x2 [s]": 7200.0 + 1e-3, "events [1]": 5,
                 "touchdowns [1]": 2, "gone [m]": 1.0, "nan [m]": math.nan}
    from mjdob import sim, sweep
    monkeypatch.setattr(sim, "run", lambda s, engine=None: "numpy-run")
    monkeypatch.setattr(sweep, "metric_columns", lambda r: dict(numpy_loop))
    # the design nudge (a nominal parameter off, so params differ) moves rms the most
    design = {**perturbed, "rms_tracking_error.x2 [degC]": 2.0 + 5e-6}
    monkeypatch.setattr(bl, "scenario_kpis", lambda scs: {
        n: {"status": "ok", "kpis": dict(design if s.params != sc.params else perturbed)}
        for n, s in scs.items()})
    tols, devs = bl.scenario_tolerances({"hvac-paper": sc}, base)
    t = tols["hvac-paper"]
    assert t["rms_tracking_error.x2 [degC]"] == pytest.approx(4 * 5e-6, rel=1e-6)
    assert t["max_tracking_error.x2 [degC]"] == pytest.approx(max(4e-12, 1e-9 * 3.0))
    assert t["max_tracking_error.x2 [degC]"] == pytest.approx(3e-9)      # the floor
    assert t["settling_time.x2 [s]"] == row_step                         # one row
    assert t["events [1]"] == 0.0                                        # a still count
    assert t["touchdowns [1]"] == 4.0                                    # moved by 1
    assert t["gone [m]"] == math.inf
    assert t["nan [m]"] == 1e-300
    assert devs["hvac-paper"]["rms_tracking_error.x2 [degC]"] == pytest.approx(2.5e-6,
                                                                              rel=1e-6)
