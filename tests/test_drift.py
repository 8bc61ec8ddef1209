"""Parameter drift during a run (mjdob/drift.py, docs/DRIFT.md) against closed forms: the
recorded true parameter is the schedule's closed form; MuJoCo's mass matrix and cached
constants follow it (as a freshly compiled model with those values); the HVAC ODE
integrates with the drifting R and C2 (scipy, rtol 1e-10); a drift of 0 changes no bit;
shared models stay untouched; bad drift gets one line."""
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mjdob
from mjdob.batch import run_batch
from mjdob.batch_loop import supports_batch
from mjdob.errors import ConfigError
from mjdob.kernels.select import module_for
from mjdob.plants.base import Plant
from mjdob.results import Result
from mjdob.sim import build, run

HOUR = 3600.0


def spec(name, horizon, drift, **changes):
    d = mjdob.get_scenario(name).to_dict()
    d.update({"horizon": horizon, "record_period": 0.0, "drift": drift, **changes})
    return mjdob.from_spec(d)


def closed_form(terms, t):
    """``p_true * (1 + sum s_i(t))`` of docs/DRIFT.md, written out again (vectorized)."""
    rel = np.zeros_like(t)
    for term in terms:
        tau = t - term.get("start", 0.0)
        on = tau >= 0
        a = term.get("amount", 0.0)
        if term.get("shape", "step") == "step":
            s = np.full_like(t, a)
        elif term["shape"] == "ramp":
            s = a * np.clip(tau / term["duration"], 0.0, 1.0)
        else:
            s = a * np.sin(2 * np.pi * tau / term["period"])
        rel = rel + np.where(on, s, 0.0)
    return 1.0 + rel


# ---- the schedule -----------------------------------------------------------------------
UCAT_DRIFT = [
    {"param": "a22", "shape": "step", "start": 0.3, "amount": 1.0},          # payload
    {"param": "m", "shape": "ramp", "start": 0.1, "amount": 0.5, "duration": 0.4},
    {"param": "m", "shape": "sine", "start": 0.2, "amount": 0.1, "period": 0.25},
    {"param": "Iz", "shape": "sine", "start": 0.0, "amount": -0.3, "period": 0.5},
]


def test_recorded_theta_is_the_schedules_closed_form():
    sc = spec("ucat-paper", 0.8, UCAT_DRIFT)
    res = run(sc)
    assert res.ok and res.signals["theta"].labels == ("a22", "m", "Iz")
    assert res.signals["theta"].units == ("kg", "kg", "kg m^2")
    p = sc.true_params()
    for j, name in enumerate(("a22", "m", "Iz")):
        terms = [t for t in UCAT_DRIFT if t["param"] == name]
        want = getattr(p, name) * closed_form(terms, res.t)
        np.testing.assert_allclose(res.theta[:, j], want, rtol=1e-14, atol=0)
    # the mismatch is applied first: the schedule is relative to the true value
    sc2 = spec("ucat-paper", 0.4, UCAT_DRIFT[:1], mismatch={"a22": 0.2})
    res2 = run(sc2)
    assert res2.theta[-1, 0] == pytest.approx(21.0 * 1.2 * 2.0, rel=1e-14)
    assert res2.theta[0, 0] == pytest.approx(21.0 * 1.2, rel=1e-14)


def test_a_drift_of_zero_changes_no_bit():
    for name, horizon, param in (("ucat-paper", 0.5, "a22"), ("amb-paper", 0.01, "m"),
                                 ("hvac-discrete-60s", 2 * HOUR, "C2")):
        zero = [{"param": param, "shape": "step", "amount": 0.0},
                {"param": param, "shape": "ramp", "amount": 0.0, "duration": 0.1 * horizon},
                {"param": param, "shape": "sine", "amount": 0.0, "period": 0.1 * horizon}]
        for engine in ("auto", "numpy"):     # each engine against itself
            a = run(spec(name, horizon, zero), engine=engine)
            b = run(spec(name, horizon, []), engine=engine)
            assert "theta" not in b.arrays and a.engine == b.engine
            for k, v in b.arrays.items():
                assert np.array_equal(a.arrays[k], v, equal_nan=True), \
                    f"{name} ({a.engine}): {k} differs"
            true = getattr(spec(name, horizon, []).true_params(), param)
            assert np.all(a.theta == true)


