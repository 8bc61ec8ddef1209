"""The compiled U-CAT closed loop (mjdob.kernels.ucat) against the generic loop
(mjdob.sim.run) on the registered U-CAT scenarios: every recorded array, status, rows,
event ticks and failure texts; mixed batches, a diverging member, determinism, ``every``."""
import numpy as np
import pytest

pytest.importorskip("numba")

import mjdob  # noqa: E402
from mjdob.kernels import ucat as kernel  # noqa: E402
from mjdob.kernels.driver import run_group  # noqa: E402
from mjdob.sim import build, run_loop  # noqa: E402
from equivalence import assert_same_run as assert_matches  # noqa: E402
from equivalence import differences as mismatches  # noqa: E402

def scenario(name: str, horizon: float, *overrides: str, **fields):
    """A registered scenario, shortened, with ``--set`` overrides and whole fields replaced
    (e.g. ``disturbances=[...]``)."""
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *overrides])
    if fields:
        sc = mjdob.from_spec({**sc.to_dict(), **fields})
    return sc


def run_kernel(scenarios, every=1):
    parts = [build(sc) for sc in scenarios]
    assert all(kernel.supports(pt, sc) for pt, sc in zip(parts, scenarios))
    return run_group(kernel, parts, scenarios, every=every)


@pytest.fixture(autouse=True)
def generic_loop_for_mjdob_run(monkeypatch):
    """mjdob.run is the reference: the generic numpy loop, not the kernel under test
    (its default engine would pick that same kernel)."""
    monkeypatch.setenv("MJDOB_KERNELS", "0")


@pytest.mark.parametrize("name", ["ucat-paper", "ucat-paper-events", "ucat-paper-nodob",
                                  "ucat-flatness"])
def test_scenario_matches_generic_loop(name):
    sc = scenario(name, 8.0)
    k, = run_kernel([sc])
    g = mjdob.run(sc)
    assert g.ok and len(g.t) == 801
    assert_matches(k, g)
    if name != "ucat-flatness":
        assert np.sum(g.event) >= 1  # the comparison covers replanning


def test_paper_event_counts_over_the_full_horizon():
    """Table 5's scenarios over their 60 s in one batch: the generic loop's event counts
    (8, 14, 29 today; it takes 7 s for the three, so the counts are written here)."""
    names = ("ucat-paper", "ucat-paper-events", "ucat-paper-nodob")
    ks = run_kernel([mjdob.get_scenario(n) for n in names])
    assert all(k.ok and len(k.t) == 6001 for k in ks)
    assert [int(np.sum(k.event)) for k in ks] == [8, 14, 29]


def _mixed_batch():
    """Event-controlled members differing in every per-member number."""
    wrench = [{"kind": "constant", "channel": "wrench", "value": [1.0, -1.0, 0.03]},
              {"kind": "ou", "channel": "wrench", "std": [0.5, 0.5, 0.02], "tau": 0.2}]
    other = [{"kind": "sine", "channel": "wrench", "amplitude": [2.0, 1.0, 0.05],
              "frequency": 0.3, "phase": [0.0, 1.0, 2.0]},
             {"kind": "white", "channel": "wrench", "std": 0.3},
             {"kind": "step", "channel": "wrench", "time": 1.234, "value": [-3.0, 2.0, 0.1]}]
    return [
        scenario("ucat-paper", 5.0),
        scenario("ucat-paper-events", 5.0, "seed=3", "mismatch.a11=0.2", "mismatch.m=-0.1",
                 "controller.K=[1.5, 2.5, 3.0]", "controller.eps=0.03",
                 "noise=[0.001, 0.002, 0.001, 0.002, 0.0005, 0.001]"),
        scenario("ucat-paper-nodob", 5.0, "seed=7", "observer.poles=[-8.0]",
                 "mismatch.Yvv=-0.3", "mismatch.Iz=0.25", "observer.x0=[0.1, -0.1, 0.01]",
                 disturbances=other),
        scenario("ucat-paper", 5.0, "seed=11", "noise=0.002", "controller.eps=0.02",
                 "reference.radius=1.5", "reference.omega=0.3", "reference.center=[0.5, -0.5]",
                 "reference.psi_end=-1.0", "reference.psi_duration=3.0", "params.x0=[-3.0, 0.2,"
                 " 3.5, -0.1, 0.3, 0.05]", "mismatch.Nrr=0.5",
                 disturbances=[{**wrench[0], "value": [-2.0, 0.5, -0.05]}, wrench[1]]),
    ]


