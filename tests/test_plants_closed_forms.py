"""The plant modules against values the code did not produce.

- nominal models: eqs. (21), (22), (24)-(26), (28) and the flatness maps (13)/(14),
  (16)/(17) written out in this file (the U-CAT maps checked through eq. (28) and the
  kinematics of the rotation, the AMB input (25) through eq. (24) differentiated by hand);
- the Python plants stepped directly (the compiled kernels replace them in ``mjdob.run``):
  the AMB MuJoCo rotor and the ``ode`` engine against scipy's Radau on eq. (24), the
  unbalance force against a finite difference of the unbalance mass's position computed
  by MuJoCo, the touchdown bearing's clamp and counters step by step, U-CAT's reset
  state and divergence bounds;
- model loading outside the shared-model cache (a fresh key), and the refusals of
  modified MJCF files (fluid model on, centre of mass off the joints, an extra joint);
- every parameter check at its bound (the bound itself accepted or refused as documented)
  with the message word for word.
"""
import math
import re
from collections import OrderedDict
from dataclasses import replace
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob import sim
from mjdob.errors import ConfigError, PlantFailure
from mjdob.paths import model_path
from mjdob.plants import amb, hvac, ucat
from mjdob.signals import Estimate


def refused(name, overrides, message):
    """``message`` is the whole one-line refusal of the scenario with ``overrides``."""
    with pytest.raises(ConfigError) as err:
        mjdob.apply_overrides(mjdob.get_scenario(name), overrides)
    assert str(err.value) == message


def built_refusal(name, overrides, message):
    """As :func:`refused`, for a check made when the run is built."""
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), overrides)
    with pytest.raises(ConfigError) as err:
        sim.build(sc)
    assert str(err.value) == message


# ================================================================ HVAC, eqs. (21)-(22)

HP = hvac.HVACParams()


def hvac_rhs(p, x, u, w):
    """Eq. (21) written out."""
    x1, x2 = x
    return np.array([p.cp / p.C1 * (p.Ts - x1) * u + (x2 - x1) / (p.C1 * p.R)
                     + (p.To - x1) / (p.C1 * p.Ro) + w, (x1 - x2) / (p.C2 * p.R)])


@pytest.mark.parametrize("name", ["cp", "C1", "C2", "R", "Ro", "u_max"])
def test_hvac_parameters_must_be_positive(name):
    refused("hvac-paper", [f"params.{name}=0"], f"params.{name}: must be > 0, got 0.0")