def test_drifting_runs_are_deterministic_and_run_batch_gives_the_same_bits():
    scs = [spec("ucat-paper", 0.4, UCAT_DRIFT), spec("ucat-paper", 0.4, UCAT_DRIFT, seed=3),
           spec("amb-paper", 0.01, [{"param": "m", "shape": "ramp", "amount": 0.3,
                                     "duration": 0.005}])]
    singles = [run(sc) for sc in scs]
    again = run(scs[0])
    batch = run_batch(scs)
    for a, b in zip(singles, batch):
        for k, v in a.arrays.items():
            assert np.array_equal(v, b.arrays[k], equal_nan=True), k
    for k, v in singles[0].arrays.items():
        assert np.array_equal(v, again.arrays[k], equal_nan=True), k
    assert not np.array_equal(singles[0].x, singles[1].x)   # the seed matters (OU noise)


@pytest.mark.parametrize("name, param, kernel", [
    ("ucat-paper", "m", True), ("ucat-paper", "a22", True),     # m: MuJoCo's mass too
    ("amb-paper", "m", True), ("amb-paper", "s0", True),        # m: the MuJoCo rotor too
    ("amb-unbalance", "unbalance_mass", True), ("amb-unbalance", "spin_speed", True),
    ("hvac-paper", "cp", True),
])
def test_which_drift_the_kernels_run_and_the_batch_loop_leaves(name, param, kernel):
    """The kernels run drift of the numbers they hold and of a MuJoCo model's mass,
    unbalance and spin (issue 24); the numpy lockstep loop runs none."""
    sc = spec(name, 10 * mjdob.get_scenario(name).dt_control, [{"param": param,
                                                               "amount": 0.1}])
    parts = build(sc)
    assert module_for(sc.plant).supports(parts, sc) is kernel
    assert not supports_batch([parts] * 8)
    plain = build(spec(name, 10 * sc.dt_control, []))
    assert supports_batch([plain] * 8)        # the check above can pass
    parts.plant.close()
    plain.plant.close()


def test_a_mixed_batch_keeps_the_kernel_for_members_without_drift(monkeypatch):
    from mjdob.kernels import driver
    on_kernel, run_group = [], driver.run_group

    def spy(module, parts, scs, *args, **kw):   # which members the kernel runs
        on_kernel.extend(sc.name + (" drifting" if sc.drift else "") for sc in scs)
        return run_group(module, parts, scs, *args, **kw)
    monkeypatch.setattr(driver, "run_group", spy)
    # a drift the AMB kernel leaves: its model fields, were stat.meaninertia not found
    from mjdob.kernels import mjconst
    monkeypatch.setattr(mjconst, "available", lambda: False)
    plain = spec("amb-unbalance", 0.004, [])
    drifting = spec("amb-unbalance", 0.004, [{"param": "unbalance_mass", "amount": 0.5}])
    a, b = run_batch([plain, drifting])
    assert on_kernel == [plain.name]
    assert np.array_equal(a.x, run(plain).x)             # the kernel's bits
    assert np.array_equal(b.x, run(drifting).x)


def test_the_observer_and_controller_reach_nothing_of_the_drift():
    sc = spec("ucat-paper", 0.2, UCAT_DRIFT)
    parts = build(sc)
    from mjdob.drift import DriftTerm, LiveTruth, Schedule
    forbidden = (Plant, LiveTruth, Schedule, DriftTerm, mujoco.MjModel, mujoco.MjData)
    for side in (parts.observer, parts.controller, parts.nominal):
        seen, stack = set(), [side]
        while stack:
            obj = stack.pop()
            if id(obj) in seen or isinstance(obj, (type, str, int, float, np.ndarray)):
                continue
            seen.add(id(obj))
            assert not isinstance(obj, forbidden), f"{type(side).__name__} reaches {obj!r}"
            if isinstance(obj, dict):
                stack += list(obj.values())
            elif isinstance(obj, (list, tuple)):
                stack += list(obj)
            else:
                stack += list(getattr(obj, "__dict__", {}).values())
    assert parts.nominal.p == sc.params                       # nominal, not drifting
    parts.plant.close()


