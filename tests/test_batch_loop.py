"""run_loop_batch, the generic lockstep batch loop, against the scalar generic loop
(``mjdob.run(sc, engine="numpy")``) member by member: states within the derived tolerance of tests/equivalence.py, same
status, failure text, rows and event ticks — for mixed batches of every plant kind, and
for batches where one member diverges, overflows in its observer or reaches the AMB
controller's singularity while the others run on."""
from __future__ import annotations

import numpy as np
import pytest

import mjdob
from mjdob.batch_loop import run_loop_batch, supports_batch
from mjdob.controllers.base import Controller
from mjdob.observers.base import Estimate, Observer
from mjdob.signals import Batchable, ControlOutput
from mjdob.sim import build
from equivalence import assert_same_run as same_run

#: horizons that keep each batch to a few seconds on a loaded machine
SHORT = {"hvac": 600.0, "amb": 0.03, "ucat": 3.0}

#: members of one lockstep group per plant kind: seeds, mismatch, gains, estimate use,
#: noise, reference and (AMB) the plant engine differ
MIXED = {
    "ucat-paper": [[], ["seed=5", "mismatch.a11=0.2", "controller.use_estimate=none"],
                   ["controller.K=[1.5,2.5,2.0]", "controller.eps=0.03",
                    "controller.use_estimate=events"],
                   ["observer.poles=[-7.0]", "noise=0.001", "reference.radius=1.5", "seed=2"]],
    "ucat-flatness": [[], ["controller.use_estimate=none", "mismatch.Xuu=0.3"],
                      ["controller.poles=[-1.5,-3.0]", "params.m=21.0"]],
    "amb-paper": [[], ["controller.use_estimate=none"],
                  ["mismatch.m=0.1", "observer.poles=[-50.0,-150.0]", "controller.q2=[30.0]"],
                  ["params.engine=ode", "mismatch.kf=0.05"]],
    "hvac-paper": [[], ["controller.use_estimate=none"],
                   ["mismatch.C2=0.2", "noise=0.01", "seed=3"],
                   ["reference.end=22.0", "controller.poles=[-2.5e-4,-3e-4]",
                    "observer.x0=[27.0,26.0,0.001]"]],
}


def scenarios(name: str, variants, horizon: float | None = None):
    sc = mjdob.get_scenario(name)
    base = mjdob.apply_overrides(sc, [f"horizon={horizon or SHORT[sc.plant]}"])
    return [mjdob.apply_overrides(base, v) for v in variants]


def batch_run(scs):
    parts = [build(sc) for sc in scs]
    try:
        assert supports_batch(parts)
        return run_loop_batch(scs, parts)
    finally:
        for p in parts:
            p.plant.close()


def assert_same_run(got, want, what="", **how):
    """Within the derived tolerance (tests/equivalence.py); the same aliases, dtypes and
    metric names."""
    same_run(got, want, what=what, **how)
    assert got.aliases == want.aliases, what
    for key, ref in want.arrays.items():
        assert got.arrays[key].dtype == ref.dtype, (what, key)
    assert got.metrics.keys() == want.metrics.keys()


@pytest.mark.parametrize("name", sorted(MIXED))
def test_every_member_of_a_mixed_batch_matches_its_single_run(name):
    scs = scenarios(name, MIXED[name])
    results = batch_run(scs)
    singles = [mjdob.run(sc, engine="numpy") for sc in scs]
    for i, (got, want) in enumerate(zip(results, singles)):
        assert_same_run(got, want, f"member {i}")
    # the members really differ, and a member is not mistaken for another
    assert not np.allclose(results[1].x, singles[0].x, rtol=1e-9)
    assert not np.allclose(results[1].u, singles[0].u, rtol=1e-9)


def test_event_ticks_differ_between_members_of_an_event_batch():
    results = batch_run(scenarios("ucat-paper", MIXED["ucat-paper"]))
    counts = [int(r.event.sum()) for r in results]
    assert min(counts) > 0 and len(set(counts)) > 1, counts


@pytest.mark.parametrize("name", mjdob.scenarios.names())
def test_every_registered_scenario_as_a_batch_of_one(name):
    sc = mjdob.get_scenario(name)
    (sc,) = scenarios(name, [[]], {"hvac": 120.0, "amb": 0.01, "ucat": 1.0}[sc.plant])
    if sc.sensor.active or sc.actuator.active:   # generic loop only (mjdob/sensors, actuators)
        parts = [build(sc)]
        parts[0].plant.close()
        assert not supports_batch(parts)
        return
    (got,) = batch_run([sc])
    assert_same_run(got, mjdob.run(sc, engine="numpy"))


def test_a_diverging_member_stops_at_its_tick_and_the_others_run_on():
    """Member 1's BDO (pole -500 at T = 0.01 s) is unstable in discrete time: the robot
    leaves its validity bound at 0.09 s; members 0 and 2 are not disturbed by it."""
    scs = scenarios("ucat-paper", [[], ["observer.poles=[-500.0]"], ["seed=4"]], 1.0)
    results = batch_run(scs)
    singles = [mjdob.run(sc, engine="numpy") for sc in scs]
    assert [r.status for r in results] == ["ok", "failed", "ok"]
    assert "diverged" in results[1].failure and len(results[1].t) < len(results[0].t)
    for i, (got, want) in enumerate(zip(results, singles)):
        assert_same_run(got, want, f"member {i}")


