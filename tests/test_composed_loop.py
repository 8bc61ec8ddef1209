"""The composed compiled loop (mjdob/kernels/composed.py) on a fourth plant that declares
its ticks and has no kernel of its own: the double integrator of tests/toy_plant.py as
kind ``toy_compiled`` (PlantKind.compiled).

Compared with the generic loop (``engine="numpy"``, the independent reference: the
classes ToyPlant, ToyModel, BDO, FeedbackLinearization, Sensor, Actuator) within the
derived tolerance of tests/equivalence.py; planted bugs in a tick and in the loop must
fail that comparison; the loop run as plain Python (NUMBA_DISABLE_JIT=1, and the loop's
own py_func in-process) agrees with the compiled run; the belief ticks only ever see the
nominal record.
"""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mjdob
from equivalence import assert_same_run, differences
from mjdob.registry import PLANTS
from mjdob.scenario import from_spec
from toy_plant import toy_spec

HERE = Path(__file__).resolve().parent
SINE = [{"kind": "sine", "channel": "force", "amplitude": 1.0, "frequency": 2.0},
        {"kind": "step", "channel": "force", "value": 0.5, "time": 0.3}]
#: the issue's perturbed case: a delayed sensor and a rate-limited actuator
PERTURBED = {"sensor": {"delay": [0.004, 0.002]}, "actuator": {"rate": 40.0}}


def scenario(**fields):
    spec = toy_spec(plant="toy_compiled", disturbances=SINE, horizon=1.5,
                    mismatch={"gain": 0.2})
    spec.update(fields)
    return from_spec(spec)


@pytest.mark.parametrize("fields", [
    {},
    PERTURBED,
    {**PERTURBED, "observer": {"type": "bdo", "poles": [-15.0, -30.0], "order": 2},
     "noise": 0.001},
    {"observer": {"type": "bdo", "poles": [-20.0], "order": 1, "form": "current"},
     "controller": {"type": "fl", "use_estimate": "none"}},
    {"sensor": {"bias": [0.01, -0.02], "quantum": [0.001, 0.002], "dropout": [0.1, 0.2],
                "outlier_prob": [0.05, 0.0], "outlier_size": [0.05, 0.0]},
     "actuator": {"delay": 0.003, "low": -4.0, "high": 4.0, "rate": 60.0}, "seed": 7},
], ids=["plain", "delay+rate", "order2+noise", "current+none", "every-sensor+actuator"])
def test_composed_matches_generic_loop(fields):
    sc = scenario(**fields)
    got, want = mjdob.run(sc), mjdob.run(sc, engine="numpy")
    assert got.engine == "composed" and want.engine == "numpy" and want.ok
    assert_same_run(got, want, sc, "composed loop")
    assert np.ptp(got.arrays["w_hat"]) > 0.5     # the BDO tracked the sine and the step


def test_batch_members_each_match_their_generic_run():
    """20 members differing in mismatch, seed and BDO poles, in one group over two kernel
    threads: each member as its own generic-loop run."""
    scs = [scenario(**PERTURBED, seed=i, mismatch={"gain": 0.05 * i},
                    observer={"type": "bdo", "poles": [-10.0 - i], "order": 1},
                    horizon=0.5) for i in range(20)]
    got = mjdob.run_batch(scs)
    assert {r.engine for r in got} == {"composed"}
    for g, sc in zip(got, scs):
        assert_same_run(g, mjdob.run(sc, engine="numpy"), sc, f"member seed {sc.seed}")


def test_plant_failure_and_its_words():
    """The toy's own failure (|x1| beyond its limit) raised in its step: same tick, same
    words (the tick's failure_text), the record kept."""
    sc = scenario(params={"limit": 1.05, "x0": [1.0, 0.0]},
                  reference={"type": "constant", "value": 2.0})
    got, want = mjdob.run(sc), mjdob.run(sc, engine="numpy")
    assert want.status == "failed" and "exceeded 1.05" in want.failure
    assert got.engine == "composed"
    assert (got.status, got.failure, len(got.t)) == (want.status, want.failure, len(want.t))
    assert_same_run(got, want, sc, "failing run")


def _swap_tick(monkeypatch, side: str, **ticks):
    kind = PLANTS["toy_compiled"]
    part = dataclasses.replace(getattr(kind.compiled, side), **ticks)
    monkeypatch.setitem(PLANTS, "toy_compiled", dataclasses.replace(
        kind, compiled=dataclasses.replace(kind.compiled, **{side: part})))


def bug_flat_input(np_, x, v, w, u):
    """Planted: the estimate enters the flat map at 0.9 of its size."""
    u[0] = (v[0] - 0.9 * w[0]) / np_[0]