# ---- MuJoCo follows the schedule ---------------------------------------------------------
def _constants(model):
    return {k: np.array(getattr(model, k)) for k in
            ("body_mass", "dof_M0", "dof_invweight0", "body_invweight0", "body_subtreemass")} | \
        {"meaninertia": np.array(model.stat.meaninertia)}


def _compiled_ucat(p):
    """The U-CAT MJCF compiled afresh with rigid-body mass and yaw inertia ``p.m``, ``p.Iz``
    (the reference for what mj_setConst must have recomputed)."""
    from mjdob.paths import model_path
    spec = mujoco.MjSpec.from_file(str(model_path("ucat", "scene.xml")))
    hull = spec.body("hull")
    hull.mass = p.m
    hull.inertia = [p.Iz, p.Iz, p.Iz]   # roll, pitch: no joint (and A + B >= C)
    return spec.compile()


def _step_through(parts, n_steps, u):
    """Step the plant as the loop does (drift and state terms before every step),
    yielding (n, model and data right after step n)."""
    plant, dist, live = parts.plant, parts.disturbances, parts.live
    plant.reset()
    for n in range(n_steps):
        row = dist.block(n, 1)[0]
        live.before_step(plant, n, row)
        yield n, plant.p
        plant.step(u, dist.split(row))


def test_ucat_mass_matrix_and_constants_follow_the_schedule_and_the_shared_model_stays():
    from mjdob.plants.ucat import UCATPlant
    sc = spec("ucat-paper", 0.6, UCAT_DRIFT)
    parts = build(sc)
    plant, dt = parts.plant, sc.dt_physics
    shared = plant.model
    p0 = sc.true_params()
    M = np.zeros((3, 3))
    t_all = np.arange(300) * dt
    m_want = p0.m * closed_form([t for t in UCAT_DRIFT if t["param"] == "m"], t_all)
    iz_want = p0.Iz * closed_form([t for t in UCAT_DRIFT if t["param"] == "Iz"], t_all)
    for n, p in _step_through(parts, 300, np.array([3.0, -2.0, 0.1])):
        if n % 37 == 0:
            fresh = _compiled_ucat(p)
            for k, v in _constants(plant.model).items():
                np.testing.assert_allclose(v, _constants(fresh)[k], rtol=1e-12, err_msg=k)
        mujoco.mj_fullM(plant.model, plant.data, M)
        if n:   # M of the step just taken (computed at its start, with p(t_{n-1}))
            np.testing.assert_allclose(np.diag(M), [m_prev, m_prev, iz_prev], rtol=1e-14)
            assert np.count_nonzero(M - np.diag(np.diag(M))) == 0
        m_prev, iz_prev = m_want[n], iz_want[n]
        assert p.m == pytest.approx(m_prev, rel=1e-14)
    assert plant.model is not shared                              # its own copy
    assert shared.body_mass[plant.body] == p0.m                   # the shared one untouched
    later = UCATPlant(p0, dt)                                     # built afterwards
    assert later.model is shared and later.model.body_mass[later.body] == p0.m
    plant.reset()                                                 # back to the built values
    assert plant.p == p0 and plant.model.body_mass[plant.body] == p0.m
    parts.plant.close()