def test_mixed_batch_every_member_matches_its_own_run():
    scs = _mixed_batch()
    ks = run_kernel(scs)
    gs = [mjdob.run(sc) for sc in scs]
    for k, g in zip(ks, gs):
        assert_matches(k, g)
    assert {k.spec["controller"]["use_estimate"] for k in ks} == {"none", "continuous", "events"}
    assert sum(int(np.sum(k.event)) for k in ks) >= 4
    # the comparison is sharp: a member with another seed is not its neighbour's run
    other = mjdob.run(scenario("ucat-paper-events", 5.0, "seed=4", "mismatch.a11=0.2",
                               "mismatch.m=-0.1", "controller.K=[1.5, 2.5, 3.0]",
                               "controller.eps=0.03",
                               "noise=[0.001, 0.002, 0.001, 0.002, 0.0005, 0.001]"))
    assert mismatches(ks[1], other)
    assert mismatches(ks[0], gs[3])


def test_higher_order_bdo_batch():
    """The general BDO chain (4) with k = 2 and k = 3: w_hat holds w, w', (w'')."""
    for poles, x0 in (([-5.0, -6.0], [0.01, -0.02, 0.0, 0.0, 0.0, 0.001]),
                      ([-4.0, -5.0, -6.0], None)):
        sets = [f"observer.order={len(poles)}", f"observer.poles={poles}"]
        if x0:
            sets.append(f"observer.x0={x0}")
        scs = [scenario("ucat-paper", 4.0, *sets),
               scenario("ucat-paper-events", 4.0, *sets, "seed=5", "mismatch.a22=0.3"),
               scenario("ucat-flatness", 4.0, *sets, "seed=2")]
        ks = run_kernel(scs[:2]) + run_kernel(scs[2:])   # one group per controller type
        for k, sc in zip(ks, scs):
            g = mjdob.run(sc)
            assert g.w_hat.shape[1] == 3 * len(poles)
            assert_matches(k, g)


def test_no_observer_and_flatness_batch():
    """observer.type = none (the controller gets zeros), and (18) with per-member poles
    and estimate use."""
    scs = [scenario("ucat-paper", 4.0, "observer.type=none"),
           scenario("ucat-paper-events", 4.0, "observer.type=none", "seed=9")]
    fl = [scenario("ucat-flatness", 4.0),
          scenario("ucat-flatness", 4.0, "controller.poles=[-1.0, -3.0]",
                   "controller.use_estimate=none", "seed=1", "mismatch.m=0.2"),
          scenario("ucat-flatness", 4.0, "controller.poles=[-2.5, -2.5]",
                   "observer.poles=[-10.0]", "noise=0.001")]
    for group in (scs, fl):
        for k, sc in zip(run_kernel(group), group):
            assert_matches(k, mjdob.run(sc))


def test_diverging_members_fail_like_their_own_runs():
    """A member beyond the validity bound and one whose velocity diverges inside the
    physics steps stop at the generic loop's tick with its status and words; the others
    finish."""
    kick = [{"kind": "step", "channel": "wrench", "time": 0.503, "value": [1e8, 0.0, 0.0]}]
    scs = [scenario("ucat-paper", 3.0),
           scenario("ucat-paper", 3.0, "disturbances.0.value=[0.0, 0.0, 1e3]", "seed=1"),
           scenario("ucat-paper-events", 3.0, "seed=2"),
           scenario("ucat-paper", 3.0, "seed=3", disturbances=kick),
           scenario("ucat-paper-nodob", 3.0, "disturbances.0.value=[1e4, 0.0, 0.0]")]
    ks = run_kernel(scs)
    gs = [mjdob.run(sc) for sc in scs]
    for k, g in zip(ks, gs):
        assert_matches(k, g)
    assert [k.status for k in ks] == ["ok", "failed", "ok", "failed", "failed"]
    assert len(ks[0].t) == len(ks[2].t) == 301
    assert "|r|" in ks[1].failure and "validity bound" in ks[1].failure and len(ks[1].t) == 7
    assert "ucat: velocity diverged" in ks[3].failure and len(ks[3].t) == 51
    assert "|u|" in ks[4].failure


def test_kernel_runs_are_bit_for_bit_deterministic():
    scs = _mixed_batch()[1:]
    a, b = run_kernel(scs), run_kernel(scs)
    for ra, rb in zip(a, b):
        assert ra.status == rb.status and ra.failure == rb.failure
        for name in ra.arrays:
            assert np.array_equal(ra.arrays[name], rb.arrays[name], equal_nan=True), name


