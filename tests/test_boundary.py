"""The observer/controller boundary: they see measurements, inputs, the nominal model and
their own state — never the plant, its true parameters, MjModel/MjData or the disturbance.

Three independent proofs, over every registered scenario:
1. structure: every registered builder of the belief side (nominal model, observer,
   reference, controller) is called with no Scenario, no Plant and no true parameters —
   checked by wrapping the builders, with a mismatch set so that true != nominal;
2. reachability: nothing on the plant side is reachable from the observer or controller
   objects (instance attributes, containers, closures, bound methods);
3. replay: fresh observer and controller built *without a plant*, fed only the recorded
   measurements and inputs, reproduce the recorded estimates and inputs bit for bit.
"""
import dataclasses
import types

import mujoco
import numpy as np
import pytest

import mjdob
from mjdob.disturbances import DisturbanceSignals
from mjdob.plants.base import Plant
from mjdob.registry import OBSERVERS, Component
from mjdob.scenario import Scenario
from mjdob.scenarios import names
from mjdob.sim import build, run

FORBIDDEN = (Plant, mujoco.MjData, mujoco.MjModel, DisturbanceSignals)


def reachable(root):
    """Objects reachable from ``root`` through data (not through modules or classes)."""
    seen, stack = set(), [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (type, types.ModuleType, str, bytes, int,
                                               float, bool, np.ndarray, np.generic)):
            continue
        seen.add(id(obj))
        yield obj
        if isinstance(obj, dict):
            stack += list(obj.keys()) + list(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack += list(obj)
        elif isinstance(obj, types.MethodType):
            stack += [obj.__self__, obj.__func__]
        elif isinstance(obj, types.FunctionType):
            stack += [c.cell_contents for c in (obj.__closure__ or ())
                      if c.cell_contents is not None] + list(obj.__defaults__ or ())
        else:
            stack += list(getattr(obj, "__dict__", {}).values())
            for slot in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, slot):
                    stack.append(getattr(obj, slot))


def short_scenario(name):
    sc = mjdob.get_scenario(name)
    # every tick recorded: the replay below compares tick by tick
    return mjdob.apply_overrides(sc, [f"horizon={min(sc.horizon, 60 * sc.dt_control)}",
                                      "record_period=0"])


def with_mismatch(sc):
    """``sc`` with a +10 % mismatch on its first non-zero float parameter: true != nominal."""
    name = next(f.name for f in dataclasses.fields(sc.params)
                if isinstance(getattr(sc.params, f.name), float) and getattr(sc.params, f.name))
    sc = mjdob.apply_overrides(sc, [f"mismatch.{name}=0.1"])
    assert sc.true_params() != sc.params
    return sc


def belief_guard(what, fn, sc, calls):
    """``fn`` wrapped to refuse any argument that is, holds or reaches a Scenario or a Plant,
    or parameters of the plant kind that are not the nominal ones."""
    def wrapped(*args, **kwargs):
        for arg in (*args, *kwargs.values()):
            for obj in reachable(arg):
                assert not isinstance(obj, (Scenario, Plant)), \
                    f"{what} builder got a {type(obj).__name__}"
                if isinstance(obj, sc.kind.params):
                    assert obj == sc.params, f"{what} builder got the true parameters"
        calls.append(what)
        return fn(*args, **kwargs)
    return wrapped


def guard_builders(monkeypatch, sc, calls):
    kind = sc.kind
    monkeypatch.setattr(kind, "nominal", belief_guard("nominal", kind.nominal, sc, calls))
    for what, table in (("observer", OBSERVERS), ("controller", kind.controllers),
                        ("reference", kind.references)):
        for key, comp in list(table.items()):
            monkeypatch.setitem(table, key, Component(
                comp.params, belief_guard(what, comp.build, sc, calls), comp.doc))


@pytest.mark.parametrize("name", names())
def test_belief_builders_get_no_scenario_plant_or_true_params(name, monkeypatch):
    sc = with_mismatch(short_scenario(name))
    calls = []
    guard_builders(monkeypatch, sc, calls)
    seen = []
    plant_builder = sc.kind.plant
    monkeypatch.setattr(sc.kind, "plant", lambda p, dt: seen.append(p) or plant_builder(p, dt))
    build(sc).plant.close()
    assert sorted(calls) == ["controller", "nominal", "observer", "reference"]
    assert seen == [sc.true_params()]          # the mismatch reaches the truth only


def test_the_builder_guard_can_fail(monkeypatch):
    sc = with_mismatch(short_scenario("hvac-paper"))
    guarded = belief_guard("nominal", lambda *a: None, sc, [])
    with pytest.raises(AssertionError, match="got a Scenario"):
        guarded(sc)
    with pytest.raises(AssertionError, match="got the true parameters"):
        guarded(sc.true_params())
    with pytest.raises(AssertionError, match="got a HVACPlant"):
        guarded([sc.kind.plant(sc.true_params(), sc.dt_physics)])
    guarded(sc.params)


@pytest.mark.parametrize("name", names())
def test_no_plant_side_object_is_reachable_from_observer_or_controller(name):
    parts = build(short_scenario(name))
    for side in (parts.observer, parts.controller, parts.nominal):
        bad = [type(o).__name__ for o in reachable(side) if isinstance(o, FORBIDDEN)]
        assert not bad, f"{type(side).__name__} reaches {bad}"
    parts.plant.close()


def test_the_reachability_check_can_fail():
    parts = build(short_scenario("hvac-paper"))
    parts.controller.leak = [{"x": parts.plant}]
    assert any(isinstance(o, Plant) for o in reachable(parts.controller))


@pytest.mark.parametrize("name", names())
def test_replay_from_measurements_alone_reproduces_estimates_and_inputs(name):
    assert_replays(short_scenario(name))


