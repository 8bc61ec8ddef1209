"""The generic loop ``mjdob.sim.run_loop`` and ``run`` / ``build`` against their contract
(module docstring of ``mjdob/sim.py``), on the toy double integrator of
``tests/toy_plant.py`` (exact zero-order hold) with a spy observer and a scripted
controller put into the built parts:

- the observer is reset with the first measurement and a zero input, then updated with
  y_k, the input held over the previous period and dt_control; the controller gets t_k,
  y_k and that tick's estimate;
- the recorded input is the command clipped to the plant's limits, flagged saturated
  where it was clipped or sits on a limit; events are counted into the next kept row;
  estimates are recorded as ``est.flat()`` and ``est.x``; the plant ends at the horizon;
- progress is reported at every whole percent of the ticks and at the last one;
- ``run`` hands a scenario a kernel implements to the kernel driver, and the numpy
  engine gives the same states; bad engines, sizes and noise lengths are refused word for
  word; the memory check counts the recorded columns and the seeded noise;
- the failure texts of ``_check_state`` and the signals the loop records under.
"""
from types import SimpleNamespace

import numpy as np
import pytest

import mjdob
from mjdob import sim
from mjdob.errors import ConfigError, PlantFailure
from mjdob.scenario import from_spec
from mjdob.signals import ControlOutput, Estimate, Signals
from toy_plant import toy_spec

T, DT, U_MAX = 0.01, 0.0025, 1.0
#: commands per tick: inside, beyond +, on +, beyond -, on -, then inside
U_CMD = [0.5, 2.0, 1.0, -1.5, -1.0, 0.25, -0.3, 0.2, 0.1, -0.1, 0.05, 0.0]
EVENTS = {1, 2, 3, 7}


class SpyObserver:
    """Records its calls; its estimate at tick k is (k, 10 k) with state (-k,)."""

    signals = Signals(("w", "w'"), ("N", "N/s"))
    state_signals = Signals(("z",), ("1",))

    def __init__(self):
        self.calls, self.k = [], 0

    def reset(self, y0, u0):
        self.calls.append(("reset", np.array(y0), np.array(u0)))

    def update(self, y, u, dt):
        self.k += 1
        self.calls.append(("update", np.array(y), np.array(u), dt))

    def estimate(self):
        k = float(self.k)
        return Estimate(np.array([k]), (np.array([10 * k]),), x=np.array([-k]))


class ScriptedController:
    """Returns ``U_CMD[k]`` at tick k and an event at the ticks in ``EVENTS``."""

    def __init__(self, plan=False):
        self.calls, self.plan = [], plan

    def reset(self, t, y, est):
        self.calls.append(("reset", t, np.array(y), est))

    def step(self, t, y, est):
        k = len(self.calls) - 1
        self.calls.append(("step", t, np.array(y), est))
        return ControlOutput(np.array([U_CMD[k]]), event=k in EVENTS,
                             plan=np.array([1.0]) if self.plan else None)


def scripted_run(record_period=0.0, plan=False, progress=None, **more):
    sc = from_spec(toy_spec(horizon=T * (len(U_CMD) - 1), dt_control=T, dt_physics=DT,
                            params={"u_max": U_MAX, "x0": [0.2, -0.1]},
                            record_period=record_period, **more))
    parts = sim.build(sc)
    parts.observer, parts.controller = SpyObserver(), ScriptedController(plan)
    res = sim.run_loop(sc, parts, progress)
    return sc, parts, res


