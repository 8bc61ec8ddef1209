"""The compiled HVAC closed loop (mjdob.kernels.hvac) against the generic loop (mjdob.run):
the same rows, status, failure and events for the paper scenarios, mixed batches,
diverging members, every-k recording, chunking and member threads."""
import dataclasses

import numpy as np
import pytest

import mjdob
from mjdob.kernels import driver
from mjdob.kernels import hvac as K
from mjdob.references import Constant
from mjdob.scenario import from_spec
from mjdob.sim import build
from equivalence import assert_same_run

pytest.importorskip("numba")


@pytest.fixture(autouse=True)
def generic_loop_for_mjdob_run(monkeypatch):
    """mjdob.run is the reference: the generic loop, also where it would pick a kernel."""
    monkeypatch.setenv("MJDOB_KERNELS", "0")


def short(name, horizon, *overrides):
    """A named scenario shortened to ``horizon`` s, every tick recorded."""
    sc = mjdob.get_scenario(name)
    keep_all = ["record_period=0"] if "record_period" in sc.to_dict() else []
    return mjdob.apply_overrides(sc, [f"horizon={horizon}", *keep_all, *overrides])


def with_terms(sc, *terms, **fields):
    """``sc`` with disturbance terms appended (and top-level fields replaced)."""
    spec = sc.to_dict()
    spec["disturbances"] = spec["disturbances"] + list(terms)
    spec.update(fields)
    return from_spec(spec)


def kernel_runs(scenarios, every=1):
    parts = [build(sc) for sc in scenarios]
    assert all(K.supports(pt, sc) for pt, sc in zip(parts, scenarios))
    try:
        return driver.run_group(K, parts, scenarios, every=every)
    finally:
        for pt in parts:
            pt.plant.close()


def assert_matches_generic(scenarios, every=1):
    """Every member of one kernel group matches its own mjdob.run; returns both lists."""
    got = kernel_runs(scenarios, every)
    want = [mjdob.run(sc) for sc in scenarios]
    for g, w in zip(got, want):
        assert_same_run(g, w)
    return got, want


def assert_identical(a, b):
    assert (a.status, a.failure) == (b.status, b.failure)
    for name in a.arrays:
        assert np.array_equal(a.arrays[name], b.arrays[name]), name


# reference end and load step inside a short horizon, so both branches are exercised
PAPER = ("reference.duration=600.0", "disturbances.1.time=300.0")


@pytest.mark.parametrize("name", ["hvac-paper", "hvac-paper-nodob"])
def test_paper_scenario_matches_generic_loop(name):
    (res,), _ = assert_matches_generic([short(name, 1200.0, *PAPER)])
    assert res.ok and len(res.t) == 12001
    assert 0 < res.saturated.sum() < len(res.t)   # the limit is hit, and left


def test_substeps_and_a_longer_period_match_generic_loop():
    """dt_physics a divisor of dt_control: 20 RK4 steps per tick, load held per step."""
    assert_matches_generic([short("hvac-paper", 1800.0, *PAPER, "dt_control=1.0",
                                  "dt_physics=0.05")])


@pytest.mark.parametrize("order, poles", [
    (2, [-0.004, -0.005, -0.006, -0.007]),
    (3, [-0.001, -0.0012, -0.0014, -0.0016, -0.0018])])
def test_higher_order_eso_matches_generic_loop(order, poles):
    """The general-N ESO step. Faster poles make a higher-order ESO so ill-conditioned that
    the summation order of its products (BLAS in the generic loop) shows above 1e-9; the
    next test checks those bit for bit instead."""
    x0 = [27.0, 27.0, 30.0 / 3600] + [0.0] * (order - 1)
    sc = short("hvac-paper", 600.0, *PAPER, f"observer.order={order}",
               f"observer.poles={poles}", f"observer.x0={x0}")
    (res,), _ = assert_matches_generic([sc])
    assert res.w_hat.shape == (6001, order) and res.x_hat.shape == (6001, 2)