def test_a_member_whose_observer_overflows_fails_alone():
    """The estimate is ignored (use_estimate = none), so member 1's unstable BDO overflows
    (a FloatingPointError in the batched update) while its robot is fine: that tick is
    redone member by member and only member 1 fails, with the single run's words."""
    scs = scenarios("ucat-paper-nodob", [[], ["observer.poles=[-500.0]"], ["seed=9"]], 5.5)
    results = batch_run(scs)
    singles = [mjdob.run(sc, engine="numpy") for sc in scs]
    assert results[1].failure.startswith("FloatingPointError: overflow")
    assert [r.status for r in results] == ["ok", "failed", "ok"]
    for i, (got, want) in enumerate(zip(results, singles)):
        assert_same_run(got, want, f"member {i}")


def test_a_member_at_the_amb_singularity_fails_alone():
    """Member 1's flux reference has the other sign: x4 must cross zero, where (25)
    divides by x4; the guard stops member 1 only."""
    scs = scenarios("amb-paper", [[], ["reference.x4=-1e-3"], ["seed=2", "mismatch.m=0.05"]],
                    0.02)
    results = batch_run(scs)
    singles = [mjdob.run(sc, engine="numpy") for sc in scs]
    assert [r.status for r in results] == ["ok", "failed", "ok"]
    assert "singularity" in results[1].failure
    for i, (got, want) in enumerate(zip(results, singles)):
        assert_same_run(got, want, f"member {i}")


def test_kept_rows_count_every_event():
    scs = [mjdob.apply_overrides(sc, ["record_period=0.07"])
           for sc in scenarios("ucat-paper-nodob", [[], ["seed=3", "controller.eps=0.04"]])]
    for got, sc in zip(batch_run(scs), scs):
        want = mjdob.run(sc, engine="numpy")
        assert_same_run(got, want)
        assert got.metrics["n_events"] == want.metrics["n_events"] > 0


class _Plain(Observer):
    """An observer with no batch support (a user's own, say)."""

    signals = mjdob.signals.Signals(("w_hat",), ("1",))

    def reset(self, y0, u0):
        self.w = np.zeros(3)

    def update(self, y, u, dt):
        pass

    def estimate(self):
        return Estimate(self.w.copy())


def test_supports_batch_needs_components_that_stack():
    a, b = scenarios("ucat-paper", [[], ["seed=1"]], 0.05)
    flat = scenarios("ucat-flatness", [[]], 0.05)[0]
    none = mjdob.apply_overrides(a, ["observer.type=none"])
    parts = [build(sc) for sc in (a, b, flat, none)]
    try:
        assert supports_batch(parts[:2])
        assert not supports_batch([parts[0], parts[2]])     # another controller
        assert not supports_batch([parts[0], parts[3]])     # observer and none
        parts[1].observer = _Plain()
        assert not supports_batch(parts[:2])                # an observer that cannot stack
        assert not supports_batch([])
    finally:
        for p in parts:
            p.plant.close()


def test_members_must_run_in_lockstep():
    scs = scenarios("ucat-paper", [[], ["horizon=0.2"]], 0.1)
    parts = [build(sc) for sc in scs]
    try:
        with pytest.raises(mjdob.ConfigError, match="lockstep"):
            run_loop_batch(scs, parts)
    finally:
        for p in parts:
            p.plant.close()


class _Push(Batchable, Controller):
    """A constant push ``gain`` (per member): a finite one, one the toy plant cannot take
    (it raises in its step), and NaN (a non-finite input)."""

    _batched = ("gain",)

    def __init__(self, gain: float):
        self.gain = gain

    def reset(self, t, y, est):
        pass

    def step(self, t, y, est):
        return ControlOutput(np.asarray(self.gain)[..., None] * np.ones(np.shape(y)[:-1] + (1,)))


def test_non_finite_inputs_and_plant_errors_fail_their_member_only():
    from toy_plant import toy_spec

    from mjdob.scenario import from_spec
    from mjdob.sim import finish, run_loop
    gains = [0.5, 1e7, float("nan"), -0.25]
    scs = [from_spec(toy_spec(observer={"type": "none"}, horizon=0.3, seed=i))
           for i in range(len(gains))]
    parts = [build(sc) for sc in scs]
    for p, g in zip(parts, gains):
        p.controller = _Push(g)
    results = run_loop_batch(scs, parts)
    def single(sc, g):
        p = build(sc)
        p.controller = _Push(g)
        return finish(run_loop(sc, p), p)   # what mjdob.run does around it
    singles = [single(sc, g) for sc, g in zip(scs, gains)]
    assert [r.status for r in results] == ["ok", "failed", "failed", "ok"]
    assert "exceeded" in results[1].failure and "non-finite input" in results[2].failure
    assert len(results[2].t) == 0 < len(results[1].t) < len(results[0].t)
    for i, (got, want) in enumerate(zip(results, singles)):
        assert_same_run(got, want, f"member {i}", sc=scs[i],
                        runner=lambda s, g=gains[i]: single(s, g))