def test_the_observer_and_controller_see_what_the_loop_contract_says():
    sc, parts, res = scripted_run()
    assert res.ok and len(res.t) == len(U_CMD)
    applied = np.clip(U_CMD, -U_MAX, U_MAX)
    obs, ctrl = parts.observer.calls, parts.controller.calls
    # observer: reset(y0, 0), then update(y_k, u_{k-1}, T)
    assert obs[0][0] == "reset"
    np.testing.assert_array_equal(obs[0][1], [0.2, -0.1])
    np.testing.assert_array_equal(obs[0][2], [0.0])
    for k in range(1, len(U_CMD)):
        name, y, u, dt = obs[k]
        assert name == "update" and dt == T
        np.testing.assert_array_equal(y, res.x[k])           # full state, no noise
        assert u.tolist() == [applied[k - 1]]
    # controller: reset(0, y0, est0) once, step(t_k, y_k, est_k)
    assert ctrl[0][0] == "reset" and ctrl[0][1] == 0.0
    np.testing.assert_array_equal(ctrl[0][2], [0.2, -0.1])
    for k in range(len(U_CMD)):
        name, t, y, est = ctrl[k + 1]
        assert name == "step" and t == k * T
        np.testing.assert_array_equal(y, res.x[k])
        assert est.w.tolist() == [k] and est.x.tolist() == [-k]
    # what the plant got: exact ZOH of the clipped input (x1' = x2, x2' = u)
    for k in range(len(U_CMD) - 1):
        x1, x2 = res.x[k]
        u = applied[k]
        np.testing.assert_allclose(res.x[k + 1], [x1 + T * x2 + u * T * T / 2, x2 + u * T],
                                   rtol=0, atol=1e-15)


def test_recorded_inputs_flags_estimates_and_the_final_plant_time():
    sc, parts, res = scripted_run()
    assert res.u[:, 0].tolist() == np.clip(U_CMD, -U_MAX, U_MAX).tolist()
    # clipped or on a limit: saturated
    assert res.arrays["saturated"][:, 0].tolist() == [0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]
    ks = np.arange(len(U_CMD), dtype=float)
    np.testing.assert_array_equal(res.w_hat, np.stack([ks, 10 * ks], axis=1))
    np.testing.assert_array_equal(res.arrays["x_hat"][:, 0], -ks)
    assert res.arrays["event"].tolist() == [int(k in EVENTS) for k in range(len(U_CMD))]
    # the plant is not stepped past the last tick
    assert parts.plant.time == pytest.approx(sc.horizon, abs=1e-12)
    np.testing.assert_array_equal(parts.plant.state(), res.x[-1])


def test_an_actuator_that_does_not_limit_keeps_the_plant_limit_flags():
    """An actuator range wider than the plant's: the command is still clipped at the
    plant's limits first, and those ticks stay flagged."""
    _, _, res = scripted_run(actuator={"low": [-10.0], "high": [10.0]})
    assert res.arrays["u_cmd"][:, 0].tolist() == np.clip(U_CMD, -U_MAX, U_MAX).tolist()
    assert res.arrays["saturated"][:, 0].tolist() == [0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]


def test_events_between_kept_rows_are_counted_into_the_next_one():
    """record_period = 5 ticks: rows at ticks 0, 5, 10 and 11; events at 1, 2, 3 -> row of
    tick 5 (3), at 7 -> row of tick 10 (1)."""
    _, _, res = scripted_run(record_period=5 * T)
    assert res.t.tolist() == pytest.approx([0.0, 5 * T, 10 * T, 11 * T])
    assert res.arrays["event"].tolist() == [0, 3, 1, 0]
    assert res.u[:, 0].tolist() == [U_CMD[0], U_CMD[5], U_CMD[10], U_CMD[11]]


def test_a_plan_without_recorded_signals_is_not_recorded():
    _, _, res = scripted_run(plan=True)
    assert res.ok and "plan" not in res.arrays


@pytest.mark.parametrize("horizon, every", [(1.49, 1), (2.0, 2), (2.01, 2), (0.05, 1)])
def test_progress_every_whole_percent_of_the_ticks_and_at_the_end(horizon, every):
    """N ticks: reported after ticks 1, 1 + e, 1 + 2 e, ... (e = max(1, N // 100), a whole
    percent of the ticks) and after the last."""
    calls = []
    sc = from_spec(toy_spec(observer={"type": "none"}, horizon=horizon, dt_control=T,
                            dt_physics=T))
    res = mjdob.run(sc, progress=lambda done, total: calls.append((done, total)))
    N = sc.n_ticks + 1
    assert len(res.t) == N and N // 100 in (every, 0)
    want = [(k + 1, N) for k in range(N) if k % every == 0 or k == N - 1]
    assert calls == want


# ---------------------------------------------------------------- run, build