def test_hvac_load_enters_the_room_air_equation():
    model = hvac.HVACModel(HP)
    assert model.g2.tolist() == [[1.0], [0.0]]
    x, u, w = np.array([24.0, 25.5]), np.array([0.4]), np.array([0.003])
    np.testing.assert_allclose(model.dynamics(x, u, w), hvac_rhs(HP, x, 0.4, 0.003),
                               rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(model.dynamics(x, u, w) - model.dynamics(x, u, 0 * w),
                               model.g2 @ w, rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_hvac_extended_system_is_eq22_with_the_load_chained(order):
    """x_bar = (x1, x2, w, w', ...): x1' = a11 x1 + a12 x2 + w + g(y, u), x2' = (x1 - x2)
    / (C2 R), w^(i)' = w^(i+1), the last derivative constant; y = x1."""
    p = replace(HP, Ts=16.0, To=29.0)
    es = hvac.HVACModel(p).extended_system(order)
    N = 2 + order
    A = np.zeros((N, N))
    A[0, :3] = (-1 / (p.C1 * p.R) - 1 / (p.C1 * p.Ro), 1 / (p.C1 * p.R), 1.0)
    A[1, :2] = (1 / (p.C2 * p.R), -1 / (p.C2 * p.R))
    for i in range(2, N - 1):
        A[i, i + 1] = 1.0
    np.testing.assert_allclose(es.A, A, rtol=1e-14, atol=0)
    assert es.C.tolist() == [[1.0] + [0.0] * (N - 1)]
    y, u = np.array([22.0]), np.array([0.3])
    g = np.zeros(N)
    g[0] = p.cp / p.C1 * (p.Ts - 22.0) * 0.3 + p.To / (p.C1 * p.Ro)
    np.testing.assert_allclose(es.g(y, u), g, rtol=1e-14, atol=0)
    # the extended system reproduces eq. (21) for a constant load
    xbar = np.array([22.0, 23.5, 0.004] + [0.0] * (order - 1))
    np.testing.assert_allclose((es.A @ xbar + es.g(y, u))[:2],
                               hvac_rhs(p, xbar[:2], 0.3, 0.004), rtol=1e-12, atol=1e-18)
    assert (es.n, es.rho, es.order) == (2, 1, order)
    want_labels = ("x1", "x2", "w", "w'", "w''")[:N]
    want_units = ("degC", "degC", "K/s", "K/s^2", "K/s^3")[:N]
    assert es.signals.labels == want_labels and es.signals.units == want_units


def test_hvac_extended_system_defaults_to_order_1():
    assert hvac.HVACModel(HP).extended_system().A.shape == (3, 3)


@pytest.mark.parametrize("batch", [False, True])
def test_hvac_flat_input_at_the_supply_temperature_keeps_a_negative_divisor(batch):
    """At x1 = Ts the supply air has no effect: the divisor is -1e-9 (the actuator limits
    then decide), so u = -(x1'_wanted - rest) * 1e9."""
    model, v, w = hvac.HVACModel(HP), 2e-8, 0.001
    x = np.array([HP.Ts, 19.0])
    dy = (x[0] - x[1]) / (HP.C2 * HP.R)
    rest = (x[1] - x[0]) / (HP.C1 * HP.R) + (HP.To - x[0]) / (HP.C1 * HP.Ro) + w
    want = (HP.C2 * HP.R * v + dy - rest) / -1e-9
    if batch:
        xs = np.array([x, [20.0, 21.0]])
        u = model.flat_input(xs, np.array([[v], [v]]), Estimate(np.array([[w], [w]])))
        assert u[0, 0] == pytest.approx(want, rel=1e-12)
        assert np.isfinite(u[1, 0]) and u[1, 0] != pytest.approx(want, rel=0.1)
    else:
        u = model.flat_input(x, np.array([v]), Estimate(np.array([w])))
        assert u[0] == pytest.approx(want, rel=1e-12)


def test_hvac_plant_time_counts_its_steps():
    plant = hvac.HVACPlant(HP, 0.5)
    for _ in range(3):
        plant.step(np.array([0.1]), {"w": np.array([0.0])})
    assert plant.time == 1.5


def test_hvac_controller_and_reference_settings():
    refused("hvac-paper", ["controller.poles=[-1e-3, -1e-3, -1e-3]"],
            "controller.poles: y = x2 has relative degree 2, so 2 poles are needed, got 3")
    refused("hvac-paper", ["reference.duration=0"], "reference.duration: must be > 0 s, got 0.0")
    mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["reference.duration=0.5"])
    built_refusal("hvac-paper", ["controller.poles=[1e-3, -1e-3]"],
                  "controller.poles: every pole must have a negative real part (a stable "
                  "error system), got [0.001, -0.001]")
    built_refusal("hvac-paper", ['observer={type="bdo", poles=[-0.01]}'],
                  "observer.type: the HVAC flatness controller needs the ESO ('eso'): x2 is not "
                  "measured and is taken from the ESO's state estimate; use "
                  "controller.use_estimate = 'none' to ignore the load estimate")


# ================================================================ AMB, eqs. (24)-(26)

AP = amb.AMBParams()


def amb_rhs(p, x, u, w):
    """Eq. (24) written out, with th1..th3 from Table 3's symbols."""
    th1 = p.kf / (p.mu0 * p.m * p.A)
    th2 = -2 * p.s0 * p.R / (p.mu0 * p.N ** 2 * p.A)
    th3 = 2 * p.R / (p.mu0 * p.N ** 2 * p.A)
    x1, x2, x3, x4 = x
    return np.array([x2, th1 * x3 * x4 + w / p.m, u[0] / p.N + th2 * x3 + th3 * x1 * x4,
                     u[1] / p.N + th2 * x4 + th3 * x1 * x3])


@pytest.mark.parametrize("name", ["s0", "m", "R", "N", "mu0", "A", "kf", "clearance",
                                  "unbalance_radius"])
def test_amb_parameters_must_be_positive(name):
    refused("amb-paper", [f"params.{name}=0"], f"params.{name}: must be > 0, got 0.0")


def test_amb_parameter_bounds_and_words():
    refused("amb-paper", ["params.clearance=4e-4"], "params.clearance: the touchdown clearance "
            "must be smaller than the air gap s0 = 0.0004 m, got 0.0004 m")
    mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), ["params.x0=[2e-4, 0, 0, 5e-4]"])
    refused("amb-paper", ["params.x0=[-2.5e-4, 7.0, 0, 5e-4]"], "params.x0: x1(0) = -0.00025 m "
            "is outside the touchdown clearance +-0.0002 m")
    refused("amb-paper", ["params.unbalance_mass=2.5"],
            "params.unbalance_mass: must be in [0, m = 2.5) kg, got 2.5")
    refused("amb-paper", ['params.engine="fem"'],
            "params.engine: unknown value 'fem'; allowed: mujoco, ode")
    refused("amb-paper", ['params.engine="ode"', "params.unbalance_mass=0.5"],
            "params.engine: the mass unbalance and spin need the rigid rotor of engine = "
            "'mujoco'; 'ode' is eq. (24) alone")


