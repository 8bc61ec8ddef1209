"""U-CAT MuJoCo plant: the MJCF model, exact added-mass hydrodynamics, eq. (28) vs scipy,
disturbance bookkeeping, and identification of Table 4."""
import math
import re

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob.errors import ConfigError
from mjdob.identify import identify
from mjdob.paths import model_path
from mjdob.plants.ucat import (UCATModel, UCATParams, UCATPlant, qpos_from_result,
                               total_mass_mismatch)
from mjdob.registry import plant_kind

P = UCATParams()


def zero_wrench():
    return {"wrench": np.zeros(3)}


@pytest.mark.parametrize("name", ["ucat.xml", "scene.xml"])
def test_mjcf_compiles_and_steps_without_warnings(name):
    m = mujoco.MjModel.from_xml_path(str(model_path("ucat", name)))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    d.ctrl[:] = (5.0, -3.0, 0.2)
    for _ in range(500):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert np.all(np.isfinite(d.qpos))
    # the README's numbers: rigid body only, fluid model off, no collisions
    hull = m.body("hull").id
    assert m.body_mass[hull] == pytest.approx(19.0)
    assert m.body_inertia[hull, 2] == pytest.approx(0.5115)
    assert m.opt.density == 0 and m.opt.viscosity == 0
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    np.testing.assert_allclose(m.mat_rgba[m.material("hull").id], (1.0, 0.78, 0.05, 1.0))


def test_mass_matrix_is_constant_rigid_body_and_actuators_act_in_body_frame():
    plant = UCATPlant(P, 0.002)
    m, d = plant.model, plant.data
    d.qpos[2] = 0.7
    d.qvel[:] = (0.3, -0.2, 0.5)
    d.ctrl[:] = (2.0, 3.0, 0.4)
    mujoco.mj_forward(m, d)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(m, d, M)
    np.testing.assert_allclose(M, np.diag([19.0, 19.0, 0.5115]), atol=1e-12)
    np.testing.assert_allclose(d.qfrc_bias, 0.0, atol=1e-9)
    c, s = math.cos(0.7), math.sin(0.7)
    np.testing.assert_allclose(d.qfrc_actuator, (c * 2 - s * 3, s * 2 + c * 3, 0.4), atol=1e-12)


def test_step_reaches_exactly_the_full_inertia_acceleration():
    """MuJoCo's qacc after a step equals eq. (28) solved with M_RB + M_A (no lag)."""
    plant = UCATPlant(UCATParams(x0=(0.0, 0.4, 0.0, -0.1, 0.9, 0.3)), 0.002)
    u, F = np.array([10.0, -4.0, 0.3]), np.array([1.5, -2.0, 0.05])
    ax, ay, ar, _ = plant.hydro_qacc(u, F)
    plant.step(u, {"wrench": F})
    np.testing.assert_allclose(plant.data.qacc, (ax, ay, ar), rtol=1e-12, atol=1e-12)


def test_surge_step_matches_analytic_tanh_response():
    """m11 u' = F - Xuu u^2 from rest: u = sqrt(F/Xuu) tanh(t sqrt(F Xuu) / m11).
    The thrust and (separately) the injected wrench both see the full 59 kg."""
    F, T = 20.0, 1.0
    exact = math.sqrt(F / P.Xuu) * math.tanh(T * math.sqrt(F * P.Xuu) / P.m11)
    rigid_only = math.sqrt(F / P.Xuu) * math.tanh(T * math.sqrt(F * P.Xuu) / P.m)
    for u, wrench in ((np.array([F, 0, 0]), np.zeros(3)), (np.zeros(3), np.array([F, 0, 0]))):
        plant = UCATPlant(UCATParams(x0=(0, 0, 0, 0, 0, 0)), 0.001)
        for _ in range(int(round(T / plant.dt))):
            plant.step(u, {"wrench": wrench})
        assert plant.state()[1] == pytest.approx(exact, rel=2e-3)
        # a plant whose thrust saw only the 19 kg rigid body would be much faster
        assert plant.state()[1] < 0.6 * rigid_only


def _profiles():
    def u_in(t):
        return np.array([20 * math.sin(0.5 * t) + 10, 15 * math.sin(0.7 * t + 1),
                         0.5 * math.sin(0.3 * t) + 0.2])

    def wrench(t):
        return np.array([2 * math.cos(0.4 * t), -1.0, 0.05 * math.sin(t)])
    return u_in, wrench


def test_plant_agrees_with_eq28_integrated_by_scipy_for_10_s():
    p = UCATParams(x0=(0.5, 0.0, -0.5, 0.0, 0.3, 0.0))
    plant, nominal = UCATPlant(p, 0.002), UCATModel(p)
    u_in, wrench = _profiles()
    xs = [plant.state()]
    for k in range(5000):
        t = k * plant.dt
        plant.step(u_in(t), {"wrench": wrench(t)})
        xs.append(plant.state())
    xs = np.array(xs)

    def rhs(t, x):
        # w of eq. (28): the world wrench rotated into the body frame, over m11, m22, m33
        c, s = math.cos(x[4]), math.sin(x[4])
        F = wrench(t)
        w = ((c * F[0] + s * F[1]) / p.m11, (-s * F[0] + c * F[1]) / p.m22, F[2] / p.m33)
        return nominal.dynamics(x, u_in(t), w)

    t_eval = np.arange(5001) * 0.002
    sol = solve_ivp(rhs, (0, 10), np.array(p.x0, float), t_eval=t_eval, rtol=1e-10, atol=1e-12)
    err = np.hypot(xs[:, 0] - sol.y[0], xs[:, 2] - sol.y[2])
    travelled = np.hypot(xs[-1, 0] - xs[0, 0], xs[-1, 2] - xs[0, 2])
    assert travelled > 1.0            # the test moves the vehicle (and turns it)
    assert abs(xs[-1, 4] - xs[0, 4]) > 0.3
    assert err.max() < 0.01           # 1 cm over 10 s
    assert np.max(np.abs(xs[:, 4] - sol.y[4])) < 0.01