def test_planted_tick_bug_fails(monkeypatch):
    sc = scenario(**PERTURBED)
    want = mjdob.run(sc, engine="numpy")
    _swap_tick(monkeypatch, "belief", flat_input=bug_flat_input)
    got = mjdob.run(sc)
    assert got.engine == "composed"
    bad = differences(got, want, sc)
    assert any(b.startswith("x[") for b in bad), bad


def _python_loop(monkeypatch, **patch):
    """The loop's own source as plain Python in this process (its py_func), with the
    components' plain ticks behind the function numbers (cfuncs._PY), as under
    NUMBA_DISABLE_JIT=1 (which the subprocess test sets for real)."""
    from mjdob.kernels import cfuncs, composed
    monkeypatch.setattr(cfuncs, "jit_disabled", lambda: True)
    monkeypatch.setattr(composed, "run_members",
                        getattr(composed.run_members, "py_func", composed.run_members))
    for name, fn in patch.items():
        monkeypatch.setattr(composed, name, fn)


def bug_fl_virtual(q, orders, Y, R, v):
    """Planted in the loop's controller step: the gains of eq. (18) swapped."""
    n_out, r_max = q.shape
    for i in range(n_out):
        r = orders[i]
        acc = 0.0
        for j in range(r):
            acc += q[i, r - 1 - j] * (Y[i * r_max + j] - R[j * n_out + i])
        v[i] = R[r * n_out + i] - acc


def test_python_loop_agrees_and_planted_loop_bug_fails(monkeypatch):
    sc = scenario(**PERTURBED, horizon=0.5)
    want = mjdob.run(sc, engine="numpy")
    jitted = mjdob.run(sc)
    _python_loop(monkeypatch)
    plain = mjdob.run(sc)
    assert plain.engine == jitted.engine == "composed"
    assert_same_run(plain, jitted, sc, "py_func loop against the compiled one")
    assert_same_run(plain, want, sc, "py_func loop against the generic loop")
    _python_loop(monkeypatch, fl_virtual=bug_fl_virtual)
    assert differences(mjdob.run(sc), want, sc)


def test_belief_ticks_see_only_the_nominal_record(monkeypatch):
    """The boundary in compiled code: every belief tick's record is the nominal gain,
    never the true one (mismatch 0.2), and the truth step gets the true gain."""
    import toy_plant as tp
    seen = {"belief": set(), "truth": set()}

    def spy(fn, side):
        def tick(rec, *args):
            seen[side].add(float(rec[0]))
            fn(rec, *args)
        tick.__qualname__ = f"spy_{fn.__name__}"
        return tick
    _swap_tick(monkeypatch, "belief", drift=spy(tp.toy_drift, "belief"),
               flat_input=spy(tp.toy_flat_input, "belief"),
               flat_outputs=spy(tp.toy_flat_outputs, "belief"),
               state_from=spy(tp.toy_state_from, "belief"))
    _swap_tick(monkeypatch, "truth", step=spy(tp.toy_step, "truth"))
    _python_loop(monkeypatch)
    res = mjdob.run(scenario(horizon=0.2))
    assert res.engine == "composed" and res.ok
    assert seen == {"belief": {1.0}, "truth": {1.2}}


_NOJIT = """
import json, sys
sys.path.insert(0, {tests!r})
import numba
assert numba.config.DISABLE_JIT
import mjdob
import toy_plant  # registers toy_compiled
from mjdob.scenario import from_spec
res = mjdob.run(from_spec(json.loads({spec!r})))
res.save({out!r})
print(res.engine)
"""


def test_no_jit_run_agrees_with_compiled(tmp_path):
    """With NUMBA_DISABLE_JIT=1 the same loop and ticks run as plain Python (no cfunc, no
    intrinsic) and agree with the compiled run within the derived tolerance."""
    sc = scenario(**PERTURBED, horizon=0.5)
    out = tmp_path / "nojit"
    code = _NOJIT.format(tests=str(HERE), spec=json.dumps(sc.to_dict()), out=str(out))
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "composed"
    plain = mjdob.Result.load(out)
    jitted = mjdob.run(sc)
    assert plain.engine == jitted.engine == "composed"
    assert_same_run(plain, jitted, sc, "NUMBA_DISABLE_JIT run against the compiled one")