def _plain_matvec(A, x):
    out = np.empty(A.shape[0])
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += float(A[i, j]) * float(x[j])
        out[i] = acc
    return out


class _PlainDot:
    """numpy, except that dot sums its products left to right (as the kernel does)."""

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def dot(a, b):
        return sum(float(p) * float(q) for p, q in zip(a, b))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_bit_identical_when_the_generic_loop_sums_in_the_kernel_order(order, monkeypatch):
    """The only difference from the generic loop is the order in which BLAS sums the
    ESO's matrix-vector products and the gain dot product of (18): with those summed left
    to right in Python, every array is bit-identical, even for a wildly ill-conditioned
    high-order ESO (fast poles, a wrong initial estimate)."""
    from mjdob.controllers import flatness
    from mjdob.observers.eso import ESO

    def update(self, y, u, dt):
        if dt != self._T:
            self._discretize(dt)
        y = np.asarray(y, float)
        y_mid = 0.5 * (self.y_prev + y)
        vec = self.sys.g(y_mid, u) + self.L[:, 0] * y_mid[0]
        self.x_hat = _plain_matvec(self.Phi, self.x_hat) + _plain_matvec(self.Gamma, vec)
        self.y_prev = y

    monkeypatch.setattr(ESO, "update", update)
    monkeypatch.setattr(flatness, "np", _PlainDot())
    poles = [-0.05 - 0.01 * i for i in range(order + 2)]
    sc = with_terms(short("hvac-paper", 300.0, *PAPER, f"observer.order={order}",
                          f"observer.poles={poles}",
                          f"observer.x0={[27.0, 27.0] + [0.0] * order}", "noise=[0.01]",
                          "mismatch.C1=0.1", "mismatch.Ts=-0.05"),
                    {"kind": "ou", "channel": "w", "std": 0.002, "tau": 30.0})
    got, want = kernel_runs([sc])[0], mjdob.run(sc)
    assert got.ok and want.ok
    assert_identical(got, want)


def mixed_batch(horizon=300.0):
    base = short("hvac-paper", horizon, *PAPER)
    ou = {"kind": "ou", "channel": "w", "std": 0.002, "tau": 30.0}
    white = {"kind": "white", "channel": "w", "std": 0.001}
    return [
        base,
        with_terms(mjdob.apply_overrides(base, ["seed=1", "noise=[0.02]"]), ou),
        mjdob.apply_overrides(base, [
            "mismatch.C1=0.2", "mismatch.R=-0.1", "mismatch.Ro=0.15", "mismatch.To=0.05",
            "controller.poles=[-0.001, -0.0012]", "controller.use_estimate=none",
            "observer.poles=[-0.01, -0.012, -0.015]"]),
        with_terms(mjdob.apply_overrides(base, [
            "seed=2", "noise=[0.05]", "disturbances.0.value=0.02", "params.x0=[25.0, 26.0]",
            "observer.x0=[25.5, 26.5, 0.001]", "mismatch.cp=-0.1", "mismatch.C2=0.3"]), white),
    ]


def test_mixed_batch_every_member_matches_its_own_run():
    scs = mixed_batch()
    got, want = assert_matches_generic(scs)
    assert all(r.ok for r in got)
    # the test can fail: member 1 against its twin with another seed (noise, OU) does not
    other = mjdob.run(dataclasses.replace(scs[1], seed=7))
    with pytest.raises(AssertionError):
        assert_same_run(got[1], other)
    with pytest.raises(AssertionError):
        assert_same_run(got[0], want[2])