def test_amb_model_is_eq24_and_its_flat_outputs_eq26():
    model = amb.AMBModel(AP)
    assert model.g2.tolist() == [[0.0], [1.0 / AP.m], [0.0], [0.0]]
    x, u, w = np.array([5e-5, 1e-3, 2e-4, 6e-4]), np.array([1.5, -0.7]), 0.3
    np.testing.assert_allclose(model.dynamics(x, u, np.array([w])), amb_rhs(AP, x, u, w),
                               rtol=1e-13, atol=0)
    th1 = AP.kf / (AP.mu0 * AP.m * AP.A)
    y1, y2 = model.flat_outputs(x, Estimate(np.array([w])))
    np.testing.assert_allclose(y1, [x[0], x[1], th1 * x[2] * x[3] + w / AP.m], rtol=1e-14)
    assert y2.tolist() == [x[3]]


@pytest.mark.parametrize("w_dot", [None, 40.0])
def test_amb_flat_input_makes_eq24_give_the_asked_derivatives(w_dot):
    """With u = (25): y1''' = d/dt (th1 x3 x4 + w / m) = th1 (x3' x4 + x3 x4') + w' / m
    equals v1 and y2' = x4' equals v2, x3', x4' from eq. (24)."""
    model = amb.AMBModel(AP)
    th1 = AP.kf / (AP.mu0 * AP.m * AP.A)
    x, v, w = np.array([5e-5, 1e-3, 2e-4, 6e-4]), np.array([3.0, -0.02]), 0.3
    est = Estimate(np.array([w]), () if w_dot is None else (np.array([w_dot]),))
    u = model.flat_input(x, v, est)
    dx = amb_rhs(AP, x, u, w)
    jerk = th1 * (dx[2] * x[3] + x[2] * dx[3]) + (w_dot or 0.0) / AP.m
    assert jerk == pytest.approx(v[0], rel=1e-9)
    assert dx[3] == pytest.approx(v[1], rel=1e-9)


OPEN = dict(x0=(5e-5, 1e-3, 2e-6, 5e-4), u=(0.1, 0.3), w=2.0, T=5e-3)


def radau_eq24(p, x0, u, w, T, n):
    sol = solve_ivp(lambda t, x: amb_rhs(p, x, u, w), (0, T), x0, method="Radau",
                    t_eval=np.linspace(0, T, n + 1), rtol=1e-11, atol=1e-16)
    return sol.y.T


def run_open_loop(plant, u, w, n):
    xs = [plant.state()]
    for _ in range(n):
        plant.step(np.array(u), {"force": np.array([w])})
        xs.append(plant.state())
    return np.array(xs)


@pytest.mark.parametrize("engine, dt, tol", [("mujoco", 1e-5, 2e-3), ("ode", 1e-4, 2e-9)])
def test_amb_plants_agree_with_eq24_in_open_loop(engine, dt, tol):
    """Held inputs and a held 2 N force for 5 ms from a state where every term of eq. (24)
    matters (x1, x2, x3 != 0): each state within ``tol`` of its range. Measured (worst
    state, x1): MuJoCo's semi-implicit Euler at 1e-5 s 1.15e-3, RK4 at 1e-4 s 1.03e-9;
    ``tol`` is that plus 75 % / 95 %. A wrong term moves x3 or x1 by > 10 % of its range."""
    p = replace(AP, x0=OPEN["x0"], engine=engine)
    n = int(round(OPEN["T"] / dt))
    plant = amb.build_plant(p, dt)
    assert type(plant) is (amb.AMBPlant if engine == "mujoco" else amb.AMBODEPlant)
    got = run_open_loop(plant, OPEN["u"], OPEN["w"], n)
    want = radau_eq24(p, np.array(OPEN["x0"]), OPEN["u"], OPEN["w"], OPEN["T"], n)
    span = np.ptp(want, axis=0) + np.abs(want).max(axis=0) * 1e-3
    assert np.max(np.abs(got - want) / span) < tol
    assert plant.time == pytest.approx(OPEN["T"])
    if engine == "mujoco":   # the force enters at the rotor's centre of mass, world x
        rotor = plant.model.body("rotor").id
        assert plant.data.xfrc_applied[rotor].tolist() == [OPEN["w"], 0, 0, 0, 0, 0]
        assert not np.any(np.delete(plant.data.xfrc_applied, rotor, axis=0))
    assert np.array_equal(plant.controlled(), got[-1][[0, 3]])
    assert np.array_equal(plant.measure(), got[-1])
    extras = plant.extras()
    assert list(extras) == list(amb.EXTRA.labels)
    F = AP.kf * got[-1][2] * got[-1][3] / (AP.mu0 * AP.A)
    if engine == "mujoco":
        # the force written in the last step is the one of the flux at that step's start
        F = AP.kf * got[-2][2] * got[-2][3] / (AP.mu0 * AP.A)
    assert extras["F_mag"] == pytest.approx(F, rel=1e-9)
    assert (extras["contact"], extras["touchdowns"], extras["touchdown_time"]) == (0.0, 0.0, 0.0)
    assert plant.nominal_disturbance({"force": np.array([0.7])}).tolist() == [0.7]
    plant.reset()
    np.testing.assert_allclose(plant.state(), OPEN["x0"], rtol=1e-12, atol=0)
    assert plant.time == 0.0
    assert plant.extras()["F_mag"] == pytest.approx(AP.kf * 2e-6 * 5e-4 / (AP.mu0 * AP.A),
                                                    rel=1e-12)


