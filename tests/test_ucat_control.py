"""U-CAT closed loop: flatness maps, event-based controller (19)-(20), BDO, and the paper's
Table 5 claims; the +-20 % mismatch robustness check."""
import math

import numpy as np
import pytest

import mjdob
from mjdob.controllers.event import EventFlatness, fit_plan, plan_derivatives
from mjdob.observers.base import Estimate
from mjdob.plants.ucat import UCATModel, UCATParams, total_mass_mismatch
from mjdob.references import Circle, CircleParams

NOM = UCATModel(UCATParams())
MODES = {"continuous": "ucat-paper", "events": "ucat-paper-events", "none": "ucat-paper-nodob"}


def est(w=(0.0, 0.0, 0.0)):
    return Estimate(np.asarray(w, float))


def test_flatness_maps_invert_each_other(rng):
    for _ in range(20):
        x = rng.normal(size=6)
        u = rng.normal(scale=20, size=3)
        e = est(rng.normal(scale=0.1, size=3))
        np.testing.assert_allclose(NOM.flat_state(NOM.flat_outputs(x, e), e), x, atol=1e-12)
        v = NOM.flat_rates(x, u, e)
        np.testing.assert_allclose(NOM.flat_input(x, v, e), u, rtol=1e-10, atol=1e-9)


def test_flat_rates_are_second_derivatives_of_eq28(rng):
    """(X'', Y'', psi'') from the map equal finite differences of eq. (28) itself."""
    x, u, w = rng.normal(size=6), rng.normal(scale=10, size=3), rng.normal(scale=0.1, size=3)
    h = 1e-6
    f = NOM.dynamics(x, u, w)
    f2 = NOM.dynamics(x + h * f, u, w)
    num = (f2 - f) / h
    np.testing.assert_allclose(NOM.flat_rates(x, u, est(w)), num[[0, 2, 4]], rtol=1e-4, atol=1e-5)


def test_plan_polynomial_matches_initial_derivatives():
    e = np.array([0.3, -1.2, 4.0])
    a = fit_plan(e, 2.0)
    np.testing.assert_allclose(plan_derivatives(a, 2.0, 0.0, 2), e, atol=1e-12)
    # and it decays: p(s) e^{-K s} -> 0
    assert abs(plan_derivatives(a, 2.0, 20.0, 0)[0]) < 1e-12


def test_circle_reference_derivatives():
    ref = Circle(CircleParams())
    R = ref.derivatives(0.0, 2)
    np.testing.assert_allclose(R[0], (-math.sqrt(2), math.sqrt(2), 0.0), atol=1e-12)
    h = 1e-5
    for t in (0.5, 3.0, 12.0):
        num = (ref.derivatives(t + h, 0)[0] - ref.derivatives(t - h, 0)[0]) / (2 * h)
        np.testing.assert_allclose(ref.derivatives(t, 1)[1], num, atol=1e-7)
    assert ref(20.0)[2] == pytest.approx(math.pi / 2)


def test_event_controller_keeps_input_continuous_at_events():
    """Replanning at an event reproduces the input applied just before it (eq. (20))."""
    ref = Circle(CircleParams())
    for use in ("none", "continuous", "events"):
        ctrl = EventFlatness(NOM, ref, (2.0, 2.0, 2.0), 0.05, use)
        x0 = np.array([-4.0, 0, 4.0, 0, 0, 0])
        ctrl.reset(0.0, x0, est())
        u_before = ctrl.step(0.01, x0, est((0.01, -0.02, 0.005))).u
        x_far = x0 + np.array([0.3, 0.1, -0.2, 0.05, 0.1, 0.02])   # forces an event
        out = ctrl.step(0.02, x_far, est((0.02, -0.01, 0.0)))
        assert out.event
        np.testing.assert_allclose(out.u, u_before, rtol=1e-9, atol=1e-9)
        # right after the replanning the plan passes through the measurement
        plan = ctrl.planned(0.02, 1)
        ys = NOM.flat_outputs(x_far, est())
        for i in range(3):
            np.testing.assert_allclose(plan[i][:2], ys[i], atol=1e-12)