def assert_replays(sc):
    """Observer and controller rebuilt and fed the recorded measurements alone give the
    run's estimates and inputs bit for bit."""
    # the generic loop: bit for bit (the compiled kernels sum in their own order, so they
    # agree to 1e-12 instead; tests/test_kernel_*.py check them against this loop)
    res = run(sc, engine="numpy")
    assert res.ok, res.failure
    parts = build(sc)           # a fresh plant is built but never touched below
    parts.plant.close()
    obs = OBSERVERS[sc.observer.type].build(sc.observer, parts.nominal)
    ctrl = parts.controller
    lo, hi = parts.plant.input_low, parts.plant.input_high
    u_prev = np.zeros(res.u.shape[1])
    from mjdob.observers.base import NoEstimate
    for k, t in enumerate(res.t):
        y = res.y[k]
        if obs is None:
            est = NoEstimate(np.zeros(res.w.shape[1]))
        else:
            obs.reset(y, u_prev) if k == 0 else obs.update(y, u_prev, sc.dt_control)
            est = obs.estimate()
            assert np.array_equal(est.flat(), res.w_hat[k]), f"estimate differs at tick {k}"
        if k == 0:
            ctrl.reset(t, y, est)
        u = np.clip(ctrl.step(t, y, est).u, lo, hi)
        # with an actuator spec the plant got u and the loop's side the command u_cmd
        assert np.array_equal(u, res.arrays.get("u_cmd", res.u)[k]), f"input differs at tick {k}"
        u_prev = u


def test_the_hvac_designs_input_gain_stays_on_the_belief_side(monkeypatch):
    """controller.gain_scale / min_dT (HVACFlatness, issue 21) with the supply air
    mismatched: the builders get no true parameter, nothing plant-side is reachable, and
    the replay from the measurements alone gives the loop's inputs."""
    sc = mjdob.apply_overrides(short_scenario("hvac-paper"), [
        "controller.gain_scale=1.7", "controller.min_dT=2.0", "mismatch.Ts=-0.1",
        "params.x0=[18.0, 19.0]", "observer.x0=[18.0, 19.0, 0.0]"])
    calls = []
    guard_builders(monkeypatch, sc, calls)
    parts = build(sc)
    parts.plant.close()
    assert sorted(calls) == ["controller", "nominal", "observer", "reference"]
    assert type(parts.controller).__name__ == "HVACFlatness"
    bad = [type(o).__name__ for o in reachable(parts.controller) if isinstance(o, FORBIDDEN)]
    assert not bad
    monkeypatch.undo()
    assert_replays(sc)


def test_composed_loop_belief_records_come_from_the_nominal_model_alone(monkeypatch):
    """The composed loop (mjdob/kernels/composed.py): a plant kind's belief record is made
    from the nominal model only (never a Plant, never the true parameters) and the truth
    record from the plant; with a mismatch they differ, so a swap would show. The loop's
    belief calls getting only that record is tests/test_composed_loop.py's spy test."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    import toy_plant
    from mjdob.kernels import composed
    from mjdob.registry import PLANTS
    from mjdob.scenario import from_spec
    kind = PLANTS["toy_compiled"]
    got = []

    def belief_record(nominal):
        got.append(nominal)
        return kind.compiled.belief.record(nominal)
    belief = dataclasses.replace(kind.compiled.belief, record=belief_record)
    monkeypatch.setitem(PLANTS, "toy_compiled", dataclasses.replace(
        kind, compiled=dataclasses.replace(kind.compiled, belief=belief)))
    sc = from_spec(toy_plant.toy_spec(plant="toy_compiled", mismatch={"gain": 0.5}))
    parts = build(sc)
    group = composed.Group([parts], [sc])
    assert len(got) == 1 and got[0] is parts.nominal
    assert not any(isinstance(o, FORBIDDEN) for o in reachable(got[0]))
    assert group.NP[0, 0] == sc.params.gain == 1.0 and group.TP[0, 0] == 1.5


def _gain_start(params, state, y, w, xh):
    w[0] = 0.0


def _gain_step(params, state, T, u, y_prev, y, f0, fm, f1, w, xh):
    w[0] = (y[1] - y_prev[1]) / T - params[0] * u[0]


def test_composed_loop_user_observer_gets_only_its_own_nominal_numbers(monkeypatch):
    """A user's CompiledObserver in the composed loop: its params row is what its builder
    made from the nominal model (the nominal gain, not the true one under a mismatch), and
    nothing on the plant side is reachable from it; the drift it is handed is a belief
    tick's (the spy test in tests/test_composed_loop.py)."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    import toy_plant
    from mjdob.kernels import composed
    from mjdob.observers.compiled import CompiledObserver
    from mjdob.observers.spec import ObserverSpec
    from mjdob.scenario import from_spec

    def builder(spec, nominal):
        return CompiledObserver(nominal, _gain_start, _gain_step, [nominal.p.gain],
                                state_size=1)
    monkeypatch.setitem(OBSERVERS, "gain_user", Component(ObserverSpec, builder))
    sc = from_spec(toy_plant.toy_spec(plant="toy_compiled", mismatch={"gain": 0.5},
                                      observer={"type": "gain_user", "poles": [-20.0]}))
    parts = build(sc)
    assert composed.unsupported(parts, sc) is None
    group = composed.Group([parts], [sc])
    assert group.uobs[0] and group.UP[0, 0] == 1.0 and group.TP[0, 0] == 1.5
    data = {k: v for k, v in vars(parts.observer).items() if not callable(v)}  # numba's
    assert not [type(o).__name__ for o in reachable(data)     # dispatchers are not walked
                if isinstance(o, FORBIDDEN)]
    assert "nominal" in data and "params" in data