def test_ode_plant_state_is_float_from_integer_settings():
    plant = amb.AMBODEPlant(replace(AP, x0=(0, 0, 0, 1), engine="ode"), 1e-4)
    assert plant.state().dtype == float and plant.state().tolist() == [0.0, 0.0, 0.0, 1.0]
    e = plant.extras()
    assert e["spin"] == amb.SPIN_ANGLE0 and e["spin_rate"] == 0.0


@pytest.mark.parametrize("engine", ["mujoco", "ode"])
def test_touchdowns_are_counted_once_per_landing_and_timed_per_step(engine):
    """From x1 = -clearance (allowed) pushed outward, then pulled in, then out again."""
    c, dt = AP.clearance, 1e-5
    p = replace(AP, x0=(-c, 0.0, 0.0, 5e-4), engine=engine)
    plant = amb.build_plant(p, dt)

    def push(force, n):
        for _ in range(n):
            plant.step(np.zeros(2), {"force": np.array([force])})

    push(-50.0, 10)                      # on the bearing from the first step
    e = plant.extras()
    assert (e["contact"], e["touchdowns"]) == (1.0, 1.0)
    assert e["touchdown_time"] == pytest.approx(10 * dt)
    if engine == "ode":
        assert plant.state()[0] == -c and plant.state()[1] == 0.0   # clamped, stopped
    push(+400.0, 100)                    # lifted off
    e = plant.extras()
    assert e["contact"] == 0.0 and e["touchdowns"] == 1.0
    t_on = e["touchdown_time"]
    assert 10 * dt <= t_on < 100 * dt
    push(-400.0, 300)                    # lands again
    e = plant.extras()
    assert e["contact"] == 1.0 and e["touchdowns"] == 2.0 and e["touchdown_time"] > t_on
    plant.reset()
    e = plant.extras()
    assert (e["contact"], e["touchdowns"], e["touchdown_time"]) == (0.0, 0.0, 0.0)


def test_the_ode_stop_keeps_an_inward_speed():
    c = AP.clearance
    # moving out at 18 mm/s, pulled in at 240 m/s^2: after 0.1 ms beyond the clearance
    # (by 0.6 um) but moving in at 6 mm/s
    plant = amb.AMBODEPlant(replace(AP, x0=(c, 0.018, 0.0, 5e-4), engine="ode"), 1e-4)
    plant.step(np.zeros(2), {"force": np.array([-600.0])})
    x = plant.state()
    assert x[0] == c and x[1] == pytest.approx(0.018 - 240 * 1e-4, rel=1e-3)  # (+ flux force)


