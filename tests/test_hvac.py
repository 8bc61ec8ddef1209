"""HVAC, paper Sec. 4.1: plant accuracy, flatness maps, and the paper's claims (Fig. 1)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob.observers.base import Estimate
from mjdob.plants.hvac import HOUR, HVACModel, HVACParams, HVACPlant
from mjdob.sim import run


def radau_reference(p, x0, u, w, T):
    """Eq. (21) written out again here (not the code under test), solved by Radau."""
    def f(t, x):
        return [p.cp / p.C1 * (p.Ts - x[0]) * u + (x[1] - x[0]) / (p.C1 * p.R)
                + (p.To - x[0]) / (p.C1 * p.Ro) + w, (x[0] - x[1]) / (p.C2 * p.R)]
    sol = solve_ivp(f, (0, T), x0, method="Radau", rtol=1e-10, atol=1e-12)
    return sol.y[:, -1]


@pytest.mark.parametrize("x0, u, w", [((27.0, 27.0), 0.0, 30 / HOUR),
                                      ((22.0, 25.0), 5000 / HOUR, 80 / HOUR),
                                      ((18.0, 20.5), 900 / HOUR, -10 / HOUR)])
def test_plant_matches_radau_over_one_controller_tick(x0, u, w):
    p = HVACParams(x0=x0)
    for T, dt in ((0.1, 0.1), (60.0, 0.5)):
        plant = HVACPlant(p, dt)
        for _ in range(int(round(T / dt))):
            plant.step(np.array([u]), {"w": np.array([w])})
        assert np.max(np.abs(plant.state() - radau_reference(p, x0, u, w, T))) < 1e-6


def test_flatness_maps_invert_the_model():
    """flat_input gives an input for which the model's x2'' equals the asked v."""
    model = HVACModel(HVACParams())
    rng = np.random.default_rng(0)
    p = model.p
    for _ in range(20):
        x = np.array([rng.uniform(18, 30), rng.uniform(18, 30)])
        w = rng.uniform(-0.01, 0.03)
        v = rng.uniform(-1e-6, 1e-6)
        est = Estimate(w=np.array([w]))
        u = model.flat_input(x, np.array([v]), est)
        dx = model.dynamics(x, u, np.array([w]))
        ddy = (dx[0] - dx[1]) / (p.C2 * p.R)    # x2'' from eq. (21)
        assert ddy == pytest.approx(v, abs=1e-12)
        y, dy = model.flat_outputs(x, est)[0]
        assert y == x[1] and dy == pytest.approx(dx[1])


def test_short_run_tracks_the_start_of_the_reference(short):
    """First 2 h: max |x2 - x2_ref| measured 0.022 K with the estimate, 0.48 K with the
    no-estimate twin. Bound: measured + 50 % (0.033 K); the twin at least 10x worse."""
    res = run(short("hvac-paper", 7200.0))
    twin = run(short("hvac-paper-nodob", 7200.0))
    assert res.ok and twin.ok
    assert np.all(res.u >= 0) and np.all(res.u <= 5000 / HOUR)
    err = np.max(np.abs(res.z - res.y_ref))
    assert err < 1.5 * 0.022
    assert np.max(np.abs(twin.z - twin.y_ref)) > 10 * err


@pytest.mark.parametrize("engine", ["auto", "numpy"])
def test_upper_input_limit_clips_and_is_counted(short, engine):
    """A 300 K/h load needs ~1030 kg/h of supply air (measured); with u_max = 800 kg/h the
    input sits exactly at the upper limit for a while, flagged saturated there and only
    there, and never above; the lower limit 0 holds too."""
    u_max = 800.0 / HOUR
    # a 1-s control period (10 physics steps a tick): the clipping is per tick either way,
    # and the numpy engine's two 2-h runs take a tenth of the time
    sc = short("hvac-paper", 7200.0, f"params.u_max={u_max}", "dt_control=1.0",
               f'disturbances=[{{kind="constant", channel="w", value={300 / HOUR}}}]')
    res = run(sc, engine=engine)
    assert res.ok
    u, sat = res.u[:, 0], res.saturated[:, 0] > 0
    assert np.max(u) == u_max and np.min(u) >= 0.0
    at_top = u == u_max
    assert at_top.sum() >= 5
    np.testing.assert_array_equal(sat, at_top | (u == 0.0))
    assert HVACPlant(HVACParams(u_max=u_max), 0.1).input_high[0] == u_max
    assert HVACPlant(HVACParams(), 0.1).input_high[0] == 5000 / HOUR
    # the same run without the limit asks for more than u_max
    free = run(short("hvac-paper", 7200.0, "dt_control=1.0",
                     f'disturbances=[{{kind="constant", channel="w", value={300 / HOUR}}}]'),
               engine=engine)
    assert np.max(free.u) > 1.2 * u_max