def test_unsupported_configurations_take_the_generic_loop(capsys):
    """An option the composed loop has no code for: one line on stderr, engine numpy."""
    from mjdob.kernels import jitcache
    jitcache._TOLD.clear()
    sc = scenario(observer={"type": "none"}, controller={"type": "fl",
                                                         "use_estimate": "none"})
    res = mjdob.run(sc)
    assert res.engine == "numpy" and res.ok
    err = capsys.readouterr().err
    assert "toy_compiled runs with no observer (the composed loop runs the BDO, the ESO and a " \
           "CompiledObserver) take the generic loop, about 50x slower" in err  # its figure
    res = mjdob.run(scenario(), controller=lambda t, y, est, ref: [-y[0] - y[1]])
    assert res.engine == "numpy" and res.ok
    assert "runs with the controller 'fl' (" in capsys.readouterr().err


# ---- a user's controller as a function pair (mjdob/controllers/compiled.py) ------------
def pd_start(params, state, y, w):
    state[0] = 0.0   # ticks so far


def pd_step(params, state, c, y, w, R, u):
    """Eq. (18) for the double integrator written by hand: v = r'' - q0 (x1 - r) -
    q1 (x2 - r'), u = (v - w) / gain; params (q0, q1, nominal gain)."""
    v = R[2] - (params[0] * (y[0] - R[0]) + params[1] * (y[1] - R[1]))
    u[0] = (v - w[0]) / params[2]
    state[0] = state[0] + 1.0


@dataclasses.dataclass(frozen=True)
class PDParams:
    q: tuple[float, float] = (2.0, 3.0)   # poles -1, -2: the toy's fl default


def _pd(params, nominal, reference):
    from mjdob.controllers.compiled import CompiledController
    return CompiledController(reference, pd_start, pd_step,
                              [*params.q, nominal.p.gain], state_size=1, m=1, order=2)


@pytest.fixture
def pd_registered(monkeypatch):
    from mjdob.registry import Component
    kind = PLANTS["toy_compiled"]
    monkeypatch.setitem(PLANTS, "toy_compiled", dataclasses.replace(
        kind, controllers={**kind.controllers, "pd_user": Component(PDParams, _pd)}))


def test_user_controller_runs_in_the_composed_loop(pd_registered):
    """The function pair in the composed loop against the built-in FeedbackLinearization
    with the same gains on the generic loop (an independent implementation of the same
    law), and against itself on the generic loop."""
    sc = scenario(**PERTURBED, controller={"type": "pd_user"})
    got, loop = mjdob.run(sc), mjdob.run(sc, engine="numpy")
    assert got.engine == "composed" and loop.engine == "numpy" and loop.ok
    assert_same_run(got, loop, sc, "user controller, composed vs generic loop")
    fl = scenario(**PERTURBED)
    want = mjdob.run(fl, engine="numpy")
    assert_same_run(got, want, fl, "user controller against the built-in (18)")


# ---- a user's observer as a function pair (mjdob/observers/compiled.py) ---------------
def lp_start(params, state, y, w, xh):
    """No estimate yet; the state estimate is the first measurement."""
    state[0] = 0.0
    w[0] = 0.0
    xh[0], xh[1] = y[0], y[1]


def lp_step(params, state, T, u, y_prev, y, f0, fm, f1, w, xh):
    """w_hat: the measured acceleration over the period less the nominal drift's
    (trapezoid), low-passed with params[0] = 1 - e^{-l T}; x_hat: the period's
    prediction from y_prev with the midpoint drift and the new estimate."""
    r = (y[1] - y_prev[1]) / T - 0.5 * (f0[1] + f1[1])
    state[0] = state[0] + params[0] * (r - state[0])
    w[0] = state[0]
    xh[0] = y_prev[0] + T * fm[0]
    xh[1] = y_prev[1] + T * (fm[1] + w[0])


def _lp_observer(spec, nominal):
    import math
    from mjdob.observers.compiled import CompiledObserver
    bandwidth = -float(spec.poles[0])
    return CompiledObserver(nominal, lp_start, lp_step, [0.0], state_size=1, order=1,
                            x_size=2, on_period=lambda T: [1.0 - math.exp(-bandwidth * T)])


@pytest.fixture
def lp_registered(monkeypatch):
    from mjdob.observers.spec import ObserverSpec
    from mjdob.registry import OBSERVERS, Component
    monkeypatch.setitem(OBSERVERS, "toy_lp", Component(ObserverSpec, _lp_observer))


LP = {"observer": {"type": "toy_lp", "poles": [-30.0], "order": 1}}


@pytest.mark.parametrize("fields", [LP, {**LP, **PERTURBED, "noise": 0.0005}],
                         ids=["plain", "delay+rate+noise"])