@pytest.mark.parametrize("m_u", [0.05, 1.0])
def test_the_unbalance_force_is_its_mass_times_its_acceleration(m_u):
    """F = -m_u d^2/dt^2 (x_unbalance - x_rotor) in the radial direction: a central
    difference of the unbalance's world position (MuJoCo's kinematics), at a spin angle of
    0.6 rad and 40 rad/s, braked by the 30 rad/s drive: the theta'^2 term and the theta''
    term both count (2.6 N and -1.1 N for 50 g). Measured agreement 3.4e-4 (the O(dt)
    change of the spin rate over the difference); bound 5e-4."""
    p = replace(AP, unbalance_mass=m_u, unbalance_radius=0.04, spin_speed=30.0)
    dt = 1e-5
    plant = amb.AMBPlant(p, dt)
    plant.data.qvel[plant._vs], plant.data.qpos[plant._qs] = 40.0, 0.6
    body = plant.model.body("unbalance").id
    rel, force = [], []
    for _ in range(3):
        mujoco.mj_forward(plant.model, plant.data)   # positions and qacc of this state
        rel.append(plant.data.xipos[body, 0] - plant.data.qpos[plant._qx])
        force.append(plant.nominal_disturbance({"force": np.array([0.25])})[0])
        plant.step(np.zeros(2), {"force": np.array([0.0])})
    acc = (rel[2] - 2 * rel[1] + rel[0]) / dt ** 2
    assert force[1] == pytest.approx(0.25 - p.unbalance_mass * acc, rel=5e-4)
    assert amb.AMBPlant(AP, dt).unbalance_force() == 0.0


def test_the_spin_is_recorded_and_the_rotor_starts_spinning():
    p = replace(AP, unbalance_mass=0.02, spin_speed=12.0)
    plant = amb.AMBPlant(p, 1e-5)
    e = plant.extras()
    assert e["spin"] == amb.SPIN_ANGLE0 and e["spin_rate"] == 12.0


def test_the_compiled_amb_model_carries_the_true_parameters(monkeypatch):
    """Built twice: by ``_configure`` directly and by a plant, with an empty shared-model
    cache (an earlier build of the same key would hide the one under test)."""
    from mjdob import paths
    monkeypatch.setattr(paths, "_MODELS", OrderedDict())
    p = replace(AP, m=2.37, unbalance_mass=0.031, unbalance_radius=0.038, clearance=1.7e-4)
    path = str(model_path("amb", "amb.xml"))
    z = mujoco.MjSpec.from_file(path).body("unbalance").pos[2]
    for m in (amb._configure(mujoco.MjSpec.from_file(path), p, 3e-5).compile(),
              amb.AMBPlant(p, 3e-5).model):
        assert m.opt.timestep == 3e-5
        assert m.body("rotor").mass[0] == pytest.approx(2.37 - 0.031, rel=1e-12)
        assert m.body("unbalance").mass[0] == pytest.approx(0.031, rel=1e-12)
        assert m.body("unbalance").pos.tolist() == pytest.approx([0.038, 0.0, z])
        assert m.jnt_range[m.joint("x1").id].tolist() == pytest.approx([-1.7e-4, 1.7e-4])


def test_amb_qpos_from_result_scales_x1_and_takes_the_spin_when_recorded():
    model = mujoco.MjModel.from_xml_path(str(model_path("amb", "scene.xml")))
    qx, qs = model.joint("x1").qposadr[0], model.joint("spin").qposadr[0]
    q = amb.qpos_from_result(model, [1e-4, 0, 0, 5e-4], [0.7, 0, 0, 0, 0, 0], scale=10.0)
    assert q[qx] == pytest.approx(1e-3) and q[qs] == 0.7 and q.dtype == float
    q = amb.qpos_from_result(model, [1e-4, 0, 0, 5e-4], [])
    assert q[qx] == 1e-4 and q[qs] == model.qpos0[qs]


@pytest.mark.parametrize("q1, ok", [((0.0, 2.0, 2.0), False), ((0.5, 2.0, 2.0), True),
                                    ((1.0, 0.0, 2.0), False), ((1.0, 0.5, 4.0), True),
                                    ((1.0, 2.0, 0.0), False), ((1.0, 4.0, 0.5), True),
                                    ((4.0, 2.0, 2.0), False), ((-1.0, -2.0, -3.0), False)])
def test_amb_gains_must_be_hurwitz(q1, ok):
    """s^3 + q12 s^2 + q11 s + q10 is Hurwitz iff all > 0 and q12 q11 > q10 (Routh)."""
    over = [f"controller.q1=[{q1[0]}, {q1[1]}, {q1[2]}]"]
    if ok:
        mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), over)
    else:
        refused("amb-paper", over, "controller.q1: s^3 + q12 s^2 + q11 s + q10 must be Hurwitz "
                f"(all > 0 and q12 q11 > q10), got {list(q1)}")


