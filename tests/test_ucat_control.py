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
    """BDO k = 1, poles -5: the estimate follows w (mean over the run after the start) and
    part of its OU fluctuation. Measured RMS(w_hat - w) per channel (seed 0): 0.0059,
    0.0085, 0.0049 m/s^2 (rad/s^2); bound: measured + 30 %. Twins: the zero estimate
    (RMS of w: 0.019, 0.028, 0.013) and the best constant (std of w: 0.0082, 0.0124,
    0.0070) are worse: RMS(w) >= 2x and std(w) >= 1.2x the estimate's error (measured
    >= 2.5x and >= 1.39x)."""
    res = paper["continuous"]
    m = res.t > 5.0
    np.testing.assert_allclose(res.w_hat[m].mean(0), res.w[m].mean(0), atol=2e-3)
    rms = np.sqrt(np.mean((res.w_hat[m] - res.w[m]) ** 2, 0))
    assert np.all(rms < 1.3 * np.array([0.0059, 0.0085, 0.0049]))
    assert np.all(np.sqrt(np.mean(res.w[m] ** 2, 0)) > 2.0 * rms)
    assert np.all(np.std(res.w[m], 0) > 1.2 * rms)


def test_table5_far_fewer_events_with_the_estimate(paper):
    """Measured (seed 0): 8 continuous, 14 at events, 29 without (paper 15 / 20 / 64)."""
    n = {mode: paper[mode].metrics["n_events"] for mode in MODES}
    assert n["none"] >= 2.5 * n["continuous"]                 # paper: 64 vs 15
    assert n["continuous"] < n["events"] < n["none"]          # paper: 15 < 20 < 64
    for mode in MODES:
        assert n[mode] == np.count_nonzero(paper[mode].event) == len(paper[mode].event_times)


def _replay(res, t_to, use, w_seq):
    """A fresh event controller in mode ``use`` fed the recorded measurements and the
    estimates ``w_seq``, tick by tick up to ``t_to``: inputs, events, and the estimate it
    holds (``latched``) after each tick."""
    from mjdob.sim import build
    sc = mjdob.from_spec(res.spec)
    parts = build(sc)
    parts.plant.close()
    lo, hi = parts.plant.input_low, parts.plant.input_high
    c = parts.controller
    ctrl = EventFlatness(c.nominal, c.reference, c.K, c.eps, use, c.state_from)
    n = int(np.searchsorted(res.t, t_to))
    U, E, held = np.empty((n, res.u.shape[1])), np.zeros(n, bool), np.empty((n, 3))
    for k in range(n):
        e = est(w_seq[k])
        if k == 0:
            ctrl.reset(res.t[k], res.y[k], e)
        out = ctrl.step(res.t[k], res.y[k], e)
        U[k], E[k], held[k] = np.clip(out.u, lo, hi), out.event, ctrl.latched.w
    return U, E, held


def _held_at_events(w_hat, event):
    held = w_hat.copy()
    for k in range(1, len(held)):
        if not event[k]:
            held[k] = held[k - 1]
    return held


def test_estimate_modes_are_distinguishable(paper):
    """Each mode's recorded inputs (the compiled kernel's run) are reproduced, over the
    first 20 s, by the numpy controller in that mode fed the recorded estimates, and by
    nothing else:
      events     == continuous fed the estimate sampled and held at the event ticks;
                    the held estimate equals the latest one at every event tick and does
                    not move between them;
      events     != continuous fed the latest estimate, between events by >= 1 N
                    (measured 5.0 N over 60 s; a tenth of the ~10-N inputs);
      none       == continuous fed a zero estimate; != continuous fed the estimate.
    Kernel and numpy controller agree to 1e-12 N here (tolerance 1e-8 N)."""
    t_to, tol = 20.0, 1e-8
    r = paper["events"]
    ev = r.event[: int(np.searchsorted(r.t, t_to))] > 0
    n = len(ev)
    assert 3 <= ev.sum() < n // 50
    U, E, held = _replay(r, t_to, "events", r.w_hat)
    np.testing.assert_allclose(U, r.u[:n], atol=tol, rtol=0)
    np.testing.assert_array_equal(E, ev)
    np.testing.assert_array_equal(held[ev], r.w_hat[:n][ev])          # at events: latest
    between = ~ev
    between[0] = False
    np.testing.assert_array_equal(held[between], held[np.flatnonzero(between) - 1])
    U2, E2, _ = _replay(r, t_to, "continuous", _held_at_events(r.w_hat, r.event > 0))
    np.testing.assert_allclose(U2, r.u[:n], atol=tol, rtol=0)
    np.testing.assert_array_equal(E2, ev)
    U3, _, _ = _replay(r, t_to, "continuous", r.w_hat)
    assert np.max(np.abs(U3 - r.u[:n])[between]) > 1.0

    c = paper["continuous"]
    U4, _, held4 = _replay(c, t_to, "continuous", c.w_hat)
    np.testing.assert_allclose(U4, c.u[:n], atol=tol, rtol=0)
    np.testing.assert_array_equal(held4, 0 * held4)     # continuous holds nothing
    U5, _, _ = _replay(c, t_to, "events", c.w_hat)
    assert np.max(np.abs(U5 - c.u[:n])) > 1.0

    z = paper["none"]
    U6, E6, _ = _replay(z, t_to, "continuous", 0 * z.w_hat)
    np.testing.assert_allclose(U6, z.u[:n], atol=tol, rtol=0)
    np.testing.assert_array_equal(E6, z.event[:n] > 0)
    U7, _, _ = _replay(z, t_to, "none", z.w_hat)
    np.testing.assert_allclose(U7, z.u[:n], atol=tol, rtol=0)
    U8, _, _ = _replay(z, t_to, "continuous", z.w_hat)
    assert np.max(np.abs(U8 - z.u[:n])) > 1.0


