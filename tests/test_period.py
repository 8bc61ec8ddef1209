"""HVAC at a building-control period, and the critical sample period h* (mjdob period).

Measured values (seed 0, dt_physics = 10 s; docs/SAMPLING.md): last 8 h max |x1 - 20|
  hvac-paper at 60 s (continuous design, predictive)    0.208 K at 60 s, 1.82 K at 90 s
  hvac-discrete-60s (current form, foh, z = e^{sT})      0.184 K at 60 s, 0.222 K at 90 s
The margins below sit between those values and the 0.5-K specification."""
from __future__ import annotations

import numpy as np
import pytest

import mjdob
from mjdob import sampling
from mjdob.cli import main
from mjdob.plants.hvac import HOUR


def last8h(res):
    return sampling.spec_of("hvac").value(res)


#: hvac-paper at a 60-s period with the plant at 10-s RK4 steps: the continuous design
PAPER60 = ["dt_control=60.0", "dt_physics=10.0", "record_period=60.0"]


def scenario(name):
    sc = mjdob.get_scenario("hvac-paper" if name == "hvac-paper-60s" else name)
    return mjdob.apply_overrides(sc, PAPER60) if name == "hvac-paper-60s" else sc


def at(name, *sets):
    return mjdob.run(mjdob.apply_overrides(scenario(name), list(sets)))


def test_hvac_discrete_design_holds_the_spec_at_60s():
    res = at("hvac-discrete-60s")
    assert res.ok and res.spec["dt_control"] == 60.0
    assert last8h(res) < 0.25          # measured 0.184 K; the spec is 0.5 K


def test_at_90s_the_continuous_design_loses_the_spec_and_the_discrete_one_holds():
    """Beyond 60 s (h* = 60 s, fails at 70 s) the continuous design settles into a
    saturating limit cycle (1.82 K at 90 s; its linearization's spectral radius is 2.05);
    the discrete design still holds (0.222 K)."""
    cont = at("hvac-paper-60s", "dt_control=90.0", "record_period=90.0")
    disc = at("hvac-discrete-60s", "dt_control=90.0", "record_period=90.0")
    assert cont.ok and disc.ok
    assert last8h(cont) > 1.2           # measured 1.82 K
    assert last8h(disc) < 0.3           # measured 0.222 K


def test_the_continuous_design_itself_holds_at_60s_when_the_plant_is_integrated_finely():
    """The 'diverges beyond 10 s' of hvac-paper came from dt_physics = dt_control: the
    plant's own RK4 step is unstable beyond 2.785/|lambda| ~ 14 s. With the plant at 10-s
    steps the continuous design holds at 60 s (0.208 K); at 60-s plant steps both designs
    diverge, whatever the observer."""
    res = at("hvac-paper-60s")
    assert res.ok and 0.15 < last8h(res) < 0.3
    for name in ("hvac-paper-60s", "hvac-discrete-60s"):
        bad = at(name, "dt_physics=60.0")
        assert bad.status == "failed" and "diverged" in bad.failure


def test_linearization_predicts_where_each_form_goes_unstable():
    """Spectral radius of the discrete-time linearized nominal loop: the predictive form
    crosses 1 between 60 and 70 s (0.992 -> 1.46), current + zoh between 50 and 60 s
    (0.991 -> 1.23) -- the periods where the nonlinear runs lose the spec -- and current +
    foh stays below 1 at 240 s."""
    sc = scenario("hvac-paper-60s")
    w = np.array([80.0 / HOUR])   # the operating load at the end of the day
    cases = [("predictive", "", 6, 7), ("current", "zoh", 5, 6), ("current", "foh", 24, None)]
    for form, hold, k_ok, k_bad in cases:
        s2 = mjdob.apply_overrides(sc, [f"observer.form='{form}'", f"observer.hold='{hold}'"])
        S0 = sampling.ClosedLoopMap(s2, 1).start(w, sc.horizon)
        assert sampling.spectral_radius(s2, k_ok, S0, w, sc.horizon) < 0.995, form
        if k_bad is not None:
            assert sampling.spectral_radius(s2, k_bad, S0, w, sc.horizon) > 1.1, form


def test_period_command_writes_a_table(tmp_path, capsys):
    out = tmp_path / "p.md"
    assert main(["period", "hvac-discrete-60s", "--forms", "current:foh", "--k-max", "3",
                 "--quiet", "--out", str(out)]) == 0
    text = out.read_text()
    assert "| current | foh | >= 30 s | >= 30 s |" in text
    assert text in capsys.readouterr().out


def test_period_refuses_a_plant_without_a_spec():
    from mjdob.errors import ConfigError
    with pytest.raises(ConfigError, match="no sampling specification"):
        sampling.spec_of("pendulum")


@pytest.mark.slow
def test_hvac_measured_and_predicted_h_star():
    """The HVAC rows of docs/SAMPLING.md (10-s resolution)."""
    sc = scenario("hvac-paper-60s")
    rows = {(r["form"], r["hold"]): r for r in sampling.period_table(
        sc, forms=("predictive", "current:zoh", "current:foh"), k_max=48)}
    p, z, f = rows["predictive", "midpoint"], rows["current", "zoh"], rows["current", "foh"]
    assert (p["measured"]["h_star"], p["measured"]["first_fail"]) == (60.0, 70.0)
    assert (p["predicted"]["h_star"], p["predicted"]["first_fail"]) == (60.0, 70.0)
    assert (z["measured"]["h_star"], z["predicted"]["h_star"]) == (50.0, 50.0)
    assert f["measured"]["h_star"] == 230.0 and f["predicted"]["first_fail"] is None
    # beyond 510 s the mapped poles (|z| ~ 1e-4) cannot be placed accurately: reported
    cur = mjdob.apply_overrides(sc, ["observer.form='current'", "observer.hold='foh'"])
    pred = sampling.predicted_h_star(cur, 60, np.array([80.0 / HOUR]))
    assert (pred["h_star"], pred["first_fail"], pred["not_designable"]) == (510.0, 520.0, True)


@pytest.mark.parametrize("name, k_ok, k_bad", [
    ("amb-paper", 68, 69),     # 0.68 ms: 18.9 um; 0.69 ms: 21.7 um (bound 20 um)
    ("ucat-paper", 135, 136),  # 0.270 s: < 0.1 m; 0.272 s: > 0.1 m
])
def test_amb_and_ucat_measured_h_star_boundaries(name, k_ok, k_bad):
    """The two periods either side of the measured h* of docs/SAMPLING.md (predictive)."""
    sc = mjdob.get_scenario(name)
    ok, v_ok, _ = sampling.measure(sc, k_ok)
    bad, v_bad, _ = sampling.measure(sc, k_bad)
    assert ok and not bad, (v_ok, v_bad)


@pytest.mark.slow
def test_amb_linearization_crosses_one_between_075_and_076_ms():
    sc = mjdob.get_scenario("amb-paper")
    w = sampling.operating_disturbance(sc, 5)
    pred = sampling.predicted_h_star(sc, 100, w, k_min=5)
    assert (pred["h_star"], pred["first_fail"]) == (0.00075, 0.00076)