def test_diverging_member_fails_at_the_generic_tick_and_the_others_finish():
    base = short("hvac-paper", 30.0, *PAPER)
    scs = [base,
           mjdob.apply_overrides(base, ["disturbances.0.value=50.0"]),   # overheats
           mjdob.apply_overrides(base, ["mismatch.C1=-0.999"]),          # RK4 unstable
           mjdob.apply_overrides(base, ["seed=4", "noise=[0.01]"])]
    got, want = assert_matches_generic(scs)
    assert [r.status for r in got] == ["ok", "failed", "failed", "ok"]
    assert len(got[1].t) == 39 and len(got[2].t) == 4 and len(got[0].t) == 301
    assert got[1].failure.startswith("PlantFailure: diverged: |x1| = ")
    assert "exceeds the plant's validity bound 200 at t = 3.9 s" in got[1].failure


@pytest.mark.parametrize("overrides, failure", [
    # supply at Ts: the flatness map's guarded gain meets a huge load estimate
    (["params.x0=[17.0, 17.0]", "observer.x0=[17.0, 17.0, 1e300]"],
     "FloatingPointError: overflow encountered in scalar divide"),
    # 1000 unstable RK4 steps per tick overflow the state to inf/nan within one tick
    (["mismatch.C1=-0.9999", "dt_control=10.0", "dt_physics=0.01"],
     "PlantFailure: controller returned a non-finite input [nan] at t = 10 s")])
def test_non_finite_input_fails_like_the_generic_loop(overrides, failure):
    got, want = assert_matches_generic([short("hvac-paper", 60.0, *overrides)])
    assert got[0].failure == failure


def test_small_gain_guard_of_the_flatness_map_matches():
    """x1 a hair below Ts: the true gain cp/C1 (Ts - x1) is tiny and positive; the guard
    replaces it by -1e-9, which sends the supply to u_max instead of 0."""
    x0 = 17.0 - 5e-9
    (res,), _ = assert_matches_generic([short("hvac-paper", 2.0, f"params.x0=[{x0!r}, {x0!r}]",
                                             f"observer.x0=[{x0!r}, {x0!r}, 0.0]")])
    assert res.u[0, 0] == 5000.0 / 3600


def test_two_kernel_runs_are_bit_identical():
    scs = mixed_batch(120.0)
    for a, b in zip(kernel_runs(scs), kernel_runs(scs)):
        assert_identical(a, b)


def test_every_k_keeps_rows_0_k_2k_and_the_last():
    base = short("hvac-paper", 100.0, *PAPER)   # 1001 ticks; 1000 is no multiple of 7
    scs = [base, mjdob.apply_overrides(base, ["disturbances.0.value=50.0"])]  # fails at 39
    full = kernel_runs(scs)
    sparse = kernel_runs(scs, every=7)
    keep = np.r_[np.arange(0, 1001, 7), 1000]
    assert np.array_equal(sparse[0].t, keep * 0.1)
    kept_fail = keep[keep < 39]
    for s, f, ticks in ((sparse[0], full[0], keep), (sparse[1], full[1], kept_fail)):
        assert (s.status, s.failure) == (f.status, f.failure)
        for name in f.arrays:
            assert np.array_equal(s.arrays[name], f.arrays[name][ticks]), name
    assert_same_run(full[0], mjdob.run(base))


def test_chunks_and_member_threads_give_the_same_bits(monkeypatch):
    """Chunk boundaries carry the state (x, x_hat, y_prev, u_prev), also when recording
    every 7th tick; 16 members run on the member threads; each equals its own
    single-member kernel run."""
    scs = [mjdob.apply_overrides(sc, [f"seed={10 + i}"]) for i, sc in
           enumerate(mixed_batch(60.0) * 4)]
    whole = kernel_runs(scs)
    monkeypatch.setattr(driver, "CHUNK_BYTES", 8 * len(scs) * 123)   # 123 ticks a chunk
    chunked = kernel_runs(scs)
    sparse = kernel_runs(scs, every=7)                                # and every=7
    keep = np.r_[np.arange(0, 601, 7), 600]
    for i, sc in enumerate(scs):
        assert_identical(chunked[i], whole[i])
        for name, full in whole[i].arrays.items():
            assert np.array_equal(sparse[i].arrays[name], full[keep]), name
        if i % 5 == 0:
            assert_identical(kernel_runs([sc])[0], whole[i])


