"""The compiled AMB closed loop (mjdob.kernels.amb) against the generic loop of mjdob.sim.

Every member of a kernel group must reproduce its own generic run: every recorded array
within the tolerance tests/equivalence.py derives from the run, the same status, failure
text, number of rows and event ticks.
"""
import numpy as np
import pytest

import mjdob
from mjdob import sim
from mjdob.errors import PlantFailure
from equivalence import assert_same_run as assert_matches
from equivalence import differences

pytest.importorskip("numba")
from mjdob.kernels import amb, driver  # noqa: E402


def scenario(name, horizon, *overrides, disturbances=None):
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *overrides])
    if disturbances is not None:  # replace the disturbance terms
        spec = sc.to_dict()
        spec["disturbances"] = disturbances
        sc = mjdob.from_spec(spec)
    return sc


@pytest.fixture
def generic(monkeypatch):
    """The generic loop of one scenario (kernels switched off, whatever sim.run does)."""
    monkeypatch.setenv("MJDOB_KERNELS", "0")
    return sim.run


def kernel(scenarios, every=1, parts=None):
    parts = parts or [sim.build(sc) for sc in scenarios]
    assert all(amb.supports(p, sc) for p, sc in zip(parts, scenarios))
    assert len({amb.group_key(sc) for sc in scenarios}) == 1
    return driver.run_group(amb, parts, scenarios, every=every)


@pytest.mark.parametrize("name, overrides", [
    ("amb-paper", ()),
    ("amb-paper-nodob", ()),
    ("amb-unbalance", ()),
    ("amb-unbalance-nodob", ("noise=[1e-7, 1e-6, 1e-8, 1e-8]",)),
    ("amb-paper", ("params.engine=ode",)),
    ("amb-paper", ("observer.type=none", "controller.use_estimate=none")),
    ("amb-paper", ("observer.order=3", "observer.poles=[-40, -100, -160]",
                   "observer.x0=[0.1, 2.0, -30.0]", "noise=1e-7")),
    ("amb-paper", ("observer.order=1", "observer.poles=[-80]",
                   "controller.use_estimate=none", "params.engine=ode")),
])
def test_single_member_matches_generic_loop(generic, name, overrides):
    sc = scenario(name, 0.06, *overrides)
    got, = kernel([sc])
    ref = generic(sc)
    assert ref.ok and len(ref.t) == sc.n_ticks + 1
    assert_matches(got, ref)


def mixed_batch(engine):
    """Members that differ in everything numeric: seed, noise, mismatch, disturbance, gains,
    observer poles and x0, estimate use, reference, unbalance."""
    e = f"params.engine={engine}"
    unb = ("params.unbalance_mass=0.03", "params.unbalance_radius=0.04",
           "params.spin_speed=12.566370614359172") if engine == "mujoco" else ()
    return [
        scenario("amb-paper", 0.05, e, "seed=1", "noise=1e-7"),
        scenario("amb-paper", 0.05, e, "seed=2", "noise=[2e-7, 1e-6, 1e-8, 3e-8]",
                 "mismatch.m=0.1", "mismatch.kf=-0.05", "controller.use_estimate=none"),
        scenario("amb-paper", 0.05, e, "seed=3", "mismatch.R=0.2",
                 "controller.q1=[27000, 2700, 90]", "controller.q2=[60]",
                 "observer.poles=[-30, -200]", "observer.x0=[0.5, -3]",
                 "reference.x1=2e-5", "reference.x4=1.2e-3",
                 disturbances=[{"kind": "step", "channel": "force", "time": 0.01,
                                "value": 0.5},
                               {"kind": "white", "channel": "force", "std": 0.05}]),
        scenario("amb-paper", 0.05, e, "seed=4", "disturbances.0.amplitude=3.0",
                 "disturbances.0.frequency=30", "params.x0=[-5e-5, 0.01, 1e-4, 8e-4]",
                 *unb),
    ]


@pytest.mark.parametrize("engine", ["mujoco", "ode"])
def test_mixed_batch_every_member_matches_its_own_run(generic, engine):
    scs = mixed_batch(engine)
    results = kernel(scs)
    refs = [generic(sc) for sc in scs]
    for got, ref in zip(results, refs):
        assert ref.ok
        assert_matches(got, ref)
    assert max(r.extra[-1, 4] for r in refs) >= 1  # touchdowns are among what is compared
    # the comparison can tell members apart: member 0 is not its seed-twin's run
    twin = generic(mjdob.apply_overrides(scs[0], ["seed=5"]))
    assert differences(results[0], twin)
    assert differences(results[0], refs[1])


