"""AMB plant (Sec. 4.2, eq. (24)): the MuJoCo rotor + flux side model against eq. (24)
integrated by scipy, the touchdown bearings, the mass unbalance, the x4 guard of (25)."""
import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob import sim
from mjdob.errors import ConfigError
from mjdob.observers.base import NoEstimate
from mjdob.paths import model_path
from mjdob.plants import amb
from mjdob.registry import plant_kind



def scenario(name="amb-paper", *overrides):
    return mjdob.apply_overrides(mjdob.get_scenario(name), list(overrides))


@pytest.mark.parametrize("name", ["amb.xml", "scene.xml"])
def test_mjcf_compiles_and_steps_without_warnings(name):
    model = mujoco.MjModel.from_xml_path(str(model_path("amb", name)))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert np.all(data.warning.number == 0)
    assert model.nq == 2 and model.nv == 2          # x1 and the spin angle
    assert model.body("rotor").mass[0] == pytest.approx(2.5)
    assert model.jnt_range[model.joint("x1").id] == pytest.approx([-2e-4, 2e-4])


def test_parameters_are_table_3_and_the_reading_notes():
    p = amb.AMBParams()
    assert p.theta1 == pytest.approx(2.2857e8, rel=1e-4)
    assert p.theta2 == pytest.approx(-19.596, rel=1e-4)
    assert p.theta3 == pytest.approx(48990.8, rel=1e-5)
    # the paper's start x1(0) = 100 um is inside the 0.2 mm touchdown clearance
    assert abs(p.x0[0]) < p.clearance < p.s0


def test_plant_uses_the_scenario_physics_step_and_true_mass_split():
    sc = scenario("amb-unbalance", "dt_physics=2e-5")
    plant = sc.kind.plant(sc.true_params(), sc.dt_physics)
    assert plant.model.opt.timestep == 2e-5
    m_u = sc.params.unbalance_mass
    assert plant.model.body("rotor").mass[0] == pytest.approx(2.5 - m_u)
    assert plant.model.body("unbalance").mass[0] == pytest.approx(m_u)


def _nominal_closed_loop(sc):
    """Eq. (24) with nominal parameters integrated by solve_ivp (DOP853, tight tolerances)
    under the same sampled controller (25)-(26) without estimate, held over each period,
    and the same disturbance w(t) = 0.2 sin(4 pi t) as a continuous function of time."""
    parts = sim.build(sc)
    nom, ctrl, T = parts.nominal, parts.controller, sc.dt_control
    est = NoEstimate(np.zeros(1))

    def f(t, x, u):
        return nom.dynamics(x, u, np.array([0.2 * np.sin(4 * np.pi * t)]))

    x = np.array(sc.params.x0, float)
    xs = [x]
    ctrl.reset(0.0, x, est)
    for k in range(sc.n_ticks):
        u = ctrl.step(k * T, x, est).u
        sol = solve_ivp(f, (k * T, (k + 1) * T), x, args=(u,), method="DOP853", rtol=1e-10,
                        atol=[1e-13, 1e-11, 1e-13, 1e-13])
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


@pytest.fixture(scope="module")
def nominal_trajectory():
    return _nominal_closed_loop(scenario("amb-paper-nodob", "horizon=0.1"))


def test_mujoco_plant_agrees_with_eq_24_integrated_by_scipy(nominal_trajectory):
    """No mismatch: same control law evaluated identically on both, same disturbance,
    0.1 s: rotor position within 1 % of its peak (measured: ~2e-5 of the peak)."""
    res = mjdob.run(scenario("amb-paper-nodob", "horizon=0.1"))
    assert res.ok
    ref = nominal_trajectory
    peak = np.max(np.abs(ref[:, 0]))
    assert np.max(np.abs(res.x[:, 0] - ref[:, 0])) < 0.01 * peak
    assert np.max(np.abs(res.x[:, 3] - ref[:, 3])) < 0.01 * np.max(np.abs(ref[:, 3]))


def test_the_agreement_test_can_fail(nominal_trajectory):
    """A 10 % error in the true force constant is visible at the same tolerance."""
    res = mjdob.run(scenario("amb-paper-nodob", "horizon=0.1", "mismatch={kf=0.1}"))
    peak = np.max(np.abs(nominal_trajectory[:, 0]))
    assert np.max(np.abs(res.x[:, 0] - nominal_trajectory[:, 0])) > 0.01 * peak


def test_disturbance_is_recorded_in_newtons_and_as_w():
    res = mjdob.run(scenario("amb-paper", "horizon=0.05"))
    assert res.signals["d"].units == ("N",) and res.signals["w"].units == ("N",)
    np.testing.assert_allclose(res.d[:, 0], 0.2 * np.sin(4 * np.pi * res.t), atol=1e-12)
    np.testing.assert_array_equal(res.w, res.d)