def test_amb_controller_and_reference_settings():
    refused("amb-paper", ["controller.q2=[0.0]"], "controller.q2: q20 must be > 0, got [0.0]")
    mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), ["controller.q2=[0.5]"])
    refused("amb-paper", ["controller.x4_min=0"], "controller.x4_min: must be > 0 Wb, got 0.0")
    refused("amb-paper", ["reference.x4=0"], "reference.x4: a zero flux reference is singular "
            "for (25)")
    mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), ["reference.x4=1.0"])
    built_refusal("amb-paper", ["observer.order=1", "observer.poles=[-40]"],
                  "observer.order: controller (25) uses the estimate of w' as well; use a BDO "
                  "of order >= 2 (paper: 2) or use_estimate = 'none'")
    # |x4(0)| == x4_min is allowed (only below it is singular)
    sim.build(mjdob.apply_overrides(mjdob.get_scenario("amb-paper"),
                                    ["params.x0=[1e-4, 0, 0, 2e-6]", "controller.x4_min=2e-6"]))


def test_amb_controller_guards_x4_in_its_own_words():
    parts = sim.build(mjdob.get_scenario("amb-paper"))
    parts.plant.close()
    ctrl, x = parts.controller, np.array([1e-4, 0.0, 0.0, 5e-4])
    est = Estimate(np.zeros(1), (np.zeros(1),))
    ctrl.reset(0.0, x, est)
    with pytest.raises(PlantFailure) as err:
        ctrl.step(0.001, np.array([1e-4, 0.0, 0.0, 5e-7]), est)
    assert str(err.value) == ("controller (25): x4 = 5e-07 Wb at t = 0.001 s has reached the "
                              "singularity x4 = 0 (|x4| < x4_min = 1e-06 Wb or sign change "
                              "since the start)")


def test_touchdown_summary_from_the_extra_columns():
    def result(t, counts, times):
        cols = {"touchdowns": np.asarray(counts, float), "touchdown_time": np.asarray(times)}
        return SimpleNamespace(t=np.asarray(t, float), column=lambda a, name: cols[name])

    assert amb.touchdown_summary(result([], [], [])) == {"count": 0, "time": 0.0, "times": []}
    assert amb.touchdown_summary(result([0.0], [1], [1e-5])) == \
        {"count": 1, "time": 1e-5, "times": [0.0]}
    got = amb.touchdown_summary(result([0.0, 0.1, 0.2, 0.3], [0, 1, 1, 2], [0, 0.02, 0.03, 0.05]))
    assert got == {"count": 2, "time": 0.05, "times": [0.1, 0.3]}


# ================================================================ U-CAT, eq. (28)

UP = ucat.UCATParams()


def ucat_accel(p, x, tau, w):
    """Eq. (28) written out: body accelerations (u', v', r') for body forces ``tau``."""
    _, u, _, v, _, r = x
    m11, m22, m33 = p.m + p.a11, p.m + p.a22, p.Iz + p.a33
    return np.array([(m22 * v * r - p.Xuu * u * abs(u) + tau[0]) / m11 + w[0],
                     (-m11 * u * r - p.Yvv * v * abs(v) + tau[1]) / m22 + w[1],
                     (-(m22 - m11) * u * v - p.Nrr * r * abs(r) + tau[2]) / m33 + w[2]])


def world_second_derivatives(x, body_acc):
    """(X'', Y'', psi'') from X' = c u - s v, Y' = s u + c v, psi' = r differentiated."""
    _, u, _, v, psi, r = x
    c, s = math.cos(psi), math.sin(psi)
    du, dv, dr = body_acc
    return np.array([c * du - s * dv - r * (s * u + c * v),
                     s * du + c * dv + r * (c * u - s * v), dr])


STATES = [np.array([0.3, 0.4, -1.2, -0.15, 0.7, 0.2]),
          np.array([-2.0, -0.6, 0.5, 0.3, -2.4, -0.35])]


@pytest.mark.parametrize("x", STATES)
def test_ucat_flat_maps_are_eq28_and_the_rotation(x):
    model, w = ucat.UCATModel(UP), np.array([0.02, -0.05, 0.01])
    est = Estimate(w)
    c, s = math.cos(x[4]), math.sin(x[4])
    flat = model.flat_outputs(x, est)
    want = [[x[0], c * x[1] - s * x[3]], [x[2], s * x[1] + c * x[3]], [x[4], x[5]]]
    np.testing.assert_allclose(np.array(flat), want, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(model.flat_state([np.array(f) for f in want], est), x,
                               rtol=1e-13, atol=1e-15)
    # the rates an input gives, and the input that gives asked rates
    tau = np.array([12.0, -5.0, 0.4])
    np.testing.assert_allclose(model.flat_rates(x, tau, est),
                               world_second_derivatives(x, ucat_accel(UP, x, tau, w)),
                               rtol=1e-12, atol=1e-14)
    v = np.array([0.3, -0.2, 0.05])
    u_in = model.flat_input(x, v, est)
    np.testing.assert_allclose(world_second_derivatives(x, ucat_accel(UP, x, u_in, w)), v,
                               rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(model.dynamics(x, tau, w)[[1, 3, 5]], ucat_accel(UP, x, tau, w),
                               rtol=1e-13, atol=1e-15)


def test_ucat_disturbance_enters_the_body_accelerations():
    assert ucat.UCATModel(UP).g2.tolist() == [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0],
                                              [0, 0, 0], [0, 0, 1]]


def test_ucat_parameter_bounds_and_words():
    for name in ("m", "Iz"):
        refused("ucat-paper", [f"params.{name}=0"], f"params.{name}: must be > 0, got 0.0")
    for name in ("a11", "a22", "a33", "Xuu", "Yvv", "Nrr"):
        refused("ucat-paper", [f"params.{name}=-1"], f"params.{name}: must be >= 0, got -1.0")
        mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), [f"params.{name}=0"])
    with pytest.raises(ConfigError) as err:      # validate on its own (from_dict checks first)
        replace(UP, x0=(1.0, 2.0)).validate("params")
    assert str(err.value) == "params.x0: expected 6 values (X, u, Y, v, psi, r), got 2"