def test_diverging_members_fail_like_their_generic_runs(generic):
    """A member pushed through the validity bound (|x1| > 0.8 mm), one that drives x4
    through the singularity of (25) (guard), one beyond the bound at t = 0 (ODE in its own
    group): each stops at the generic run's tick with its text; the others finish."""
    scs = [
        scenario("amb-paper", 0.05, "seed=1", "noise=1e-7"),
        scenario("amb-paper", 0.05, "disturbances.0.amplitude=1e9"),
        scenario("amb-paper", 0.05, "reference.x4=-1e-3"),
        scenario("amb-unbalance", 0.05),
    ]
    results = kernel(scs)
    refs = [generic(sc) for sc in scs]
    assert [r.status for r in refs] == ["ok", "failed", "failed", "ok"]
    assert "exceeds the plant's validity bound" in refs[1].failure
    assert "reached the singularity x4 = 0" in refs[2].failure
    for got, ref in zip(results, refs):
        assert_matches(got, ref)
    assert 0 < len(results[1].t) < len(results[0].t)

    odes = [scenario("amb-paper", 0.02, "params.engine=ode", "params.x0=[1e-4, 20, 0, 5e-4]"),
            scenario("amb-paper", 0.02, "params.engine=ode", "disturbances.0.amplitude=1e12"),
            scenario("amb-paper", 0.02, "params.engine=ode")]
    for got, ref in zip(kernel(odes), [generic(sc) for sc in odes]):
        assert_matches(got, ref)
    assert [len(r.t) for r in kernel(odes[:2])] == [0, 18]


def test_kernel_runs_are_deterministic():
    scs = mixed_batch("mujoco")[:3]
    a, b = kernel(scs), kernel(scs)
    for ra, rb in zip(a, b):
        assert ra.status == rb.status and ra.failure == rb.failure
        for name in ra.arrays:
            assert np.array_equal(ra.arrays[name], rb.arrays[name]), name


def test_every_k_keeps_rows_0_k_2k_and_the_last():
    scs = mixed_batch("mujoco")[:2]
    full, sparse = kernel(scs), kernel(scs, every=7)
    n = scs[0].n_ticks + 1
    keep = np.append(np.arange(0, n, 7), n - 1)
    for f, s in zip(full, sparse):
        assert len(s.t) == len(keep)
        np.testing.assert_array_equal(s.t, f.t[keep])
        for name in f.arrays:
            assert np.array_equal(s.arrays[name], f.arrays[name][keep]), name


def test_plants_hold_the_final_state():
    """After the run, each member's MjData (and the plant's flux side model) is at the last
    recorded tick: plant.state() gives the last row of x."""
    scs = mixed_batch("mujoco")[:2] + mixed_batch("ode")[:1]
    for sc in scs:
        parts = sim.build(sc)
        res, = kernel([sc], parts=[parts])
        np.testing.assert_array_equal(parts.plant.state(), res.x[-1])
        extras = np.array(list(parts.plant.extras().values()))
        np.testing.assert_array_equal(extras, res.extra[-1])


def test_supports_and_group_key():
    sc = scenario("amb-paper", 0.01)
    parts = sim.build(sc)
    assert amb.supports(parts, sc)
    assert amb.group_key(sc) != amb.group_key(mjdob.apply_overrides(sc, ["params.engine=ode"]))
    assert amb.group_key(sc) == amb.group_key(mjdob.apply_overrides(sc, ["mismatch.m=0.2"]))
    other = sim.Parts(**{**parts.__dict__, "controller": parts.controller.inner.reference})
    assert not amb.supports(other, sc)
    from mjdob.references import Constant
    ramp = sim.Parts(**{**parts.__dict__, "reference": Constant((0.0, 1e-3, 2.0))})
    assert not amb.supports(ramp, sc)