def test_nominal_disturbance_is_body_frame_acceleration():
    plant = UCATPlant(UCATParams(x0=(0, 0, 0, 0, math.pi / 2, 0)), 0.002)
    w = plant.nominal_disturbance({"wrench": np.array([1.0, -1.0, 0.03])})
    # heading +90 deg: body x = world y, body y = -world x
    np.testing.assert_allclose(w, (-1.0 / 59, -1.0 / 40, 0.03 / 2.8179), rtol=1e-12)


def test_qpos_from_result_and_registration():
    kind = plant_kind("ucat")
    assert kind.scene == ("ucat", "scene.xml")
    assert kind.qpos_from_result is qpos_from_result
    m = mujoco.MjModel.from_xml_path(str(model_path(*kind.scene)))
    q = kind.qpos_from_result(m, [1.0, 0.1, 2.0, 0.2, 0.5, 0.3], [])
    np.testing.assert_allclose(q, (1.0, 2.0, 0.5))
    assert q.shape == (m.nq,)


def test_bad_parameters_are_config_errors():
    sc = mjdob.get_scenario("ucat-paper")
    with pytest.raises(ConfigError, match="params.x0"):
        mjdob.apply_overrides(sc, ["params.x0=[1, 2]"])
    with pytest.raises(ConfigError, match="params.m"):
        mjdob.apply_overrides(sc, ["params.m=-1"])
    with pytest.raises(ConfigError, match="use_estimate"):
        mjdob.apply_overrides(sc, ["controller.use_estimate=sometimes"])
    with pytest.raises(ConfigError, match="mismatch"):
        mjdob.apply_overrides(sc, ["mismatch.m11=0.2"])   # totals go through the added mass


def test_total_mass_mismatch_maps_onto_added_mass():
    mm = total_mass_mismatch(P, "m11", 0.2)
    assert P.m + P.a11 * (1 + mm["a11"]) == pytest.approx(1.2 * 59)
    mm = total_mass_mismatch(P, "m33", -0.2)
    assert P.Iz + P.a33 * (1 + mm["a33"]) == pytest.approx(0.8 * 2.8179)


def test_identification_recovers_table_4():
    """From a 100-Hz log (central differences), as a tank's tracking system would give."""
    idr = identify(mjdob.get_scenario("ucat-paper"), duration=10.0, log_period=0.01)
    table4 = {"m11": 59.0, "m22": 40.0, "m33": 2.8179, "Xuu": 56.0, "Yvv": 551.0,
              "Nrr": 0.7226}
    for k, v in table4.items():
        assert idr.values[k] == pytest.approx(v, rel=0.03), k
    assert idr.changed() == []


def test_identification_reports_sway_added_mass_mismatch():
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["mismatch.a22=0.2"])
    idr = identify(sc, duration=10.0)
    assert idr.changed() == ["m22"]
    assert idr.values["m22"] == pytest.approx(19 + 21 * 1.2, rel=0.03)
    ident, nom = idr.added_mass()["a22"]
    assert ident / nom - 1 == pytest.approx(0.2, abs=0.03)
    assert "**changed**" in idr.table()


def test_identify_cli(capsys):
    from mjdob.cli import main
    assert main(["identify", "--duration", "5", "--set", "mismatch.Yvv=-0.1"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"\| Yvv \|.*\| -10\.0\d %  \*\*changed\*\* \|", out)
    assert "changed by more than 3 %: Yvv" in out
    assert main(["identify", "hvac-paper"]) == 2


def test_lagged_added_mass_patch_would_be_unstable_here():
    """Why the plant solves for the acceleration instead: subtracting last step's
    acceleration times the added mass, a_k = (F - a11 a_{k-1}) / m, has gain -a11/m = -2.1
    per step, so it diverges (the README's claim, shown on the same MuJoCo model)."""
    plant = UCATPlant(UCATParams(x0=(0, 0, 0, 0, 0, 0)), 0.002)
    m, d = plant.model, plant.data
    d.ctrl[:] = (10.0, 0.0, 0.0)
    a_prev, peaks = 0.0, []
    for _ in range(30):
        d.qfrc_applied[0] = -P.a11 * a_prev
        mujoco.mj_step(m, d)
        a_prev = d.qacc[0]
        peaks.append(abs(a_prev))
    assert peaks[-1] > 1e6 * peaks[0]
    assert peaks[-1] / peaks[-2] == pytest.approx(P.a11 / P.m, rel=1e-3)


def test_rigid_body_mismatch_reaches_mujoco():
    """A mismatch on the rigid body is written into the MJCF model (MuJoCo 4 caches
    inertia-derived constants, so the plant must recompute them) and identified."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"),
                               ["mismatch.m=0.1", "mismatch.Iz=0.5"])
    plant = sc.kind.plant(sc.true_params(), sc.dt_physics)
    M = np.zeros((3, 3))
    mujoco.mj_fullM(plant.model, plant.data, M)
    np.testing.assert_allclose(np.diag(M), (20.9, 20.9, 0.76725))
    idr = identify(sc, duration=5.0, log_period=None)   # every physics step: exact
    assert idr.values["m11"] == pytest.approx(20.9 + 40, rel=1e-6)
    assert idr.values["m22"] == pytest.approx(20.9 + 21, rel=1e-6)
    assert idr.values["m33"] == pytest.approx(0.76725 + 2.3064, rel=1e-6)
