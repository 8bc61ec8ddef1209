"""scripts/hvac_oracle.py: the full-cooling bound (no admissible input holds a draw whose
full-cooling x2 leaves the band) against the simulator's own plant and load, the
comparison principle it rests on, and a held run it must call holdable."""
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob.errors import ConfigError
from mjdob.requirements import Requirement

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import hvac_oracle as oracle  # noqa: E402

HOUR = 3600.0
X2 = Requirement("steady_max_tracking_error", 0.5, "x2", "last third")


def draw(*more, horizon=3 * HOUR):
    """hvac-paper with a few true parameters off (warm supply air: cooling is weak), its
    load step at 2 h instead of 12 h."""
    return mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), [
        f"horizon={horizon}", "disturbances.1.time=7200.0", "noise=[]", "mismatch.Ts=0.1",
        "mismatch.C2=-0.1",
        "mismatch.cp=0.05", "mismatch.To=0.03", *more])


def simulated_full_cooling(sc, dt):
    """x1, x2 at every tick of mjdob.run with u = u_max (a function controller), the
    simulator's RK4 and its load terms (held over each physics step)."""
    sc = mjdob.apply_overrides(sc, [f"dt_control={dt}", f"dt_physics={dt}", "record_period=0"])
    u_max = sc.params.u_max
    res = mjdob.run(sc, controller=lambda t, y, est, reference: [u_max])
    assert res.ok and np.all(res.u[:, 0] == u_max)
    return res.t, res.column("x", "x1"), res.column("x", "x2")


def test_full_cooling_matches_the_simulators_plant_and_load():
    """Two independent integrations of u = u_max: scipy LSODA at rtol 1e-10 on the
    oracle's load function, and the simulator (RK4, loads held per step, first order in
    dt). The tolerance is the simulator's own error estimate |x(dt) - x(2 dt)| (Richardson,
    first order: the error at dt is about that difference), doubled."""
    sc = draw()
    t, x1, x2 = simulated_full_cooling(sc, 2.0)
    _, x1_coarse, x2_coarse = simulated_full_cooling(sc, 4.0)
    got1, got2 = oracle.full_cooling(sc, t)
    # x1 after its first 10 min (the air's own time constant C1 R is ~20 s, where RK4 at
    # 4 s is coarse); x2 throughout
    after = t[::2][:len(x1_coarse)] >= 600.0
    tol1, tol = (2 * np.max(np.abs(x[::2][:len(c)][m] - c[m])) + 1e-9
                 for x, c, m in ((x1, x1_coarse, after), (x2, x2_coarse, slice(None))))
    assert 0 < tol < 1e-3 and 0 < tol1 < 1e-3
    assert np.max(np.abs(got2 - x2)) <= tol
    assert np.max(np.abs(got1 - x1)[t >= 600.0]) <= tol1
    # the test can fail: the load step at 2 h moves x2 by more than the tolerance
    late = t >= 2.5 * HOUR
    no_step = oracle.full_cooling(mjdob.apply_overrides(sc, ["disturbances.1.value=0.0"]),
                                  t[late])[1]
    assert np.min(np.abs(no_step - x2[late])) > 100 * tol


def test_no_admissible_input_gets_below_full_cooling():
    """The comparison principle the bound rests on: random inputs in [0, u_max]
    (piecewise constant, 10 min pieces) all leave x2 at or above the full-cooling x2,
    and the zone air stays above the supply air on the full-cooling run."""
    sc = draw()
    p = sc.true_params()
    w, _ = oracle.load_terms(sc)
    t = np.linspace(0.0, sc.horizon, 2001)
    low1, low2 = oracle.full_cooling(sc, t)
    assert np.min(low1) > p.Ts
    rng = np.random.default_rng(5)
    for _ in range(4):
        levels = rng.uniform(0.0, p.u_max, int(sc.horizon / 600) + 1)

        def rhs(s, x, levels=levels):
            u = levels[int(s // 600)]
            return [p.cp / p.C1 * (p.Ts - x[0]) * u + (x[1] - x[0]) / (p.C1 * p.R)
                    + (p.To - x[0]) / (p.C1 * p.Ro) + w(s), (x[0] - x[1]) / (p.C2 * p.R)]
        x2 = solve_ivp(rhs, (0, sc.horizon), list(p.x0), method="LSODA", rtol=1e-10,
                       atol=1e-10, t_eval=t, max_step=60.0).y[1]
        assert np.all(x2 >= low2 - 1e-6)
        assert np.max(x2 - low2) > 0.5   # a weaker input is measurably warmer


def test_a_held_run_is_holdable_and_warm_supply_air_is_not():
    """A run of the paper's design that holds the requirement cannot be called
    infeasible (the nominal plant); supply air 3.4 K warmer than believed (Ts + 20 %)
    with 20 % less flow capacity per kg (cp) is, by a wide margin."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["noise=[]"])
    held = mjdob.run(sc)
    assert held.metrics["steady_max_tracking_error"][0] <= 0.5
    assert oracle.bound(sc, X2)["excess"] < 0
    hot = mjdob.apply_overrides(sc, ["mismatch.Ts=0.2", "mismatch.cp=-0.2"])
    b = oracle.bound(hot, X2)
    assert b["excess"] > 0.5 and b["min_x1_minus_Ts"] > 0


def test_an_unknown_load_kind_is_refused_by_name():
    sc = mjdob.apply_overrides(draw(), [])
    spec = sc.to_dict()
    spec["disturbances"].append({"kind": "white", "channel": "w", "std": 0.001})
    from mjdob.scenario import from_spec
    with pytest.raises(ConfigError, match=r"^disturbances\.3\.kind: the oracle takes "
                                          r"constant, step, sine and ramp loads, got white$"):
        oracle.load_terms(from_spec(spec))