def test_every_keeps_rows_0_k_2k_and_the_last():
    scs = [scenario("ucat-paper-events", 2.0, "seed=1"),
           scenario("ucat-paper", 2.0, "disturbances.0.value=[0.0, 0.0, 1e3]")]
    full = run_kernel(scs)
    sparse = run_kernel(scs, every=7)
    n = len(full[0].t)
    keep = list(range(0, n, 7)) + ([n - 1] if (n - 1) % 7 else [])
    assert np.allclose(sparse[0].t, np.arange(n)[keep] * scs[0].dt_control)
    for f, s in zip(full, sparse):
        assert f.status == s.status and f.failure == s.failure
        rows = [i for i in keep if i < len(f.t)]
        for name in f.arrays:
            if name != "event":
                assert np.array_equal(s.arrays[name], f.arrays[name][rows], equal_nan=True), name
        # a kept row counts the events of the ticks since the previous kept row
        starts = [0] + [r + 1 for r in rows[:-1]]
        assert [int(f.event[a:r + 1].sum()) for a, r in zip(starts, rows)] == s.event.tolist()
    assert full[1].status == "failed" and len(sparse[1].t) == 1  # rows 0 (and 7 not reached)


def test_plants_hold_the_final_state_after_a_run():
    sc = scenario("ucat-paper-events", 1.0, "seed=4")
    generic = build(sc)
    run_loop(sc, generic, None)
    parts = build(sc)
    run_group(kernel, [parts], [sc])
    a, b = parts.plant, generic.plant
    for name in ("qpos", "qvel", "ctrl", "qfrc_applied", "xfrc_applied", "time"):
        assert np.allclose(getattr(a.data, name), getattr(b.data, name), rtol=1e-9,
                           atol=1e-12), name
    assert (a.k, a.t) == (b.k, b.t)


def test_supports_only_what_the_kernel_implements():
    for name in ("ucat-paper", "ucat-paper-events", "ucat-paper-nodob", "ucat-flatness"):
        sc = mjdob.get_scenario(name)
        assert kernel.supports(build(sc), sc)
    sc = mjdob.get_scenario("ucat-paper")
    parts = build(sc)
    ref_class = type(parts.reference)
    # the class itself, not its name: a subclass may change the rows, whatever it is called
    for name in ("Circle", "Spiral"):
        parts.reference.__class__ = type(name, (ref_class,), {})
        assert not kernel.supports(parts, sc)
    parts.reference.__class__ = ref_class
    assert kernel.supports(parts, sc)
    hvac = mjdob.get_scenario("hvac-paper")
    assert not kernel.supports(build(hvac), hvac)
    assert kernel.group_key(sc) == ()


#: sensor and actuator models (mjdob/sensors, actuators) in the compiled loop: every
#: field, per-channel values, both controllers, with an estimate and without
PERTURBED = {
    "every sensor field": ("ucat-paper", "sensor.delay=0.046", "sensor.bias=0.001",
                           "sensor.quantum=0.001", "sensor.dropout=0.05",
                           "sensor.outlier_prob=0.02", "sensor.outlier_size=0.1",
                           "noise=0.001"),
    "per-channel delays and range": ("ucat-paper-events", "sensor.delay=[0.01, 0, 0.02, 0, 0,"
                                     " 0.004]", "actuator.low=[-30, -30, -3]",
                                     "actuator.high=[30, 30, 3]"),
    "actuator rate and delay": ("ucat-paper-nodob", "actuator.rate=[200, 200, 20]",
                                "actuator.delay=[0.004, 0.01, 0.002]"),
    "feedback linearization, both": ("ucat-flatness", "sensor.delay=0.01",
                                     "sensor.dropout=0.1", "actuator.rate=1e3"),
}


@pytest.mark.parametrize("case", sorted(PERTURBED))
def test_sensor_and_actuator_models_match_the_generic_loop(case):
    name, *sets = PERTURBED[case]
    sc = scenario(name, 4.0, *sets)
    k, = run_kernel([sc])
    g = mjdob.run(sc)
    assert g.ok and k.engine == "kernel"
    assert_matches(k, g, sc, case)
    if sc.actuator.active:
        assert "u_cmd" in k.arrays and not np.array_equal(k.arrays["u_cmd"], k.u)