def test_touchdown_is_counted_timed_and_the_run_continues():
    """Without the estimate a 2 N load displaces the rotor by 2 * 0.75 mm >> 0.2 mm: it
    lands on the touchdown bearing, which holds it within the clearance; the run goes on."""
    sc = scenario("amb-paper-nodob", "horizon=0.4",
                  'disturbances=[{kind="step", channel="force", time=0.1, value=2.0}]')
    res = mjdob.run(sc)
    assert res.ok and len(res.t) == sc.n_ticks + 1
    td = amb.touchdown_summary(res)
    assert td["count"] >= 1 and td["time"] > 0.1
    assert td["times"][0] > 0.1
    # held by the touchdown bearing: not further out than a micrometre past the clearance
    assert np.max(np.abs(res.x[:, 0])) < 2e-4 + 1e-6
    assert res.column("extra", "contact")[-1] == 1.0


def test_ode_engine_stops_at_the_clearance_too():
    sc = scenario("amb-paper-nodob", "horizon=0.3", 'params.engine="ode"', "dt_physics=1e-4",
                  'disturbances=[{kind="step", channel="force", time=0.1, value=2.0}]')
    res = mjdob.run(sc)
    assert res.ok and amb.touchdown_summary(res)["count"] >= 1
    assert np.max(np.abs(res.x[:, 0])) <= 2e-4


def test_unbalance_makes_the_papers_sine_through_the_physics():
    """amb-unbalance injects nothing; the 25 g unbalance spinning at 2 Hz pushes the rotor
    like the injected 0.2 sin(4 pi t) N of amb-paper: the no-estimate twins' rotor motion
    agrees, and the recorded w (from the spin state) is that sine."""
    spun = mjdob.run(scenario("amb-unbalance-nodob", "horizon=0.5"))
    pushed = mjdob.run(scenario("amb-paper-nodob", "horizon=0.5"))
    assert spun.ok and pushed.ok
    assert np.all(spun.d == 0)
    np.testing.assert_allclose(spun.w[:, 0], 0.2 * np.sin(4 * np.pi * spun.t), atol=2e-3)
    peak = np.max(np.abs(pushed.x[:, 0]))
    assert np.max(np.abs(spun.x[:, 0] - pushed.x[:, 0])) < 0.01 * peak
    rate = spun.column("extra", "spin_rate")
    np.testing.assert_allclose(rate, 4 * np.pi, rtol=1e-3)


def test_unbalance_force_oscillates_at_the_spin_frequency():
    sc = scenario("amb-unbalance", "horizon=1.0", "params.spin_speed=25.0",
                  "params.unbalance_radius=0.02")
    res = mjdob.run(sc)
    assert res.ok
    w = res.w[:, 0] - res.w[:, 0].mean()
    freq = np.fft.rfftfreq(len(w), res.t[1] - res.t[0])
    f_peak = freq[np.argmax(np.abs(np.fft.rfft(w)))]
    assert f_peak == pytest.approx(25.0 / (2 * np.pi), abs=1.0)
    assert np.max(np.abs(w)) == pytest.approx(sc.params.unbalance_mass * 0.02 * 25.0**2,
                                                rel=0.02)


def test_qpos_from_result_poses_the_recorded_state():
    res = mjdob.run(scenario("amb-unbalance", "horizon=0.05"))
    kind = plant_kind("amb")
    assert kind.scene == ("amb", "scene.xml")
    model = mujoco.MjModel.from_xml_path(str(model_path(*kind.scene)))
    qpos = kind.qpos_from_result(model, res.x[-1], res.extra[-1])
    assert qpos[model.joint("x1").qposadr[0]] == res.x[-1, 0]
    spin = res.column("extra", "spin")[-1]
    assert qpos[model.joint("spin").qposadr[0]] == spin
    assert spin == pytest.approx(amb.SPIN_ANGLE0 + 4 * np.pi * 0.05, abs=1e-3)


def test_x4_zero_at_start_is_a_config_error():
    with pytest.raises(ConfigError, match="x4"):
        mjdob.run(scenario("amb-paper", "horizon=0.01", "params.x0=[1e-4, 0, 0, 0]"))


def test_x4_crossing_zero_during_a_run_fails_cleanly():
    """A reference x4 = -1 mWb drives x4 through zero: a recorded failure, no inf/NaN."""
    res = mjdob.run(scenario("amb-paper", "horizon=0.2", "reference.x4=-1e-3"))
    assert res.status == "failed" and "x4" in res.failure
    assert len(res.t) > 1 and np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))


@pytest.mark.parametrize("override, field", [
    (["params.x0=[3e-4, 0, 0, 5e-4]"], "params.x0"),
    (["params.clearance=5e-4"], "params.clearance"),
    (['params.engine="fem"'], "params.engine"),
    (['params.engine="ode"', "params.spin_speed=10.0"], "params.engine"),
    (["controller.q1=[64000, 4800, -1]"], "controller.q1"),
    (["observer.order=1", "observer.poles=[-40]"], "observer.order"),
])
def test_bad_amb_settings_name_the_field(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        mjdob.run(scenario("amb-paper", "horizon=0.01", *override))


def test_same_scenario_same_result_bit_for_bit():
    sc = scenario("amb-unbalance", "horizon=0.02")
    a, b = mjdob.run(sc), mjdob.run(sc)
    for key in ("x", "u", "w", "w_hat", "extra"):
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key])
