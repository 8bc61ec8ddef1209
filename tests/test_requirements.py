"""Requirements stated in a sweep spec (mjdob.requirements): parsed with named errors,
judged on runs.csv rows, reported as P(fail) per requirement with its interval and the
failure causes; the suites use the same tables."""
import math

import pytest

from mjdob import ConfigError, robust
from mjdob import requirements as rq
from mjdob.cli import main

SPEC = """
base = "hvac-paper"
interval = "exact"
[set]
dt_control = 1.0
dt_physics = 1.0
[grid]
"mismatch.Ts" = [0.0, 0.04]
[[requirement]]
name = "comfort"
metric = "steady_max_tracking_error"
label = "x2"
bound = 0.5
window = "last third"
[[requirement]]
metric = "steady_rms_tracking_error"
label = "x2"
bound = 10.0
"""


def test_a_sweep_spec_with_requirements_reports_pfail_against_them(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "## Requirements" in text
    assert "- **comfort**: steady_max_tracking_error.x2 <= 0.5 degC (last third)" in text
    # Ts +4 % misses the comfort requirement (issue 18); the exact interval of 1/1
    lo = rq.interval(1, 1, "exact")[0]
    assert f"| mismatch.Ts = 0.04 | comfort | 1 | 1 | 1.000 [{lo:.3f}, 1.000] |" in text
    assert "| mismatch.Ts = 0.0 | comfort | 1 | 0 | 0.000 [0.000, " in text
    assert "| mismatch.Ts = 0.04 | any (the run fails) | 1 | 1 |" in text
    assert "| mismatch.Ts = 0.04 | comfort | 1 |" in text.split("Failure causes")[1]
    assert "95 % Clopper-Pearson" in text


@pytest.mark.parametrize("req, words", [
    ({"metric": "nope", "bound": 1}, "sweep.requirement.metric: unknown metric 'nope'"),
    ({"metric": "steady_max_tracking_error", "label": "x2", "bound": -1},
     "sweep.requirement.bound: expected a finite number >= 0, got -1"),
    ({"metric": "steady_max_tracking_error", "label": "x2", "bound": 1, "window": "whole run"},
     "sweep.requirement.window: steady_max_tracking_error is taken over the 'last third'"),
    ({"metric": "touchdowns", "bound": 0, "colour": 1},
     "sweep.requirement: unknown field(s) colour"),
])
def test_bad_requirements_are_named(req, words):
    from mjdob.sweep import spec_from_dict
    with pytest.raises(ConfigError) as err:
        spec_from_dict({"base": "hvac-paper", "requirement": req})
    assert str(err.value).startswith(words)
    with pytest.raises(ConfigError, match="sweep.interval: expected one of wilson, exact"):
        spec_from_dict({"base": "hvac-paper", "interval": "bayes"})


def test_judging_rows_and_causes():
    reqs = rq.parse([{"metric": "steady_max_tracking_error", "label": "X", "bound": 0.1},
                     {"metric": "touchdowns", "bound": 0}])
    ok = {"status": "ok", "steady_max_tracking_error.X [m]": 0.05, "touchdowns [1]": 0}
    assert rq.spec_ratio(reqs, ok) == 0.5 and not rq.lost(reqs, ok) and rq.cause(reqs, ok) == ""
    assert rq.cause(reqs, {**ok, "touchdowns [1]": 2}) == "touchdowns"
    assert rq.cause(reqs, {**ok, "touchdowns [1]": 2,
                           "steady_max_tracking_error.X [m]": 0.2}) == \
        "steady_max_tracking_error.X + touchdowns"
    bad = {"status": "failed", "failure": "PlantFailure: diverged: |x1| = 1 m exceeds the "
                                          "plant's validity bound 0.1 at t = 1 s"}
    assert rq.cause(reqs, bad) == "left the validity bound (x1)"
    assert rq.spec_ratio(reqs, bad) == math.inf
    assert rq.breakdown(reqs, [ok, bad, bad]) == {"left the validity bound (x1)": 2}
    assert rq.knife_edge(0.95) and not rq.knife_edge(0.5) and not rq.knife_edge(1.2)


def test_the_suites_state_their_requirements_in_the_same_tables():
    ucat = robust.load_plant("ucat", "quick")
    assert [(r.metric, r.label, r.bound) for r in ucat.requirements] == [
        ("steady_max_tracking_error", "X", 0.1), ("steady_max_tracking_error", "Y", 0.1)]
    # every study's sweep spec carries them (its report.md says P(fail) against them)
    assert all(s.spec.requirements == ucat.requirements for s in ucat.studies)


def test_the_worked_example_of_docs_sweep_md_is_a_valid_spec():
    import re
    import tomllib
    from pathlib import Path

    from mjdob.sweep import expand, spec_from_dict
    text = (Path(__file__).parents[1] / "docs" / "SWEEP.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    spec = spec_from_dict(tomllib.loads(block))
    assert len(expand(spec)) == 96 and [r.title for r in spec.requirements] == [
        "X within 2 eps", "Y within 2 eps"]
    # every key of the schema is documented
    from mjdob.requirements import FIELDS
    from mjdob.sweep import SPEC_FIELDS
    for k in SPEC_FIELDS:
        assert f"`{k}`" in text or f"`[{k}]`" in text or f"`[[{k}]]`" in text, k
    for k in FIELDS:
        assert f"`requirement.{k}`" in text, k