def test_user_observer_runs_in_the_composed_loop(fields, lp_registered):
    """The function pair called by address in the composed loop against the same pair
    called jitted by CompiledObserver in the generic loop (whose drift is ToyModel's)."""
    sc = scenario(**fields)
    got, want = mjdob.run(sc), mjdob.run(sc, engine="numpy")
    assert got.engine == "composed" and want.engine == "numpy" and want.ok
    assert_same_run(got, want, sc, "user observer, composed vs generic loop")
    assert np.ptp(got.arrays["w_hat"]) > 0.5              # it tracked the sine and the step
    assert got.arrays["x_hat"].shape == got.arrays["x"].shape


def test_user_observer_batch_and_python_loop(lp_registered, monkeypatch):
    """Members with differing bandwidths (params per member) each as their own generic
    run; then the loop's py_func with the plain adapters, whose drift calls see only the
    nominal record."""
    scs = [scenario(**PERTURBED, seed=i, horizon=0.5, mismatch={"gain": 0.1 * i},
                    observer={"type": "toy_lp", "poles": [-10.0 - 5 * i], "order": 1})
           for i in range(4)]
    wants = [mjdob.run(sc, engine="numpy") for sc in scs]
    for g, w, sc in zip(mjdob.run_batch(scs), wants, scs):
        assert g.engine == "composed"
        assert_same_run(g, w, sc, f"user observer member seed {sc.seed}")
    import toy_plant as tp
    seen = set()

    def spy_drift(np_, x, u, f):
        seen.add(float(np_[0]))
        tp.toy_drift(np_, x, u, f)
    _swap_tick(monkeypatch, "belief", drift=spy_drift)
    _python_loop(monkeypatch)
    plain = mjdob.run(scs[2])
    assert plain.engine == "composed"
    assert_same_run(plain, wants[2], scs[2], "py_func loop, user observer")
    assert seen == {1.0}        # the nominal gain; the true one is 1.2


def bug_observer_step(f):
    """Planted in the observer's call: f0 and fm handed over swapped."""
    def adapter(p, s, c, yp, y, f0, fm, f1, w, xh):
        f(p, s, c[0], c[1:], yp, y, fm, f0, f1, w, xh)
    return adapter


def test_planted_observer_call_bug_fails(lp_registered, monkeypatch):
    """The py_func loop with the observer's call miswired must fail the comparison
    (fresh, uncached function numbers so the planted adapter is the one called)."""
    from mjdob.kernels import cfuncs
    sc = scenario(**LP, **PERTURBED, horizon=0.5)
    want = mjdob.run(sc, engine="numpy")
    _python_loop(monkeypatch)
    monkeypatch.setattr(cfuncs, "_address", cfuncs._address.__wrapped__)
    monkeypatch.setitem(cfuncs.ROLES, "obs_step", bug_observer_step)
    bad = differences(mjdob.run(sc), want, sc)
    assert any(b.startswith("x_hat[0]") for b in bad), bad


# ---- drift of the true parameters (mjdob/drift.py) -------------------------------------
DRIFT = [{"param": "gain", "shape": "step", "start": 0.4, "amount": 0.3},
         {"param": "gain", "shape": "ramp", "start": 0.2, "amount": -0.2, "duration": 0.6},
         {"param": "gain", "shape": "sine", "start": 0.0, "amount": 0.1, "period": 0.25}]


@pytest.mark.parametrize("fields", [{}, {**PERTURBED, **LP}], ids=["bdo", "delay+rate+user"])
def test_drift_runs_in_the_composed_loop(fields, lp_registered):
    """The true gain drifts mid-run (step, ramp and sine on one parameter): the composed
    loop writes p(t_n) into the true record before each physics step, the generic loop
    calls ToyPlant.set_true_params; the recorded theta is checked against the schedule's
    formula (docs/DRIFT.md) at the recorded times."""
    sc = scenario(**fields, drift=DRIFT)
    got, want = mjdob.run(sc), mjdob.run(sc, engine="numpy")
    assert got.engine == "composed" and want.engine == "numpy" and want.ok
    assert_same_run(got, want, sc, "drift, composed vs generic loop")
    t, g = got.t, 1.2                  # the true gain: nominal 1.0, mismatch 0.2
    s = 0.3 * (t >= 0.4) - 0.2 * np.clip((t - 0.2) / 0.6, 0, 1) * (t >= 0.2) + \
        0.1 * np.sin(2 * np.pi * t / 0.25)
    assert np.allclose(got.arrays["theta"][:, 0], g * (1 + s), rtol=1e-12, atol=0)
    still = mjdob.run(scenario(**fields))
    assert np.abs(got.x - still.x).max() > 1e-3      # the drift reached the plant