def test_total_mass_mismatch_of_m22_goes_to_the_sway_added_mass():
    mm = ucat.total_mass_mismatch(UP, "m22", 0.1)
    assert list(mm) == ["a22"]
    assert UP.m + UP.a22 * (1 + mm["a22"]) == pytest.approx(1.1 * (UP.m + UP.a22), rel=1e-14)


def test_ucat_plant_starts_at_x0_and_reports_it_in_body_velocities():
    x0 = (1.0, 0.3, 2.0, -0.2, 0.7, 0.1)
    plant = ucat.UCATPlant(replace(UP, x0=x0), 0.002)
    np.testing.assert_allclose(plant.state(), x0, rtol=1e-14, atol=1e-15)
    assert plant.controlled().tolist() == [1.0, 2.0, 0.7]
    for _ in range(3):
        plant.step(np.zeros(3), {"wrench": np.zeros(3)})
    assert plant.time == pytest.approx(0.006, rel=1e-15)
    np.testing.assert_array_equal(plant.controlled(), plant.state()[[0, 2, 4]])


def test_ucat_nominal_disturbance_rotates_the_wrench_into_the_body():
    psi = 0.7
    plant = ucat.UCATPlant(replace(UP, x0=(0, 0, 0, 0, psi, 0)), 0.002)
    F = np.array([1.0, -2.0, 0.03])
    c, s = math.cos(psi), math.sin(psi)
    want = [(c * F[0] + s * F[1]) / UP.m11, (-s * F[0] + c * F[1]) / UP.m22, F[2] / UP.m33]
    np.testing.assert_allclose(plant.nominal_disturbance({"wrench": F}), want, rtol=1e-14)


def test_a_ucat_model_built_for_new_parameters_carries_them(monkeypatch):
    from mjdob import paths
    monkeypatch.setattr(paths, "_MODELS", OrderedDict())      # a cached model would hide the build
    p = replace(UP, m=18.5, Iz=0.52)
    for m in (ucat._load_model(str(model_path("ucat", "scene.xml")), p, 0.0025),
              ucat.UCATPlant(p, 0.0025).model):
        assert m.opt.timestep == 0.0025 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
        hull = m.body("hull").id
        assert m.body_mass[hull] == 18.5 and m.body_inertia[hull, 2] == 0.52
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        M = np.zeros((3, 3))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(M, np.diag([18.5, 18.5, 0.52]), rtol=1e-12)


def modified_ucat(tmp_path, old, new):
    text = model_path("ucat", "ucat.xml").read_text()
    assert old in text
    path = tmp_path / "ucat.xml"
    path.write_text(text.replace(old, new))
    return str(path)


def test_ucat_refuses_mjcf_with_the_fluid_model_on(tmp_path):
    for option in ('density="1000"', 'viscosity="0.001"'):
        path = modified_ucat(tmp_path, 'integrator="Euler"', f'integrator="Euler" {option}')
        with pytest.raises(ConfigError) as err:
            ucat.UCATPlant(UP, 0.002, xml=(path,))
        assert str(err.value) == (f"ucat MJCF {path}: MuJoCo's fluid model must stay off "
                                  "(option density = viscosity = 0)")