def test_a_batch_of_members_with_different_sensors_and_actuators():
    """Delay rings of different lengths in one group (padded to the longest), members
    with and without random draws, one with every channel ideal."""
    sets = [("sensor.delay=0.004", "actuator.rate=1e4"),
            ("sensor.delay=0.03", "sensor.dropout=0.2", "actuator.delay=0.01", "seed=4"),
            ("sensor.bias=[0.01, 0, 0, 0, 0, 0]", "actuator.high=[20, 20, 2]", "seed=9",
             "mismatch.m=0.1"),
            ("sensor.quantum=0.0", "sensor.bias=0.0001", "actuator.low=-1e9", "seed=2")]
    scs = [scenario("ucat-paper", 3.0, *s) for s in sets]
    for k, sc in zip(run_kernel(scs), scs):
        assert_matches(k, mjdob.run(sc), sc, str(sc.sensor))


DRIFTS = {
    "ramp, sine and step on two parameters": (
        "drift.0.param=a22", "drift.0.shape=ramp", "drift.0.start=1", "drift.0.duration=2",
        "drift.0.amount=0.3", "drift.1.param=Yvv", "drift.1.shape=sine", "drift.1.period=1.5",
        "drift.1.amount=0.2", "drift.2.param=a22", "drift.2.amount=-0.1", "drift.2.start=3"),
    "every eq. (28) parameter, with sensor and actuator": (
        *(f"drift.{i}.param={p}" for i, p in enumerate(("a11", "a22", "a33", "Xuu", "Yvv",
                                                        "Nrr"))),
        *(f"drift.{i}.amount={0.05 * (i + 1)}" for i in range(6)),
        *(f"drift.{i}.start={0.5 * (i + 1)}" for i in range(6)),
        "sensor.delay=0.01", "actuator.rate=[1e4, 1e4, 1e3]"),
}


@pytest.mark.parametrize("case", sorted(DRIFTS))
def test_drift_of_the_hydrodynamic_parameters_matches_the_generic_loop(case):
    """The drift schedule (mjdob/drift's own functions, jitted) in the compiled loop; the
    recorded theta too."""
    sc = scenario("ucat-paper", 4.0, *DRIFTS[case])
    k, = run_kernel([sc])
    g = mjdob.run(sc)
    assert g.ok and k.engine == "kernel" and "theta" in k.arrays
    assert_matches(k, g, sc, case)
    assert np.ptp(k.arrays["theta"], axis=0).min() > 0      # every parameter moved


def test_a_batch_of_members_drifting_different_parameters():
    """Members of one kernel call with different schedules (terms padded); run_batch puts
    members with other drifting parameters (other theta columns) in other groups."""
    scs = [scenario("ucat-paper", 3.0, "drift.0.param=Nrr", "drift.0.amount=0.2",
                    "drift.1.param=a11", "drift.1.shape=ramp", "drift.1.duration=1",
                    "drift.1.amount=0.3"),
           scenario("ucat-paper", 3.0, "drift.0.param=Nrr", "drift.0.shape=sine",
                    "drift.0.period=1", "drift.0.amount=0.5", "drift.1.param=a11",
                    "drift.1.amount=-0.2", "drift.1.start=1", "seed=3"),
           scenario("ucat-paper-nodob", 3.0, "drift.0.param=Xuu", "drift.0.shape=ramp",
                    "drift.0.duration=2", "drift.0.amount=1.0")]
    for k, sc in zip(run_kernel(scs[:2]), scs[:2]):
        assert_matches(k, mjdob.run(sc), sc, str(sc.drift))
    other = scenario("ucat-paper-nodob", 3.0, "drift.0.param=Xuu", "drift.0.shape=ramp",
                     "drift.0.duration=2", "drift.0.amount=1.0")
    from mjdob.batch import group_key
    assert group_key(other) != group_key(scs[0]) == group_key(scs[1])
    parts = [build(sc) for sc in scs + [other]]
    assert all(kernel.supports(pt, sc) for pt, sc in zip(parts, scs + [other]))


@pytest.mark.parametrize("sets", [
    ("drift.0.param=m", "drift.0.shape=ramp", "drift.0.start=0.5", "drift.0.duration=1",
     "drift.0.amount=0.3"),
    ("drift.0.param=Iz", "drift.0.shape=step", "drift.0.start=1", "drift.0.amount=-0.4",
     "drift.1.param=a22", "drift.1.amount=0.5", "drift.1.start=0.5"),
], ids=["m ramp", "Iz step with a22"])
def test_drift_of_mass_or_inertia_matches_the_generic_loop(sets):
    """The rigid body's m and Iz in the member's own MuJoCo model copy, mj_setConst and
    stat.meaninertia from compiled code (kernels/ucat.rigid_body, as
    UCATPlant.set_true_params); the shared model is left as it was, and the copy gets
    its built values back after the run."""
    from mjdob.paths import shared_model  # noqa: F401  (the cache the plants share)
    sc = scenario("ucat-paper", 3.0, *sets)
    parts = build(sc)
    assert kernel.unsupported(parts, sc) is None
    shared = parts.plant.model
    before = shared.body_mass.copy()
    k, = run_group(kernel, [parts], [sc])
    g = mjdob.run(sc)
    assert g.ok and k.engine == "kernel"
    assert_matches(k, g, sc, str(sets))
    assert np.ptp(k.arrays["theta"], axis=0).min() > 0
    np.testing.assert_array_equal(shared.body_mass, before)
    own = parts.plant.model
    assert own is not shared and own.body_mass[parts.plant.body] == parts.plant.p.m