def test_run_hands_a_kernel_scenario_to_the_kernel_driver(monkeypatch):
    from mjdob.kernels import driver
    seen = []
    real = driver.run_group

    def spy(module, parts, scenarios, every, progress):
        seen.append((module.__name__, len(parts), [s.name for s in scenarios], every))
        return real(module, parts, scenarios, every, progress)

    monkeypatch.setattr(driver, "run_group", spy)
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                               ["horizon=600", "record_period=60"])
    calls = []
    res = mjdob.run(sc, progress=lambda done, total: calls.append((done, total)))
    assert seen == [("mjdob.kernels.hvac", 1, ["hvac-paper"], sc.record_every)]
    assert calls and calls[-1] == (sc.n_ticks + 1, sc.n_ticks + 1)
    ref = mjdob.run(sc, engine="numpy")
    assert seen == [("mjdob.kernels.hvac", 1, ["hvac-paper"], sc.record_every)]   # not again
    assert res.t.tolist() == ref.t.tolist() == pytest.approx(np.arange(0.0, 601.0, 60.0))
    np.testing.assert_allclose(res.x, ref.x, rtol=0, atol=1e-9)
    assert "y" in res.arrays        # HVAC measures x1 only: y is its own array


def test_run_refuses_an_unknown_engine_and_a_run_above_max_memory():
    sc = from_spec(toy_spec())
    with pytest.raises(ConfigError) as err:
        mjdob.run(sc, engine="fast")
    assert str(err.value) == "engine: unknown value 'fast'; allowed: auto, numpy"
    with pytest.raises(ConfigError) as err:
        mjdob.run(sc, max_memory=1000)
    assert "of memory, above the limit of 1000 B (mostly " in str(err.value)


def test_build_refuses_what_is_not_a_scenario_and_a_wrong_noise_length():
    with pytest.raises(ConfigError) as err:
        sim.build(toy_spec())
    assert str(err.value) == ("scenario: expected a mjdob.Scenario, got a dict (use "
                              "mjdob.get_scenario or mjdob.from_spec)")
    with pytest.raises(ConfigError) as err:
        sim.build(from_spec(toy_spec(noise=[0.1, 0.1, 0.1])))
    assert str(err.value) == ("noise: expected 0, 1 or 2 standard deviations (one for all "
                              "outputs, or one per output x1, x2), got 3")
    with pytest.raises(ConfigError) as err:
        sim.build(mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["noise=[0.1, 0.1]"]))
    assert str(err.value) == ("noise: expected 0 or 1 standard deviation (for the one output "
                              "x1), got 2")


def recorded_columns(res):
    """Float columns of a recorded row (t included), from the arrays of a real run."""
    return sum(1 if a.ndim == 1 else a.shape[1] for k, a in res.arrays.items()
               if k not in ("saturated", "event"))


@pytest.mark.parametrize("observer", [{"type": "bdo", "poles": [-20.0, -30.0], "order": 2},
                                      {"type": "none"}])
def test_the_memory_check_counts_every_recorded_column(observer):
    """A run whose kept rows dominate its memory: the refusal names their columns, which
    must be the float columns the run then records (observer columns included)."""
    spec = toy_spec(observer=observer, horizon=2000.0, dt_control=0.01, dt_physics=0.01)
    res = sim.run_loop(from_spec({**spec, "horizon": 0.05}),
                       sim.build(from_spec({**spec, "horizon": 0.05})))
    with pytest.raises(ConfigError) as err:
        sim.build(from_spec(spec), max_memory="10M")
    assert f"kept rows of {recorded_columns(res)} columns" in str(err.value)
    assert str(err.value).startswith("record_period: the run would need about ")


def test_the_memory_check_counts_the_seeded_noise_columns():
    """1e7 physics steps of OU noise on the force channel: the noise dominates (3 float
    arrays of 1e7 steps = 229 MiB, against 96 MiB for one chunk's block)."""
    spec = toy_spec(observer={"type": "none"}, horizon=1000.0, dt_control=0.1,
                    dt_physics=1e-4,
                    disturbances=[{"kind": "ou", "channel": "force", "std": 1.0, "tau": 1.0}])
    with pytest.raises(ConfigError) as err:
        sim.build(from_spec(spec), max_memory="200M")
    assert str(err.value).startswith("disturbances: the run would need about ")
    assert "(mostly white/OU noise over 1e+07 physics steps" in str(err.value)


def test_noise_on_an_unknown_channel_is_the_disturbance_error():
    spec = toy_spec(disturbances=[{"kind": "ou", "channel": "wind", "std": 1.0, "tau": 1.0}])
    with pytest.raises(ConfigError) as err:
        sim.build(from_spec(spec))
    assert str(err.value) == "disturbances[0].channel: unknown value 'wind'; allowed: force"