class GuardedFlatness:
    """Stand-in for ``mjdob.controllers.flatness.GuardedFlatness`` (the guard's new home):
    guarded component ``index`` and ``threshold`` instead of ``x4_min``."""

    def __init__(self, inner, index, threshold):
        self.inner, self.index, self.threshold = inner, index, threshold

    def reset(self, t, y, est):
        self.sign = 1.0 if y[self.index] >= 0 else -1.0
        self.inner.reset(t, y, est)

    def step(self, t, y, est):
        if self.sign * y[self.index] < self.threshold:
            raise PlantFailure(f"controller (25): x4 = {y[self.index]:.3g} Wb at t = {t:.6g} s "
                               "has reached the singularity x4 = 0")
        return self.inner.step(t, y, est)


def test_guard_under_its_new_name(monkeypatch):
    sc = scenario("amb-paper", 0.02, "reference.x4=-1e-3", "controller.x4_min=2e-4")

    def parts_with_new_guard():
        parts = sim.build(sc)
        guard = GuardedFlatness(parts.controller.inner, 3, 2e-4)
        return sim.Parts(**{**parts.__dict__, "controller": guard})

    monkeypatch.setenv("MJDOB_KERNELS", "0")
    ref_parts = parts_with_new_guard()
    ref = sim.run_loop(sc, ref_parts, None)
    got, = kernel([sc], parts=[parts_with_new_guard()])
    assert ref.status == "failed" and "singularity" in ref.failure
    assert_matches(got, ref)


#: sensor and actuator models (mjdob/sensors, actuators) in the compiled loop, both engines
PERTURBED = {
    "every sensor field": ("sensor.delay=0.0001", "sensor.bias=1e-7", "sensor.quantum=1e-7",
                           "sensor.dropout=0.05", "sensor.outlier_prob=0.02",
                           "sensor.outlier_size=1e-6", "noise=1e-7"),
    "per-channel delays, range": ("sensor.delay=[0.00003, 0, 0.0001, 0]",
                                  "actuator.low=[-5, -5]", "actuator.high=[5, 5]"),
    "rate and delay, ode": ("params.engine=ode", "actuator.rate=1000",
                            "actuator.delay=0.00002", "sensor.delay=0.00005"),
}


@pytest.mark.parametrize("case", sorted(PERTURBED))
def test_sensor_and_actuator_models_match_the_generic_loop(generic, case):
    sc = scenario("amb-paper", 0.05, *PERTURBED[case])
    got, = kernel([sc])
    ref = generic(sc)
    assert ref.ok and got.engine == "kernel"
    assert_matches(got, ref, sc, case)
    if any(sc.actuator.rate) or any(sc.actuator.delay):   # (the range does not bind)
        assert "u_cmd" in got.arrays and not np.array_equal(got.arrays["u_cmd"], got.u)


def test_a_batch_of_members_with_different_sensor_delays(generic):
    scs = [scenario("amb-paper", 0.03, "sensor.delay=0.00002", "actuator.rate=500"),
           scenario("amb-paper", 0.03, "sensor.delay=0.0002", "sensor.dropout=0.2",
                    "actuator.delay=0.0001", "seed=3"),
           scenario("amb-paper", 0.03, "sensor.bias=[1e-6, 0, 0, 0]", "mismatch.m=0.05",
                    "actuator.high=[8, 8]")]
    for got, sc in zip(kernel(scs), scs):
        assert_matches(got, generic(sc), sc, str(sc.sensor))


@pytest.mark.parametrize("sets", [
    ("drift.0.param=R", "drift.0.shape=ramp", "drift.0.start=0.01", "drift.0.duration=0.02",
     "drift.0.amount=0.003"),
    (*(f"drift.{i}.param={p}" for i, p in enumerate(("s0", "R", "N", "mu0", "A", "kf"))),
     *(f"drift.{i}.amount={0.001 * (i + 1)}" for i in range(6)),
     *(f"drift.{i}.start={0.005 * (i + 1)}" for i in range(6))),
    ("params.engine=ode", "drift.0.param=kf", "drift.0.shape=sine", "drift.0.period=0.02",
     "drift.0.amount=0.05", "sensor.delay=0.00005"),
], ids=["R ramp", "every flux constant", "ode, kf sine, sensor"])
def test_drift_of_the_flux_constants_matches_the_generic_loop(generic, sets):
    sc = scenario("amb-paper", 0.05, *sets)
    got, = kernel([sc])
    ref = generic(sc)
    assert ref.ok and got.engine == "kernel" and "theta" in got.arrays
    assert_matches(got, ref, sc, str(sets))
    assert np.ptp(got.arrays["theta"], axis=0).min() > 0