def test_ucat_added_mass_drift_acts_through_eq_28():
    """A step of the sway added mass: right after it the sway acceleration from a known
    sway force is u2 / (m + a22 (1 + amount)), eq. (28) at rest."""
    sc = spec("ucat-paper", 0.1, [{"param": "a22", "shape": "step", "start": 0.05,
                                   "amount": 1.0}], disturbances=[],
              params={"x0": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    parts = build(sc)
    plant = parts.plant
    steps = list(_step_through(parts, 26, np.array([0.0, 10.0, 0.0])))
    p = steps[-1][1]
    assert p.a22 == 42.0
    v0 = plant.state()[3]
    plant.step(np.array([0.0, 10.0, 0.0]), {"wrench": np.zeros(3)})
    dv = (plant.state()[3] - v0) / sc.dt_physics
    vr = v0
    assert dv == pytest.approx((10.0 - p.Yvv * vr * abs(vr)) / (19.0 + 42.0), rel=1e-9)
    parts.plant.close()


def test_amb_mass_matrix_and_constants_follow_the_schedule():
    from mjdob.plants.amb import load_model
    drift = [{"param": "m", "shape": "ramp", "start": 1e-4, "amount": 0.4, "duration": 5e-4},
             {"param": "unbalance_mass", "shape": "sine", "amount": 0.5, "period": 4e-4},
             {"param": "unbalance_radius", "shape": "step", "start": 3e-4, "amount": -0.5}]
    sc = spec("amb-unbalance", 1e-3, drift)
    parts = build(sc)
    plant, dt = parts.plant, sc.dt_physics
    p0 = sc.true_params()
    M, Mf = np.zeros((2, 2)), np.zeros((2, 2))
    t_all = np.arange(100) * dt
    want = {k: getattr(p0, k) * closed_form([t for t in drift if t["param"] == k], t_all)
            for k in ("m", "unbalance_mass", "unbalance_radius")}
    u = np.array([0.0, 0.0])
    qpos = None
    for n, p in _step_through(parts, 100, u):
        for k, v in want.items():
            assert getattr(p, k) == pytest.approx(v[n], rel=1e-14)
        if qpos is not None:   # M of the previous step against a fresh compile at its values
            mujoco.mj_fullM(plant.model, plant.data, M)
            fresh = load_model(p_prev, dt)
            fd = mujoco.MjData(fresh)
            fd.qpos[:] = qpos
            mujoco.mj_forward(fresh, fd)
            mujoco.mj_fullM(fresh, fd, Mf)
            np.testing.assert_allclose(M, Mf, rtol=1e-12, atol=1e-15)
            assert M[0, 0] == pytest.approx(p_prev.m, rel=1e-14)   # the radial mass is m
        if n % 23 == 0:
            fresh = load_model(p, dt)
            for k, v in _constants(plant.model).items():
                np.testing.assert_allclose(v, _constants(fresh)[k], rtol=1e-12, err_msg=k)
        qpos, p_prev = np.array(plant.data.qpos), p
    assert load_model(p0, dt).body_mass[plant._rotor] == p0.m - p0.unbalance_mass
    parts.plant.close()


def test_amb_magnet_drift_changes_the_flux_model():
    """kf halved at 0.5 ms: every step's magnetic force is kf(t) x3 x4 / (mu0 A) of the
    fluxes at the step's start, and the flux side model runs on."""
    sc = spec("amb-paper", 1e-3, [{"param": "kf", "shape": "step", "start": 5e-4,
                                   "amount": -0.5}])
    parts = build(sc)
    plant = parts.plant
    kfs = []
    for n, p in _step_through(parts, 100, np.array([0.1, 0.05])):
        if n:
            assert plant.force == pytest.approx(
                kf_prev / (p.mu0 * p.A) * (phi[0] + phi[1]) * (phi[0] - phi[1]), rel=1e-14)
        phi, kf_prev = (plant.phi1, plant.phi2), p.kf
        kfs.append(p.kf)
    assert kfs[49] == 1.0 and kfs[50] == 0.5
    parts.plant.close()


# ---- HVAC -------------------------------------------------------------------------------
def test_hvac_integrates_the_drifting_ode_as_scipy_does():
    """Every tick of a closed-loop run with drifting C2 (ramp) and R (sine) re-integrated
    from the recorded state, input and load by scipy (DOP853, rtol 1e-10) with the
    parameters held over each physics step at their closed-form values."""
    drift = [{"param": "C2", "shape": "ramp", "start": 120.0, "amount": -0.5,
              "duration": 600.0},
             {"param": "R", "shape": "sine", "start": 0.0, "amount": 0.3, "period": 300.0}]
    w = 80.0 / HOUR
    sc = spec("hvac-paper", 1200.0, drift, dt_control=60.0, dt_physics=0.5,
              disturbances=[{"kind": "constant", "channel": "w", "value": w}])
    res = run(sc)
    base = run(spec("hvac-paper", 1200.0, [], dt_control=60.0, dt_physics=0.5,
                    disturbances=[{"kind": "constant", "channel": "w", "value": w}]))
    assert res.ok
    p = sc.true_params()
    h, sub = sc.dt_physics, sc.substeps
    worst = 0.0
    for k in range(len(res.t) - 1):
        x = res.x[k].copy()
        u = res.u[k, 0]
        for j in range(sub):
            t0 = res.t[k] + j * h
            C2 = p.C2 * closed_form(drift[:1], np.array([t0]))[0]
            R = p.R * closed_form(drift[1:], np.array([t0]))[0]

            def f(t, x, C2=C2, R=R):
                return [p.cp / p.C1 * (p.Ts - x[0]) * u + (x[1] - x[0]) / (p.C1 * R)
                        + (p.To - x[0]) / (p.C1 * p.Ro) + w, (x[0] - x[1]) / (C2 * R)]
            x = solve_ivp(f, (t0, t0 + h), x, method="DOP853", rtol=1e-10,
                          atol=1e-12).y[:, -1]
        worst = max(worst, np.max(np.abs(x - res.x[k + 1])))
    assert worst < 1e-6
    assert np.max(np.abs(res.x - base.x)) > 1e-2    # the drift changes the run


def test_a_window_opening_is_compensated_by_the_estimate():
    """hvac-discrete-60s with the outside resistance Ro halved at 12 h (a window opens):
    over the last 8 h, max |x2 - ref| with the ESO's estimate in the controller is less
    than half of what it is without (measured 0.38 K vs 1.10 K)."""
    drift = [{"param": "Ro", "shape": "step", "start": 12 * HOUR, "amount": -0.5}]
    errs = {}
    for use in ("continuous", "none"):
        sc = spec("hvac-discrete-60s", 24 * HOUR, drift, record_period=60.0)
        sc = mjdob.apply_overrides(sc, [f"controller.use_estimate={use}"])
        res = run(sc)
        last = res.t >= res.t[-1] - 8 * HOUR
        errs[use] = np.max(np.abs(res.z[last, 0] - res.y_ref[last, 0]))
    assert errs["continuous"] < 0.5 * errs["none"]
    assert errs["none"] > 0.5    # the window matters at all


# ---- files and overrides ------------------------------------------------------------------
def test_drift_round_trips_through_toml_set_and_result_files(tmp_path):
    sc = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), [
        "horizon=0.2", "drift.0.param=a22", "drift.0.shape=ramp", "drift.0.amount=0.5",
        "drift.0.duration=0.1", "drift.1.param=m", "drift.1.amount=0.1"])
    assert [t.param for t in sc.drift] == ["a22", "m"] and sc.drift[0].duration == 0.1
    mjdob.save_toml(sc, tmp_path / "s.toml")
    assert mjdob.load_toml(tmp_path / "s.toml") == sc
    res = run(sc)
    res.save(tmp_path / "out")
    back = Result.load(tmp_path / "out")
    assert np.array_equal(back.theta, res.theta)
    assert back.signals["theta"] == res.signals["theta"]


