"""mjdob robust: the shipped suite files load and validate at every size; the quick suite
end to end (HVAC in the default run, every plant in a slow test), its numbers against an
independent reading of the runs.csv files (the requirement, P(fail), the pairing), and a
checked claim: without the estimate the paired error is larger; the margins against
plain runs at the reported edge."""
import json
import math

import numpy as np
import pytest

import mjdob
from mjdob import robust, sweep
from mjdob.cli import main
from mjdob.kpis import settling_bands


@pytest.mark.parametrize("size", robust.SIZES)
@pytest.mark.parametrize("plant", robust.plants())
def test_every_suite_file_loads_and_every_run_validates(plant, size):
    suite = robust.load_plant(plant, size)
    assert suite.studies and set(suite.bands()) == set(suite.settled)
    groups = {s.group for s in suite.studies}
    # a design level (issue 20: amb_flux, ucat_real) runs the Monte Carlo studies at least
    need = ({"mc20", "mc50"} if suite.is_level else
            {"mismatch", "mc20", "mc50", "noise", "chirp", "pulse", "impulse"})
    assert need <= groups
    assert suite.kind in mjdob.registry.PLANTS
    for s in suite.studies:
        plans = sweep.expand(s.spec)
        sweep.scenarios(s.spec, plans)           # every run's scenario is valid
        assert list(s.spec.grid)[-1] == suite.design
        assert tuple(s.spec.grid[suite.design]) == suite.designs
    # one parameter at a time covers every margin parameter (default and full sizes)
    if size != "quick" and not suite.is_level:
        assert {s.param for s in suite.studies if s.param} == set(suite.margin["params"])
        import dataclasses
        floats = {f.name for f in dataclasses.fields(mjdob.get_scenario(suite.base).params)
                  if isinstance(getattr(mjdob.get_scenario(suite.base).params, f.name), float)}
        assert set(suite.margin["params"]) <= floats