def test_planted_drift_bug_fails(monkeypatch):
    """The drift applied a physics step late (t_{n-1}) in the py_func loop must fail."""
    from mjdob.kernels import composed
    sc = scenario(drift=DRIFT[:1], horizon=0.6)
    want = mjdob.run(sc, engine="numpy")
    real = composed.drift_step

    def late(DR, target, b, t, tp, rel, vals):
        real.py_func(DR, target, b, max(0.0, t - sc.dt_physics), tp, rel, vals)
    _python_loop(monkeypatch, drift_step=late)
    bad = differences(mjdob.run(sc), want, sc)
    assert any(b.startswith("x[") for b in bad), bad


def test_drift_outside_the_true_record_takes_the_generic_loop(monkeypatch, capsys):
    """A drifting parameter the truth ticks do not name (TruthTicks.fields) is refused
    with its reason, and the run takes the generic loop."""
    from mjdob.kernels import jitcache
    jitcache._TOLD.clear()
    kind = PLANTS["toy_compiled"]
    _swap_tick(monkeypatch, "truth", fields=("limit",))
    res = mjdob.run(scenario(drift=DRIFT[:1], horizon=0.2))
    assert res.engine == "numpy" and res.ok
    assert "drift of gain (not in the plant's true record, TruthTicks.fields)" in \
        capsys.readouterr().err
    assert kind.compiled.truth.fields == ("gain", "limit")


# ---- HVAC on the composed loop (MJDOB_COMPOSED=hvac), the ESO (23) -------------------
def hvac_three_ways(sc, monkeypatch, what):
    """``sc`` on the composed loop (MJDOB_COMPOSED=hvac), held to the generic loop and to
    the hand kernel (kernels/hvac.py) within the derived tolerance; the composed run."""
    want, hand = mjdob.run(sc, engine="numpy"), mjdob.run(sc)
    monkeypatch.setenv("MJDOB_COMPOSED", "hvac")
    got = mjdob.run(sc)
    assert (got.engine, hand.engine, want.engine) == ("composed", "kernel", "numpy")
    assert_same_run(got, want, sc, f"{what}, composed vs generic loop")
    assert_same_run(got, hand, sc, f"{what}, composed vs the hand kernel")
    return got


@pytest.mark.parametrize("sets", [
    [],
    ["observer.form=current", "observer.hold=foh", "sensor.delay=[30.0]",
     "actuator.rate=[0.0005]"],
], ids=["paper", "current-foh+delay+rate"])
def test_hvac_on_the_composed_loop(sets, monkeypatch):
    """The paper's HVAC (plants/hvac_ticks.py, ESO of (22)-(23), Quintic) on the composed
    loop against the generic loop, and against the hand kernel (kernels/hvac.py)."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["horizon=300", *sets])
    got = hvac_three_ways(sc, monkeypatch, "HVAC")
    assert np.ptp(got.arrays["w_hat"]) > 0   # the ESO estimated the load


def test_hvac_drift_on_the_composed_loop(monkeypatch):
    """HVAC's drift fields (cp, C1, R) under MJDOB_COMPOSED=hvac against the generic loop
    and the hand kernel (kernels/hvac.py's drift_step)."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["horizon=300"])
    sc = dataclasses.replace(sc, drift=mjdob.from_spec({**sc.to_dict(), "drift": [
        {"param": "cp", "shape": "step", "start": 60.0, "amount": 0.2},
        {"param": "C1", "shape": "ramp", "start": 30.0, "amount": -0.3, "duration": 200.0},
        {"param": "R", "shape": "sine", "amount": 0.1, "period": 120.0}]}).drift)
    got = hvac_three_ways(sc, monkeypatch, "HVAC drift")
    assert np.ptp(got.arrays["theta"], axis=0).min() > 0


def test_a_plain_python_function_number_is_never_handed_to_the_compiled_loop(monkeypatch):
    """cfuncs.address is cached per jit setting: a tick first asked for with the jit off
    (a plain-Python key of cfuncs._PY) is a real cfunc address once the jit is on again."""
    from mjdob.kernels import cfuncs
    from toy_plant import toy_outputs as tick
    shape = (1, 1, 1, 1, 1)
    monkeypatch.setattr(cfuncs, "jit_disabled", lambda: True)
    key, _ = cfuncs.address("outputs", tick, shape)
    monkeypatch.setattr(cfuncs, "jit_disabled", lambda: False)
    num, wrapper = cfuncs.address("outputs", tick, shape)
    assert num != key and num == wrapper.address