def test_event_controller_rejects_bad_settings():
    ref = Circle(CircleParams())
    with pytest.raises(mjdob.ConfigError, match="use_estimate"):
        EventFlatness(NOM, ref, 2.0, 0.05, "always")
    with pytest.raises(mjdob.ConfigError, match="K"):
        EventFlatness(NOM, ref, (2.0, -1.0, 2.0), 0.05, "none")
    with pytest.raises(mjdob.ConfigError, match="eps"):
        EventFlatness(NOM, ref, 2.0, 0.0, "none")


@pytest.fixture(scope="module")
def paper():
    """The three Table 5 scenarios at full length (60 s, ~2 s each)."""
    return {mode: mjdob.run(mjdob.get_scenario(name)) for mode, name in MODES.items()}


def pos_error(res, t_from):
    e = res.z - res.y_ref
    m = res.t >= t_from
    return np.hypot(e[m, 0], e[m, 1])


def test_paper_runs_are_complete_and_record_events(paper):
    for mode, res in paper.items():
        assert res.ok, res.failure
        assert res.t[-1] == pytest.approx(60.0)
        assert len(res.event_times) == res.metrics["n_events"] > 0
        assert res.w_hat.shape[1] == 3          # the BDO runs in every mode


def test_bdo_estimates_the_mean_disturbance(paper):
    """BDO k = 1, poles -5: the estimate follows w (mean over the run after the start)."""
    res = paper["continuous"]
    m = res.t > 5.0
    np.testing.assert_allclose(res.w_hat[m].mean(0), res.w[m].mean(0), atol=2e-3)
    assert np.all(np.sqrt(np.mean((res.w_hat[m] - res.w[m]) ** 2, 0)) < 0.02)


def test_table5_far_fewer_events_with_the_estimate(paper):
    n = {mode: paper[mode].metrics["n_events"] for mode in MODES}
    assert n["none"] >= 2.5 * n["continuous"]                 # paper: 64 vs 15
    assert n["continuous"] <= n["events"] <= n["none"]        # paper: 15 <= 20 <= 64


def test_lower_tracking_error_with_the_estimate(paper):
    """After the 10-s approach (identical in all modes) the estimate halves the error."""
    rms = {mode: np.sqrt(np.mean(pos_error(paper[mode], 10.0) ** 2)) for mode in MODES}
    assert rms["continuous"] < 0.5 * rms["none"]
    assert rms["events"] < rms["none"]


def test_converges_to_the_circle(paper):
    for mode in ("continuous", "events"):
        assert pos_error(paper[mode], 40.0).mean() < 0.05


def test_same_seed_same_result_bit_for_bit():
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper-events"), ["horizon=5"])
    a, b = mjdob.run(sc), mjdob.run(sc)
    for k in ("x", "u", "w_hat", "event"):
        assert np.array_equal(a.arrays[k], b.arrays[k])


def test_feedback_linearization_baseline_tracks():
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-flatness"), ["horizon=30"])
    res = mjdob.run(sc)
    assert res.ok and pos_error(res, 20.0).mean() < 0.01


ROBUST = [(k, rel) for k in ("m11", "m22", "Xuu", "Yvv") for rel in (-0.2, 0.2)]


@pytest.mark.parametrize("name,rel", ROBUST)
def test_robust_to_20_percent_mismatch_with_the_estimate(name, rel):
    mm = total_mass_mismatch(UCATParams(), name, rel) if name.startswith("m") else {name: rel}
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"),
                               [f"mismatch.{k}={v}" for k, v in mm.items()])
    res = mjdob.run(sc)
    assert res.ok, res.failure
    assert pos_error(res, 40.0).mean() < 0.1


def test_table5_and_figures_are_written(paper, tmp_path):
    from mjdob.scenarios import reports
    results = {MODES[mode]: res for mode, res in paper.items()}
    written = []
    for rep in reports():
        if rep.name in ("table5-ucat", "fig3-4-ucat"):
            written += rep.make(results, tmp_path)
    names = sorted(p.name for p in written)
    assert names == ["fig3_ucat.png", "fig4_ucat.png", "table5_ucat.csv", "table5_ucat.md"]
    csv = (tmp_path / "table5_ucat.csv").read_text().splitlines()
    assert len(csv) == 4 and "paper_events" in csv[0]
    md = (tmp_path / "table5_ucat.md").read_text()
    for name, res in zip(MODES.values(), paper.values()):
        assert f"`{name}`) | {res.metrics['n_events']} |" in md
    assert "| 64 |" in md and "| 15 |" in md and "| 20 |" in md