def test_a_bad_plant_or_size_is_one_line(capsys, tmp_path):
    assert main(["robust", "--plant", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--plant" in err and "hvac" in err and err.count("\n") == 1
    assert main(["robust", "--size", "huge", "--out", str(tmp_path)]) == 2
    assert "--size" in capsys.readouterr().err


def test_the_requirement_on_rows():
    suite = robust.load_plant("amb", "quick")
    row = {"status": "ok", "steady_max_tracking_error.x1 [m]": 1e-5, "touchdowns [1]": 0}
    assert robust.spec_ratio(suite, row) == pytest.approx(0.5) and not robust.lost(suite, row)
    assert robust.lost(suite, {**row, "touchdowns [1]": 1})
    assert robust.lost(suite, {**row, "steady_max_tracking_error.x1 [m]": 2.1e-5})
    assert robust.lost(suite, {**row, "status": "failed"})
    assert robust.lost(suite, {**row, "steady_max_tracking_error.x1 [m]": math.nan})


# ---- the quick suite, end to end -------------------------------------------------------------
@pytest.fixture(scope="module")
def hvac_quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust")
    doc = out / "doc" / "ROBUSTNESS.md"
    assert main(["robust", "--plant", "hvac", "--size", "quick", "--out", str(out),
                 "--jobs", "1", "--quiet", "--doc", str(doc)]) == 0
    return out, doc


def headline_pairs(rows, design, headline, ref="none", other="continuous"):
    """(reference, other) headline values of every pair: same replicate and factors."""
    pairs = {}
    for r in rows:
        key = tuple((k, str(v)) for k, v in r.items()
                    if k not in (design, "run", "status", "failure") and "[" not in k)
        pairs.setdefault(key, {})[r[design]] = r
    return [(p[ref][headline], p[other][headline]) for p in pairs.values()
            if p[ref]["status"] == p[other]["status"] == "ok"]


def test_quick_suite_writes_every_study_with_its_report(hvac_quick):
    out, doc = hvac_quick
    suite = robust.load_plant("hvac", "quick")
    for s in suite.studies:
        rows = sweep.read_runs(out / "hvac" / s.name / "runs.csv")
        n = s.spec.replicates * int(np.prod([len(v) for v in s.spec.grid.values()]))
        assert len(rows) == n
        assert (out / "hvac" / s.name / "report.md").is_file()
    summary = json.loads((out / "robust.json").read_text())
    assert summary["size"] == "quick" and [p["plant"] for p in summary["plants"]] == ["hvac"]
    assert (out / "summary.md").read_text().startswith("# mjdob robust (quick)")
    text = doc.read_text()
    assert "## Headline numbers" in text and "Where the estimate stops helping" in text
    for png in (doc.parent / "robustness").glob("*.png"):
        assert 0 < png.stat().st_size < 200_000, png
    assert len(list((doc.parent / "robustness").glob("*.png"))) == 4


def test_without_the_estimate_the_paired_error_is_larger(hvac_quick):
    """The claim of the paper's Fig. 1, on every pair of the quick suite (same plant draw,
    noise and disturbance): the HVAC design that ignores the ESO's load estimate tracks x2
    worse in the steady state, in every study but two, which the suite itself names in
    'where the estimate stops helping': the true R 50 % below its nominal value (the ESO's
    lumped load cannot represent an error in the wall equation) and a 300-s thermometer
    delay (the ESO's extended model then lags the plant)."""
    from mjdob.robust_doc import stops_helping
    out, _ = hvac_quick
    suite = robust.load_plant("hvac", "quick")
    summary = json.loads((out / "robust.json").read_text())["plants"][0]
    hurts = stops_helping(summary)[0]
    assert any(h.startswith("- mismatch-R, mismatch.R = -0.5:") for h in hurts)
    assert any(h.startswith("- delay, sensor.delay = [300.0]:") for h in hurts)
    checked = 0
    for s, ss in zip(suite.studies, summary["studies"]):
        rows = sweep.read_runs(out / "hvac" / s.name / "runs.csv")
        if s.name == "delay":
            continue
        if s.name == "mismatch-R":
            rows = [r for r in rows if r["mismatch.R"] != -0.5]
        pairs = headline_pairs(rows, suite.design, suite.headline)
        assert pairs and all(a > b for a, b in pairs), s.name
        checked += len(pairs)
        if s.name == "mismatch-R":
            continue
        ratios = sorted(a / b for a, b in pairs)
        assert ss["paired"]["continuous"]["pairs"] == len(pairs)
        assert ss["paired"]["continuous"]["q50"] == pytest.approx(np.median(ratios))
        assert ss["paired"]["continuous"]["share_better"] == 1.0
    assert checked >= 15


def test_pfail_is_the_requirement_read_off_the_rows(hvac_quick):
    out, _ = hvac_quick
    suite = robust.load_plant("hvac", "quick")
    summary = json.loads((out / "robust.json").read_text())["plants"][0]
    band = settling_bands("hvac")["x2"]
    for s, ss in zip(suite.studies, summary["studies"]):
        rows = sweep.read_runs(out / "hvac" / s.name / "runs.csv")
        for d in suite.designs:
            rs = [r for r in rows if r[suite.design] == d]
            bad = sum(r["status"] != "ok" or not r["steady_max_tracking_error.x2 [degC]"] <= band
                      for r in rs)
            b = ss["per_design"][d]
            assert (b["lost"], b["runs"]) == (bad, len(rs)), (s.name, d)
            lo, hi = sweep.wilson_interval(bad, len(rs))
            assert (b["p_lo"], b["p_hi"]) == pytest.approx((lo, hi))


def test_common_random_numbers_pair_the_designs(hvac_quick):
    out, _ = hvac_quick
    rows = sweep.read_runs(out / "hvac" / "mc20" / "runs.csv")
    by = {}
    for r in rows:
        by.setdefault(r["replicate"], []).append(r)
    for rs in by.values():
        assert len(rs) == 2 and rs[0]["seed"] == rs[1]["seed"]
        for k in rs[0]:
            if k.startswith("mismatch."):
                assert rs[0][k] == rs[1][k] and abs(rs[0][k]) <= 0.2


def test_the_margin_edges_against_plain_runs(hvac_quick):
    """At the reported edge the requirement holds; one bisection tolerance further out it
    is lost (a side that did not reach the search limit). Requirement computed here."""
    out, _ = hvac_quick
    p = json.loads((out / "robust.json").read_text())["plants"][0]
    m = p["margins"]["continuous"]["C2"]
    assert m["nominal_holds"] and not p["margins"]["none"]["C2"]["nominal_holds"]
    tol, limit = p["margin_settings"]["tol"], p["margin_settings"]["limit"]
    band = settling_bands("hvac")["x2"]

    def holds(rel):
        sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), [f"mismatch.C2={rel!r}"])
        res = mjdob.run(sc)
        late = res.t >= 2 / 3 * sc.horizon - sc.dt_control / 2
        return res.ok and np.max(np.abs(res.z[late, 0] - res.y_ref[late, 0])) <= band
    for side in ("neg", "pos"):
        edge = m[side]
        assert holds(edge)
        if abs(edge) < limit - 1e-9:
            assert not holds(edge + math.copysign(tol, edge))


def test_resume_keeps_the_studies_and_the_margins(hvac_quick, monkeypatch):
    out, _ = hvac_quick
    before = (out / "hvac" / "mc20" / "runs.csv").read_bytes()
    calls = []
    monkeypatch.setattr(robust, "_margin_task", lambda t: calls.append(t))
    summary = robust.run_suite(["hvac"], "quick", out, resume=True, progress=False)
    assert calls == [] and (out / "hvac" / "mc20" / "runs.csv").read_bytes() == before
    assert summary["plants"][0]["margins"]["continuous"]["C2"]["nominal_holds"]


@pytest.mark.slow
def test_quick_suite_of_every_plant(tmp_path):
    """Every plant's quick suite through two processes; the estimate design fails no more
    often than the reference in the +-20 % Monte Carlo of every plant."""
    assert main(["robust", "--size", "quick", "--out", str(tmp_path), "--jobs", "2",
                 "--quiet"]) == 0
    summary = json.loads((tmp_path / "robust.json").read_text())
    assert [p["plant"] for p in summary["plants"]] == robust.plants()
    for p in summary["plants"]:
        h = p["headlines"]
        assert h["continuous"]["mc20"]["lost"] <= h["none"]["mc20"]["lost"], p["plant"]