@pytest.fixture(scope="module")
def paper_runs():
    return {n: run(mjdob.get_scenario(n)) for n in ("hvac-paper", "hvac-paper-nodob")}


def test_paper_claim_room_temperature_with_and_without_the_estimate(paper_runs):
    """Fig. 1: with the ESO estimate x1 stays within 0.5 K of 20 degC over the last 8 h;
    without it x1 is more than 2 K away."""
    for name, res in paper_runs.items():
        assert res.ok, (name, res.failure)
    last = paper_runs["hvac-paper"].t >= 16 * HOUR
    x1 = paper_runs["hvac-paper"].column("x", "x1")[last]
    x1_nodob = paper_runs["hvac-paper-nodob"].column("x", "x1")[last]
    assert np.max(np.abs(x1 - 20.0)) < 0.5
    assert np.min(np.abs(x1_nodob - 20.0)) > 2.0
    # measured (README): 0.031 K with, >= 3.78 K without; bounds: measured +- 50 %
    assert np.max(np.abs(x1 - 20.0)) < 1.5 * 0.031
    assert np.min(np.abs(x1_nodob - 20.0)) > 3.78 / 1.5


def test_paper_claim_estimate_follows_the_load(paper_runs):
    """Over the last 8 h the estimate stays within 10 K/h of the true load (the residual
    comes from the load's drift and the weak observability of x2)."""
    res = paper_runs["hvac-paper"]
    last = res.t >= 16 * HOUR
    err = np.abs(res.column("w_hat", "w") - res.column("w", "w"))[last] * HOUR
    assert np.max(err) < 10.0
    assert np.max(err) > 0.1  # a perfect estimate of a drifting load would be suspicious


def test_figure_is_written(paper_runs, tmp_path):
    from mjdob.viz.plots import hvac_figure
    path = hvac_figure(paper_runs["hvac-paper"], paper_runs["hvac-paper-nodob"],
                       tmp_path / "fig1.png")
    import matplotlib.image
    img = matplotlib.image.imread(path)
    assert img.shape[0] > 400 and img.shape[1] > 600
    assert np.std(img[..., :3]) > 0.05   # not a blank canvas


def test_building_control_period_diverges_and_is_reported_as_failed(short):
    """With 60-s physics steps the plant's own RK4 is unstable (h |lambda| > 2.785 for the
    room air's ~0.2 1/s at full flow; the loop itself holds at a 60-s period with 10-s
    physics steps, docs/SAMPLING.md): the run must come back failed with what was
    recorded, not with huge finite numbers."""
    res = run(short("hvac-paper", 6 * HOUR, "dt_control=60.0", "dt_physics=60.0"))
    assert res.status == "failed" and "diverged" in res.failure
    assert len(res.t) > 1 and np.all(np.abs(res.x) <= 200.0)


def _last8h_error(res):
    last = res.t >= 16 * HOUR
    return np.abs(res.column("x", "x1")[last] - 20.0)


def _mismatched(name, param, rel):
    # 1-s controller period: the loop holds to 10 s (a 0.1-s run differs by < 1 mK here),
    # so the 24-h sweep costs a tenth of the paper's 0.1 s.
    return run(mjdob.apply_overrides(mjdob.get_scenario(name), [
        f"mismatch.{param}={rel}", "dt_control=1.0", "dt_physics=1.0"]))