@pytest.mark.parametrize("sets", [
    ("drift.0.param=unbalance_mass", "drift.0.shape=ramp", "drift.0.start=0.005",
     "drift.0.duration=0.02", "drift.0.amount=0.5"),
    ("drift.0.param=unbalance_radius", "drift.0.amount=-0.3", "drift.0.start=0.01",
     "drift.1.param=spin_speed", "drift.1.shape=sine", "drift.1.period=0.02",
     "drift.1.amount=0.2"),
    ("drift.0.param=spin_speed", "drift.0.shape=ramp", "drift.0.duration=0.03",
     "drift.0.amount=0.5", "drift.1.param=m", "drift.1.amount=0.1", "drift.1.start=0.02"),
], ids=["unbalance mass ramp", "radius step, spin sine", "spin ramp, m step"])
def test_drift_of_the_unbalance_and_spin_matches_the_generic_loop(generic, sets):
    """The unbalance's mass and radius in the rotor's own model copy (with the rotor's
    m - unbalance_mass, mj_setConst: kernels/mjconst) and the spin drive's set point, as
    AMBRotorPlant.set_true_params does; the copy gets its built values back."""
    sc = scenario("amb-unbalance", 0.04, *sets)
    parts, ref = sim.build(sc), generic(sc)
    assert_drift_matches(parts, ref, sc, str(sets))
    # the drift reached the rotor: the unbalance's force is not the undrifted run's
    still = generic(scenario("amb-unbalance", 0.04))
    assert np.max(np.abs(ref.w - still.w)) > 1e-3 * np.max(np.abs(still.w))
    pl = parts.plant
    assert pl.model.body_mass[pl._unbalance] == pl.p.unbalance_mass
    assert pl.model.body_pos[pl._unbalance, 0] == pl.p.unbalance_radius


def assert_drift_matches(parts, ref, sc, what):
    """The kernel takes the drifting run, matches the generic loop's ``ref`` within the
    derived tolerance, and the drift moved theta."""
    assert amb.unsupported(parts, sc) is None
    got, = kernel([sc], parts=[parts])
    assert ref.ok and got.engine == "kernel"
    assert_matches(got, ref, sc, what)
    assert np.ptp(got.arrays["theta"], axis=0).min() > 0


@pytest.mark.parametrize("name, sets", [
    ("amb-paper", ("drift.0.param=m", "drift.0.shape=ramp", "drift.0.start=0.01",
                   "drift.0.duration=0.02", "drift.0.amount=0.5")),
    ("amb-unbalance", ("drift.0.param=m", "drift.0.amount=0.2", "drift.0.start=0.005",
                       "drift.1.param=R", "drift.1.amount=0.01", "drift.1.start=0.02")),
    ("amb-paper", ("params.engine=ode", "drift.0.param=m", "drift.0.shape=sine",
                   "drift.0.period=0.01", "drift.0.amount=0.3")),
], ids=["rotor m ramp", "unbalanced rotor, m step and R", "ode, m sine"])
def test_drift_of_the_rotor_mass_matches_the_generic_loop(generic, name, sets):
    """m in the MuJoCo rotor's own model copy (m - unbalance_mass, mj_setConst,
    stat.meaninertia from compiled code: kernels/mjconst) and in eq. (24)'s theta1; the
    copy gets its built mass back after the run."""
    sc = scenario(name, 0.04, *sets)
    parts, ref = sim.build(sc), generic(sc)
    assert_drift_matches(parts, ref, sc, str(sets))
    if sc.params.engine != "ode":
        pl = parts.plant
        assert pl.model.body_mass[pl._rotor] == pl.p.m - pl.p.unbalance_mass


@pytest.mark.parametrize("sets", [
    ("observer.form='current'",),
    ("observer.form='current'", "observer.hold='zoh'", "params.engine=ode"),
    ("observer.hold='zoh'",),
], ids=["current", "current zoh ode", "predictive zoh"])
def test_observer_forms_match_the_generic_loop(generic, sets):
    """The BDO's forms (observers/bdo_tick: the tick U-CAT's kernel runs too)."""
    sc = scenario("amb-paper", 0.05, *sets)
    got, = kernel([sc])
    ref = generic(sc)
    assert ref.ok and got.engine == "kernel"
    assert_matches(got, ref, sc, str(sets))