def test_a_thread_whose_members_all_fail_leaves_the_others_running(monkeypatch):
    """Members 0-7 (one member thread, two blocks) overheat; 8-15 run on, chunk after
    chunk, and match their own generic runs."""
    base = short("hvac-paper", 30.0, *PAPER)
    hot = mjdob.apply_overrides(base, ["disturbances.0.value=50.0"])
    scs = [hot] * 8 + [mjdob.apply_overrides(base, [f"seed={i}", "noise=[0.01]"])
                       for i in range(8)]
    monkeypatch.setattr(driver, "CHUNK_BYTES", 8 * len(scs) * 50)    # 50 ticks a chunk
    got = kernel_runs(scs)
    assert [len(r.t) for r in got] == [39] * 8 + [301] * 8
    assert_same_run(got[5], mjdob.run(hot))
    assert_same_run(got[13], mjdob.run(scs[13]))


def test_supports_only_the_hvac_components():
    sc = short("hvac-paper", 1.0)
    pt = build(sc)
    assert K.supports(pt, sc) and K.group_key(sc) == ()
    assert not K.supports(dataclasses.replace(pt, reference=Constant((20.0,))), sc)
    assert not K.supports(dataclasses.replace(pt, observer=None), sc)
    pt.controller.use = "events"
    assert not K.supports(pt, sc)
    from toy_plant import toy_spec
    toy = from_spec(toy_spec())
    assert not K.supports(build(toy), toy)


#: sensor and actuator models (mjdob/sensors, actuators) in the compiled loop
PERTURBED = {
    "every sensor field, rate and delay": (
        "sensor.delay=60", "sensor.bias=0.05", "sensor.quantum=0.1", "sensor.dropout=0.1",
        "sensor.outlier_prob=0.02", "sensor.outlier_size=0.5", "actuator.rate=0.01",
        "actuator.delay=30", "noise=0.02"),
    "range, a one-step delay": ("actuator.high=[2.5]", "sensor.delay=1"),
    "order 2, rate": ("observer.order=2", "observer.poles=[-0.01, -0.012, -0.014, -0.016]",
                      "observer.x0=[20, 20, 0, 0]", "actuator.rate=0.001"),
}


@pytest.mark.parametrize("case", sorted(PERTURBED))
def test_sensor_and_actuator_models_match_the_generic_loop(case):
    sc = short("hvac-paper", 900.0, *PERTURBED[case])   # 9000 ticks: the loop's 1.5 s
    (got,), (want,) = assert_matches_generic([sc])
    assert got.engine == "kernel" and want.ok
    if any(sc.actuator.rate) or any(sc.actuator.delay):
        assert not np.array_equal(got.arrays["u_cmd"], got.u)


def test_a_batch_with_different_sensor_delays_and_actuators():
    scs = [short("hvac-paper", 600.0, "sensor.delay=2", "actuator.rate=0.02"),
           short("hvac-paper", 600.0, "sensor.delay=120", "sensor.dropout=0.3",
                 "actuator.delay=10", "seed=5"),
           short("hvac-paper", 600.0, "sensor.quantum=0.05", "mismatch.Ro=0.1",
                 "actuator.high=[3.0]")]
    assert_matches_generic(scs)


def test_drift_matches_the_generic_loop():
    """Every drifting parameter (cp, C1, C2, R, Ro: steps, a ramp, a sine) through
    mjdob/drift's own schedule functions, jitted; theta recorded."""
    sets = [*(f"drift.{i}.param={p}" for i, p in enumerate(("cp", "C1", "C2", "R", "Ro"))),
            *(f"drift.{i}.amount={0.1 * (i + 1)}" for i in range(5)),
            *(f"drift.{i}.start={100.0 * (i + 1)}" for i in range(5)),
            "drift.1.shape=ramp", "drift.1.duration=150",
            "drift.5.param=R", "drift.5.shape=sine", "drift.5.period=300",
            "drift.5.amount=0.1"]
    sc = short("hvac-paper", 900.0, *sets)
    (got,), (want,) = assert_matches_generic([sc])
    assert got.engine == "kernel" and np.ptp(got.arrays["theta"], axis=0).min() > 0