def test_lower_tracking_error_with_the_estimate(paper):
    """After the 10-s approach (identical in all modes) the estimate cuts the error.
    Measured RMS (X, Y) error (seed 0): 0.0100 m continuous, 0.0159 m at events, 0.0364 m
    without; bounds: measured + 30 %, and the twin at least 2.5x (continuous, measured
    3.6x) and 1.8x (events, measured 2.3x) worse."""
    rms = {mode: np.sqrt(np.mean(pos_error(paper[mode], 10.0) ** 2)) for mode in MODES}
    assert rms["continuous"] < 1.3 * 0.0100 and rms["events"] < 1.3 * 0.0159
    assert rms["none"] > 2.5 * rms["continuous"]
    assert rms["none"] > 1.8 * rms["events"]
    assert rms["events"] > 1.2 * rms["continuous"]   # measured 1.6x: holding costs accuracy


def test_converges_to_the_circle(paper):
    """Mean (X, Y) distance over t >= 40 s, measured (seed 0): 0.0073 m continuous,
    0.0137 m at events, 0.0353 m without the estimate. Bounds: measured + 50 %; the
    no-estimate twin is at least 3x (continuous, measured 4.9x) and 1.8x (events,
    measured 2.6x) farther."""
    err = {mode: pos_error(paper[mode], 40.0).mean() for mode in MODES}
    assert err["continuous"] < 1.5 * 0.0073 and err["events"] < 1.5 * 0.0137
    assert err["none"] > 3.0 * err["continuous"]
    assert err["none"] > 1.8 * err["events"]


def test_same_seed_same_result_bit_for_bit():
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper-events"), ["horizon=5"])
    a, b = mjdob.run(sc), mjdob.run(sc)
    for k in ("x", "u", "w_hat", "event"):
        assert np.array_equal(a.arrays[k], b.arrays[k])


def test_feedback_linearization_baseline_tracks():
    """Mean (X, Y) error over 20-30 s, measured: 0.00044 m with the estimate, 0.0082 m
    with the no-estimate twin. Bound: measured x 2; the twin at least 8x worse
    (measured 19x)."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-flatness"), ["horizon=30"])
    res = mjdob.run(sc)
    twin = mjdob.run(mjdob.apply_overrides(sc, ["controller.use_estimate=none"]))
    assert res.ok and twin.ok
    err, err_twin = pos_error(res, 20.0).mean(), pos_error(twin, 20.0).mean()
    assert err < 2 * 0.00044
    assert err_twin > 8 * err


ROBUST = [(k, rel) for k in ("m11", "m22", "Xuu", "Yvv") for rel in (-0.2, 0.2)]


@pytest.mark.parametrize("name,rel", ROBUST)
def test_robust_to_20_percent_mismatch_with_the_estimate(name, rel):
    """Mean (X, Y) error over t >= 40 s, measured over the 8 cases: 0.0087-0.0153 m with
    the estimate; 0.020-0.058 m without (Yvv +20 %: the twin fails). Bound: 0.02 m (the
    worst measured + 30 %); the twin is at least 2x worse (measured 2.3-4.0x) or fails."""
    mm = total_mass_mismatch(UCATParams(), name, rel) if name.startswith("m") else {name: rel}
    sets = [f"mismatch.{k}={v}" for k, v in mm.items()]
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), sets)
    res = mjdob.run(sc)
    assert res.ok, res.failure
    err = pos_error(res, 40.0).mean()
    assert err < 0.02
    twin = mjdob.run(mjdob.apply_overrides(sc, ["controller.use_estimate=none"]))
    assert not twin.ok or pos_error(twin, 40.0).mean() > 2.0 * err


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
    # every number of the table from the runs, computed here
    from mjdob.scenarios.ucat import SETTLED
    rows = {line.split(",")[0].strip('"'): line.split(",") for line in csv[1:]}
    keys = csv[0].split(",")
    for name, res in zip(MODES.values(), paper.values()):
        row = dict(zip(keys, rows[name]))
        late = res.t >= SETTLED
        d = np.hypot(*(res.z - res.y_ref)[:, :2].T)
        T = res.spec["dt_control"]
        want = {"events": np.count_nonzero(res.event),
                "rms_pos_error_m": np.sqrt(np.mean(d ** 2)),
                "rms_pos_error_after_10s_m": np.sqrt(np.mean(d[late] ** 2)),
                "rms_psi_error_after_10s_rad": np.sqrt(np.mean((res.z - res.y_ref)[late, 2] ** 2)),
                "energy_force_N2s": T * np.sum(res.u[:, :2] ** 2),
                "energy_moment_after_10s_N2m2s": T * np.sum(res.u[late, 2] ** 2)}
        for key, value in want.items():
            assert float(row[key]) == pytest.approx(value, rel=1e-5), (name, key)