#: the BDO's forms and holds (observers/bdo_tick, one tick for every kernel) and the event
#: controller's minimum dwell, in the compiled loop
FORMS = {
    "current, poles in s": ("ucat-paper", "observer.form='current'"),
    "current, poles_z, order 2": ("ucat-paper", "observer.form='current'", "observer.order=2",
                                  "observer.poles_z=[0.6, 0.7]", "observer.x0=[0, 0, 0, 0, 0, 0]"),
    "predictive, zoh": ("ucat-paper", "observer.hold='zoh'"),
    "current, zoh, events": ("ucat-paper-events", "observer.form='current'",
                             "observer.hold='zoh'"),
    "min_dwell": ("ucat-paper", "controller.eps=0.01", "controller.min_dwell=1.0"),
}


@pytest.mark.parametrize("case", sorted(FORMS))
def test_observer_forms_and_min_dwell_match_the_generic_loop(case):
    name, *sets = FORMS[case]
    sc = scenario(name, 10.0, *sets)
    k, = run_kernel([sc])
    g = mjdob.run(sc)
    assert g.ok and k.engine == "kernel" and g.engine == "numpy"
    assert_matches(k, g, sc, case)
    if "min_dwell" in case:     # the dwell held back an event that eps alone would take
        def gaps(r):
            return np.diff(r.t[r.event > 0])
        free, = run_kernel([scenario(name, 10.0, "controller.eps=0.01")])
        assert gaps(free).min() < 1.0 <= gaps(k).min() + 1e-9 and len(gaps(k)) >= 2


def test_a_batch_of_members_in_different_forms():
    """One kernel call, members of both forms and holds (the per-member flags of
    BDOArrays), each reproducing its own generic-loop run."""
    scs = [scenario("ucat-paper", 3.0), scenario("ucat-paper", 3.0, "observer.form='current'"),
           scenario("ucat-paper", 3.0, "observer.hold='zoh'", "seed=2"),
           scenario("ucat-paper", 3.0, "observer.form='current'", "observer.hold='zoh'",
                    "mismatch.a22=0.2")]
    runs = run_kernel(scs)
    for k, sc in zip(runs, scs):
        assert_matches(k, mjdob.run(sc), sc, f"{sc.observer.form}/{sc.observer.hold}")
    assert not np.array_equal(runs[0].w_hat, runs[1].w_hat)    # the forms did differ


JET = {"kind": "current", "channel": "wrench", "speed": 0.1, "direction": 0.3,
       "center": [0.0, 1.0], "width": 1.5}
UNIFORM = {"kind": "current", "channel": "wrench", "speed": 0.05, "direction": -2.0}


@pytest.mark.parametrize("extra", [
    ([JET], ()),
    ([JET, UNIFORM], ("drift.0.param=Xuu", "drift.0.shape=ramp", "drift.0.duration=2",
                      "drift.0.amount=0.5", "sensor.delay=0.01")),
], ids=["a jet", "jet and uniform, Xuu drifting, delayed sensor"])
def test_water_currents_match_the_generic_loop(extra):
    """The state-dependent current (plants/ucat_flow: the generic loop's own functions,
    jitted) at every physics step, recorded in d as applied; with drift of Xuu the force
    follows the drifting damping."""
    terms, sets = extra
    base = scenario("ucat-paper", 4.0, *sets)
    sc = mjdob.from_spec({**base.to_dict(),
                          "disturbances": [*base.to_dict()["disturbances"], *terms]})
    k, = run_kernel([sc])
    g = mjdob.run(sc)
    assert g.ok and k.engine == "kernel"
    assert_matches(k, g, sc, str(terms))
    calm, = run_kernel([base])
    assert np.max(np.abs(k.d - calm.d)) > 0.5     # the current was felt (N)