@pytest.mark.parametrize("drift, message", [
    ([{"param": "nope"}], "drift[0].param: unknown value 'nope'; allowed: C1, C2, R, Ro, To, Ts, cp, u_max"),
    ([{"param": "u_max", "amount": 0.1}], "drift[0].param: u_max of plant 'hvac' cannot change during a run; parameters that can: C1, C2, R, Ro, cp"),
    ([{"param": "C2", "shape": "jump"}], "drift[0].shape: unknown value 'jump'"),
    ([{"param": "C2", "shape": "ramp", "amount": 0.1}], "drift[0].duration: a ramp needs duration > 0 s"),
    ([{"param": "C2", "shape": "sine", "amount": 0.1}], "drift[0].period: a sine needs period > 0 s"),
    ([{"param": "C2", "period": 10.0}], "drift[0].period: only a sine takes period"),
    ([{"param": "C2", "amount": -1.0}], "drift[0].amount: the parameter would reach 0 times"),
    ([{"param": "C2", "shape": "sine", "amount": 1.5, "period": 100.0}], "|amount| < 1 for a sine"),
    ([{"param": "C2", "start": -1.0}], "drift[0].start: must be >= 0 s"),
    ([{"param": "C2", "shape": "sine", "amount": 0.1, "period": 0.15}], "drift[0].period: 0.15 s is at or below two physics steps"),
    ([{"param": "C2", "amount": -0.6}, {"param": "C2", "shape": "sine", "amount": 0.5, "period": 60.0}], "drift: the terms on C2 together reach -0.1 times"),
    ({"param": "C2"}, "drift: expected a list of tables"),
    ([{"param": "C2", "amount": 0.1, "extra": 1}], "drift[0]: unknown field(s) extra"),
])
def test_bad_hvac_drift_gets_one_line(drift, message):
    with pytest.raises(ConfigError) as err:
        spec("hvac-paper", 100.0, drift)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("name, drift, message", [
    ("amb-paper", [{"param": "clearance", "amount": 0.1}], "clearance of plant 'amb' cannot change"),
    ("amb-paper", [{"param": "unbalance_mass", "amount": 0.1}], "unbalance_mass is 0 in the true plant"),
    ("amb-paper", [{"param": "s0", "amount": -0.6}], "drift[0].amount: at the drift's extreme s0 = "),   # issue 19 J: the drift is named
    ("amb-paper", [{"param": "s0", "amount": -0.6}], "(params.clearance: the touchdown clearance must be smaller than the air gap"),
    ("amb-unbalance", [{"param": "unbalance_mass", "amount": 100.0}], "drift[0].amount: at the drift's extreme unbalance_mass = "),
    ("amb-unbalance", [{"param": "unbalance_mass", "amount": 100.0}], "(params.unbalance_mass: must be in [0, m = 2.5) kg"),
    ("amb-unbalance", [{"param": "unbalance_mass", "amount": 10.0},
                       {"param": "m", "shape": "sine", "amount": 0.9, "period": 1.0}], "drift[0].amount, drift[1].amount: at the drift's extreme"),
    ("amb-unbalance", [{"param": "unbalance_mass", "amount": 10.0},
                       {"param": "m", "shape": "sine", "amount": 0.9, "period": 1.0}], "(params.unbalance_mass: must be in [0, m = 0.2"),
    ("ucat-paper", [{"param": "x0", "amount": 0.1}], "drift[0].param: unknown value 'x0'; allowed: Iz, Nrr, Xuu, Yvv, a11, a22, a33, m"),
])
def test_bad_drift_of_mujoco_plants_gets_one_line(name, drift, message):
    with pytest.raises(ConfigError) as err:
        spec(name, 0.01, drift)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_plant_without_drifting_parameters_refuses_drift():
    from toy_plant import toy_spec
    d = toy_spec()
    d["drift"] = [{"param": "gain", "amount": 0.1}]
    with pytest.raises(ConfigError, match=r"drift\[0\].param: gain of plant 'toy' cannot "
                                          r"change during a run; parameters that can: none"):
        mjdob.from_spec(d)


def test_the_schedule_shapes_at_their_corners():
    from mjdob.drift import DriftTerm
    ramp = DriftTerm("C2", "ramp", start=2.0, amount=-0.4, duration=4.0)
    assert [ramp.relative(t) for t in (0.0, 1.999, 2.0, 4.0, 6.0, 60.0)] == \
        pytest.approx([0.0, 0.0, 0.0, -0.2, -0.4, -0.4], abs=1e-15)
    sine = DriftTerm("C2", "sine", start=1.0, amount=0.3, period=8.0)
    assert [sine.relative(t) for t in (0.5, 1.0, 3.0, 5.0, 7.0)] == \
        pytest.approx([0.0, 0.0, 0.3, 0.0, -0.3], abs=1e-15)
    step = DriftTerm("C2", "step", start=1.0, amount=0.25)
    assert (step.relative(0.999), step.relative(1.0)) == (0.0, 0.25)
    assert sine.extremes() == (-0.3, 0.3) and ramp.extremes() == (-0.4, 0.0)
    assert math.isclose(DriftTerm("C2", "sine", 0.0, -0.2, period=1.0).relative(0.25), -0.2)