def test_a_batch_of_members_with_different_drift_schedules():
    scs = [short("hvac-paper", 600.0, "drift.0.param=Ro", "drift.0.amount=-0.5",
                 "drift.0.start=300", "drift.1.param=R", "drift.1.amount=0.2"),
           short("hvac-paper", 600.0, "drift.0.param=Ro", "drift.0.shape=ramp",
                 "drift.0.duration=200", "drift.0.amount=0.3", "drift.1.param=R",
                 "drift.1.amount=-0.1", "drift.1.start=150", "drift.2.param=R",
                 "drift.2.amount=0.05", "seed=2")]
    assert_matches_generic(scs)


#: the ESO's discrete forms (observers/eso_tick) in the compiled loop; "current" designed
#: in s (z = exp(s T)) and in z, zero- and first-order holds
FORMS = {
    "predictive zoh": ("observer.hold='zoh'",),
    "predictive foh": ("observer.hold='foh'",),
    "current zoh": ("observer.form='current'",),
    "current foh, poles_z": ("observer.form='current'", "observer.hold='foh'",
                             "observer.poles_z=[0.2, 0.3, 0.4]"),
    "current, order 2": ("observer.form='current'", "observer.order=2",
                         "observer.poles=[-0.01, -0.012, -0.014, -0.016]",
                         "observer.x0=[20, 20, 0, 0]"),
}


@pytest.mark.parametrize("case", sorted(FORMS))
def test_observer_forms_match_the_generic_loop(case):
    # 5 min of the day (3,000 ticks): the generic loop's ESO forms cost ~0.4 ms a tick,
    # and this module runs four times in CI (the numeric paths)
    sc = short("hvac-paper", 300.0, *FORMS[case])
    (got,), (want,) = assert_matches_generic([sc])
    assert got.engine == "kernel" and want.engine == "numpy"
    base, = kernel_runs([short("hvac-paper", 300.0)])
    assert not np.array_equal(got.w_hat, base.w_hat)     # the form did change the estimate


def test_a_batch_of_members_in_different_forms():
    scs = [short("hvac-paper", 300.0), short("hvac-paper", 300.0, "observer.hold='foh'"),
           short("hvac-paper", 300.0, "observer.form='current'", "mismatch.R=0.1"),
           short("hvac-paper", 300.0, "observer.form='current'", "observer.hold='foh'")]
    assert_matches_generic(scs)


def test_the_designs_input_gain_matches_the_generic_loop():
    """controller.gain_scale and min_dT (HVACModel.input_gain) in the kernel: the zone
    starts 1 K above the supply air, so min_dT = 2 K is active at first and lets go as the
    zone warms; a batch mixes them with the paper's map. The test can fail: the same
    member without the settings gives other inputs."""
    base = short("hvac-paper", 150.0, *PAPER, "params.x0=[18.0, 19.0]",
                 "observer.x0=[18.0, 19.0, 0.0]", "mismatch.Ts=-0.1", "mismatch.cp=0.15")
    scs = [mjdob.apply_overrides(base, ["controller.gain_scale=1.7", "controller.min_dT=2.0"]),
           base, mjdob.apply_overrides(base, ["controller.gain_scale=0.6"]),
           mjdob.apply_overrides(base, ["controller.min_dT=0.5", "seed=3", "noise=[0.02]"])]
    got, want = assert_matches_generic(scs)
    assert all(r.ok for r in got)
    assert not np.array_equal(got[0].u, got[1].u) and not np.array_equal(got[2].u, got[1].u)