MISMATCH = [(p, r) for p in ("C1", "C2", "R", "Ro", "cp") for r in (-0.2, 0.2)]
FAST = [("R", 0.2), ("C2", -0.2)]


@pytest.mark.parametrize("param, rel", [
    pytest.param(p, r, marks=() if (p, r) in FAST else pytest.mark.slow) for p, r in MISMATCH])
def test_twenty_percent_model_error_with_the_estimate(param, rel):
    """A wrong parameter is partly a mismatched disturbance (it also acts on x2, where the
    ESO's w does not enter), so the 0.5 K of the nominal case is not kept: measured up to
    1.93 K (cp +20 %). With the estimate x1 stays within 2 K of 20 degC over the last 8 h,
    and on average closer than without the estimate (which may drift *through* 20 degC,
    so its minimum distance says nothing)."""
    res = _mismatched("hvac-paper", param, rel)
    nodob = _mismatched("hvac-paper-nodob", param, rel)
    assert res.ok and nodob.ok
    assert np.max(_last8h_error(res)) < 2.0
    assert np.mean(_last8h_error(res)) < np.mean(_last8h_error(nodob))


def test_the_designs_input_gain_in_closed_form():
    """HVACModel.input_gain / flat_input with controller.gain_scale and min_dT: the
    divisor is gain_scale cp/C1 min(Ts - x1, -min_dT), by hand; the defaults are the
    paper's cp/C1 (Ts - x1) bit for bit; u scales as 1 / gain_scale."""
    p = HVACParams()
    m = HVACModel(p)
    a = p.cp / p.C1
    assert m.input_gain(22.0) == a * (17.0 - 22.0)
    assert m.input_gain(18.0, 1.0, 2.0) == pytest.approx(-2.0 * a, rel=1e-15)   # active
    assert m.input_gain(22.0, 1.0, 2.0) == a * (17.0 - 22.0)                    # not
    assert m.input_gain(16.0, 1.5, 0.5) == pytest.approx(-0.75 * a, rel=1e-15)  # x1 < Ts
    x, v = np.array([21.0, 22.0]), np.array([1e-7])
    est = Estimate(np.array([0.02]), (), None)
    u1 = m.flat_input(x, v, est)
    assert np.array_equal(u1, m.flat_input(x, v, est, 1.0, 0.0))
    np.testing.assert_allclose(m.flat_input(x, v, est, 2.5, 0.0), u1 / 2.5, rtol=1e-14)
    # batched settings (a stacked controller): member by member
    X = np.array([[21.0, 22.0], [17.5, 22.0]])
    got = m.flat_input(X, np.full((2, 1), 1e-7), Estimate(np.full((2, 1), 0.02), (), None),
                       np.array([1.0, 2.0]), np.array([0.0, 1.0]))
    assert got[0, 0] == m.flat_input(X[0], v, est)[0]
    assert got[1, 0] == m.flat_input(X[1], v, est, 2.0, 1.0)[0]


@pytest.mark.parametrize("field, value, words", [
    ("gain_scale", "0.0", "controller.gain_scale: must be a finite number > 0, got 0.0"),
    ("min_dT", "-1.0", "controller.min_dT: must be a finite number >= 0 K, got -1.0")])
def test_bad_design_gain_is_refused_by_name(field, value, words):
    from mjdob.errors import ConfigError
    with pytest.raises(ConfigError) as err:
        mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), [f"controller.{field}={value}"])
    assert str(err.value) == words


def test_the_design_gain_runs_on_the_hand_kernel_and_the_composed_loop_says_why_not():
    """The paper's map (defaults) is the plain FeedbackLinearization, which both compiled
    loops run; with controller.gain_scale / min_dT the HVAC kernel runs it and the
    composed loop (whose flat map is the nominal one) names the controller it refuses."""
    from mjdob.kernels import composed
    from mjdob.kernels import hvac as K
    from mjdob.sim import build
    for over, want in (([], None), (["controller.gain_scale=1.5"],
                                    "the controller 'flatness' (HVACFlatness)")):
        sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), over)
        parts = build(sc)
        try:
            assert K.unsupported(parts, sc) is None
            assert composed.unsupported(parts, sc) == want
        finally:
            parts.plant.close()
