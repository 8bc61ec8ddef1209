"""The observer/controller boundary: they see measurements, inputs, the nominal model and
their own state — never the plant, its true parameters, MjModel/MjData or the disturbance.

Two independent proofs, over every registered scenario:
1. reachability: nothing on the plant side is reachable from the observer or controller
   objects (instance attributes, containers, closures, bound methods);
2. replay: fresh observer and controller built *without a plant*, fed only the recorded
   measurements and inputs, reproduce the recorded estimates and inputs bit for bit.
"""
import types

import mujoco
import numpy as np
import pytest

import mjdob
from mjdob.disturbances import DisturbanceSignals
from mjdob.plants.base import Plant
from mjdob.registry import OBSERVERS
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
    return mjdob.apply_overrides(sc, [f"horizon={min(sc.horizon, 60 * sc.dt_control)}"])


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
    sc = short_scenario(name)
    res = run(sc)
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
        assert np.array_equal(u, res.u[k]), f"input differs at tick {k}"
        u_prev = u