@pytest.mark.parametrize("case", ["offset", "axis"])
def test_ucat_refuses_mjcf_whose_joints_are_not_the_rigid_planar_body(tmp_path, case):
    """A centre of mass 5 cm ahead of the joints, or the yaw hinge about y: the mass matrix
    at the probed heading psi = 0.7 (closed form: the offset couples X, Y with psi by
    m e (-sin psi, cos psi) and adds m e^2 to the yaw inertia; about y the inertia is
    0.35) is quoted in the refusal."""
    m, Iz, e, psi = UP.m, UP.Iz, 0.05, 0.7
    if case == "offset":
        path = modified_ucat(tmp_path, '<inertial pos="0 0 0"', f'<inertial pos="{e} 0 0"')
        M = np.array([[m, 0, -m * e * math.sin(psi)], [0, m, m * e * math.cos(psi)],
                      [-m * e * math.sin(psi), m * e * math.cos(psi), Iz + m * e * e]])
    else:
        path = modified_ucat(tmp_path, '<joint name="psi" type="hinge" axis="0 0 1"/>',
                             '<joint name="psi" type="hinge" axis="0 1 0"/>')
        M = np.diag([m, m, 0.35])
    with pytest.raises(ConfigError) as err:
        ucat.UCATPlant(UP, 0.002, xml=(path,))
    assert str(err.value) == ("ucat MJCF: expected joints slide X, slide Y, hinge psi through "
                              f"the hull's centre of mass (mass matrix {np.array([m, m, Iz])}); "
                              f"got mass matrix {M.round(6).tolist()}")


def test_ucat_step_fails_on_a_non_finite_acceleration_in_any_axis():
    plant = ucat.UCATPlant(UP, 0.002)
    plant.step(np.zeros(3), {"wrench": np.zeros(3)})
    with pytest.raises(PlantFailure) as err:
        plant.step(np.zeros(3), {"wrench": np.array([0.0, 0.0, np.nan])})   # only r'' is NaN
    assert str(err.value) == "ucat: non-finite acceleration at t = 0.002 s"


@pytest.mark.parametrize("qvel, fails", [((1000.0, 0.0, 0.0), False), ((1000.5, 0.0, 0.0), True),
                                         ((900.0, 200.0, 0.0), True), ((0.0, 0.0, 1e4), False),
                                         ((0.0, 0.0, 10000.5), True)])
def test_ucat_divergence_bounds(qvel, fails):
    """|X'| + |Y'| > 1e3 m/s or |psi'| > 1e4 rad/s fails the step. Without damping and with
    r = 0 or u v = 0 one step keeps these speeds exactly."""
    p = replace(UP, Xuu=0.0, Yvv=0.0, Nrr=0.0, x0=(0, 0, 0, 0, 0, 0))
    plant = ucat.UCATPlant(p, 0.002)
    plant.data.qvel[:] = qvel
    mujoco.mj_forward(plant.model, plant.data)
    if not fails:
        plant.step(np.zeros(3), {"wrench": np.zeros(3)})
        assert plant.data.qvel.tolist() == list(qvel)
        return
    with pytest.raises(PlantFailure) as err:
        plant.step(np.zeros(3), {"wrench": np.zeros(3)})
    assert str(err.value).startswith("ucat: velocity diverged (")
    assert str(err.value).endswith(") at t = 0.002 s")


def test_ucat_controller_settings():
    refused("ucat-paper", ['controller.use_estimate="sometimes"'],
            "controller.use_estimate: allowed: none, continuous, events; got 'sometimes'")
    refused("ucat-paper", ["controller.K=[2, 0, 2]"],
            "controller.K: expected 3 rates > 0 (X, Y, psi), got [2.0, 0.0, 2.0]")
    with pytest.raises(ConfigError) as err:      # validate on its own (from_dict checks first)
        ucat.UCATEventParams(K=(2.0, 2.0)).validate("controller")
    assert str(err.value) == "controller.K: expected 3 rates > 0 (X, Y, psi), got [2.0, 2.0]"
    mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["controller.K=[0.5, 2, 2]"])
    refused("ucat-paper", ["controller.eps=0"], "controller.eps: must be > 0, got 0.0")
    refused("ucat-paper", ["controller.min_dwell=-1"],
            "controller.min_dwell: must be >= 0 s, got -1.0")
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["controller.min_dwell=0.3"])
    parts = sim.build(sc)
    parts.plant.close()
    assert parts.controller.min_dwell == 0.3
    with pytest.raises(ConfigError) as err:      # validate on its own (from_dict checks first)
        ucat.UCATFlatnessParams(poles=(-2.0,)).validate("controller")
    assert str(err.value) == ("controller.poles: each flat output has relative degree 2, so 2 "
                              "poles are needed, got 1")
    built_refusal("ucat-flatness", ["controller.poles=[-2, 1]"],
                  "controller.poles: every pole must have a negative real part (a stable error "
                  "system), got [-2.0, 1.0]")