# ---------------------------------------------------------------- failure texts, signals

def fake_plant(bound=None):
    return SimpleNamespace(state_bound=None if bound is None else np.array(bound, float),
                           state_signals=Signals(("p", "v"), ("m", "m/s")))


def test_a_non_finite_state_fails_with_its_time():
    with pytest.raises(PlantFailure) as err:
        sim._check_state(np.array([1.0, np.nan]), fake_plant([10.0, 1.0]), 0.125)
    assert str(err.value) == "plant state is not finite at t = 0.125 s"


def test_the_bound_failure_names_the_state_furthest_beyond_its_bound():
    """|p| = 15 > 10 (1.5x) and |v| = 3 > 1 (3x): v is named; a state on its bound is
    not a failure."""
    plant = fake_plant([10.0, 1.0])
    with pytest.raises(PlantFailure) as err:
        sim._check_state(np.array([-15.0, 3.0]), plant, 2.5)
    assert str(err.value) == ("diverged: |v| = 3 m/s exceeds the plant's validity bound 1 at "
                              "t = 2.5 s")
    sim._check_state(np.array([10.0, -1.0]), plant, 2.5)
    sim._check_state(np.array([1e9, 1e9]), fake_plant(None), 2.5)


def test_the_signals_the_loop_records_under():
    """Disturbance columns of every channel in order, their derivatives, the time and the
    event counter, an event controller's plan and deviation, a drift's theta."""
    from mjdob.plants.base import Channel
    plant = SimpleNamespace(
        channels=(Channel("a", Signals(("Fa",), ("N",))),
                  Channel("b", Signals(("Fb", "Mb"), ("N", "N m")))),
        state_signals=Signals(("p",), ("m",)), output_signals=Signals(("p",), ("m",)),
        input_signals=Signals(("u",), ("N",)), controlled_signals=Signals(("p",), ("m",)),
        extra_signals=lambda: Signals((), ()))
    ctrl = SimpleNamespace(recorded_signals={"plan": Signals(("p_r",), ("m",)),
                                             "deviation": Signals(("dev",), ("m",))})
    live = SimpleNamespace(signals=lambda: {"theta": Signals(("k",), ("1",))})
    parts = SimpleNamespace(plant=plant, observer=None, actuator=None, controller=ctrl,
                            live=live, nominal=SimpleNamespace(disturbance=Signals(("w",),
                                                                                   ("N",))))
    sig = sim.signals_of(parts, None)
    assert sig["d"] == Signals(("Fa", "Fb", "Mb"), ("N", "N", "N m"))
    assert sig["d_dot"] == Signals(("d(Fa)/dt", "d(Fb)/dt", "d(Mb)/dt"),
                                   ("N/s", "N/s", "N m/s"))
    assert sig["t"] == Signals(("t",), ("s",)) and sig["event"] == Signals(("event",), ("1",))
    assert sig["plan"] == Signals(("p_r",), ("m",)) and sig["theta"] == Signals(("k",), ("1",))
    assert sig["w_hat"] == Signals((), ()) and "u_cmd" not in sig
    assert sim.recorded_signals(object()) == {}


def test_the_memory_check_counts_the_command_plan_and_drift_columns():
    """The event controller's plan and deviation, the commanded input of a real actuator
    and the drifting parameters are recorded too, and the estimate counts them (a U-CAT
    run of 1e6 kept rows, where the rows dominate: 43 columns, 34 before they were counted)."""
    d = mjdob.get_scenario("ucat-paper-events").to_dict()
    d.update(actuator={"rate": 100.0},
             drift=[{"param": "m", "shape": "ramp", "start": 0.0, "amount": 0.1,
                     "duration": 1.0}, {"param": "Iz", "shape": "step", "amount": 0.1}])
    short = from_spec({**d, "horizon": 0.5})
    res = sim.run_loop(short, sim.build(short))
    assert {"u_cmd", "plan", "deviation", "theta"} <= set(res.arrays)
    with pytest.raises(ConfigError) as err:
        sim.build(from_spec({**d, "horizon": 1e4, "record_period": 0.0}), max_memory="100M")
    assert f"kept rows of {recorded_columns(res)} columns" in str(err.value)
