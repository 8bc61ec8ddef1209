"""Sensor and actuator imperfections (mjdob/sensors.py, mjdob/actuators.py), each against a
closed form: the delay shifts the signal by exactly d at physics-step resolution; the
quantization error stays within q/2 on the grid; a dropout holds the last sample; the bias
adds exactly; a rate limit is never exceeded; the input delay shifts the applied input
exactly. Plus determinism, refusals, the observer/controller boundary, a closed-loop
degradation, run_batch against mjdob.run, and the default spec leaving runs as they were.

The exact checks use the toy double integrator (tests/toy_plant.py) in the generic loop,
with its ``step`` wrapped to log the true output after, and the input of, every physics
step: what the loop records is compared with that log.
"""
import numpy as np
import pytest

import mjdob
from mjdob import sim
from mjdob.errors import ConfigError
from mjdob.registry import OBSERVERS
from mjdob.scenario import from_spec, load_toml, save_toml
from toy_plant import toy_spec

SUB = 10          # toy: dt_control 0.01 s, dt_physics 0.001 s


def toy(**fields):
    return from_spec(toy_spec(**{"horizon": 0.5, **fields}))


def run_logged(sc):
    """The generic loop on ``sc`` with the plant's true output after every physics step n
    (``ys[n]``, n = 0 the start) and the input of every step (``us[n]``) logged."""
    parts = sim.build(sc)
    plant, step = parts.plant, parts.plant.step
    ys, us = [], []
    reset = plant.reset

    def logged_reset():
        reset()
        ys.clear()
        us.clear()
        ys.append(plant.measure())

    def logged_step(u, d):
        us.append(np.array(u, dtype=float))
        step(u, d)
        ys.append(plant.measure())

    plant.reset, plant.step = logged_reset, logged_step
    res = sim.run_loop(sc, parts)
    assert res.ok, res.failure
    return res, np.array(ys), np.array(us)


def sensor_stream(seed: int, ticks: int, p: int) -> np.ndarray:
    """The sensor's uniforms (dropout, outlier, sign) per tick, (ticks, 3, p), drawn
    independently of the package from the seed's third child stream."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    return np.array([rng.random((3, p)) for _ in range(ticks)])


# ---- sensors -------------------------------------------------------------------------------
@pytest.mark.parametrize("delays", [[0.013, 0.0], [0.02, 0.007], [0.001, 0.03]])
def test_sensor_delay_shifts_each_channel_by_exactly_its_physics_steps(delays):
    """y_k[i] = y_true(t_k - d_i) at the physics step (d_i need not be a multiple of
    dt_control); before t = d_i the initial output is held."""
    res, ys, _ = run_logged(toy(sensor={"delay": delays}))
    steps = [round(d / 0.001) for d in delays]
    for k in range(len(res.t)):
        for i, m in enumerate(steps):
            assert res.y[k, i] == ys[max(k * SUB - m, 0), i], (k, i)
    # it is a shift, not the signal itself
    assert not np.array_equal(res.y[:, 0], res.x[:, 0]) or steps[0] == 0


def test_sensor_bias_adds_exactly():
    b = np.array([0.25, -0.5])
    res, _, _ = run_logged(toy(sensor={"bias": b.tolist()}))
    assert np.array_equal(res.y, res.x + b)


@pytest.mark.parametrize("q", [[0.01, 0.05], [0.3]])
def test_quantization_error_within_half_a_step_and_on_the_grid(q):
    res, _, _ = run_logged(toy(sensor={"quantum": q}))
    q = np.broadcast_to(np.asarray(q, float), (2,))
    err = np.abs(res.y - res.x)
    assert np.all(err <= q / 2 * (1 + 1e-12))
    assert np.all(np.abs(res.y / q - np.round(res.y / q)) < 1e-9)
    assert np.max(err / q) > 0.3          # the quantizer acts (and the bound is not slack)


def test_dropout_holds_the_last_delivered_sample():
    seed, p = 5, 0.3
    res, _, _ = run_logged(toy(sensor={"dropout": p}, seed=seed))
    r = sensor_stream(seed, len(res.t), 2)
    lost = r[:, 0] < p
    lost[0] = False                                        # the first sample is delivered
    for k in range(len(res.t)):
        want = np.where(lost[k], res.y[k - 1] if k else 0.0, res.x[k])
        assert np.array_equal(res.y[k], want), k
    n = lost[1:].size
    assert abs(lost[1:].mean() - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_outliers_are_spikes_of_the_given_size_where_the_stream_says():
    seed, p, size = 8, 0.1, np.array([0.5, 2.0])
    res, _, _ = run_logged(toy(sensor={"outlier_prob": p, "outlier_size": size.tolist()},
                               seed=seed))
    r = sensor_stream(seed, len(res.t), 2)
    spike = np.where(r[:, 1] < p, np.where(r[:, 2] < 0.5, -size, size), 0.0)
    assert np.array_equal(res.y, res.x + spike)
    assert np.count_nonzero(spike) > 0


def test_order_bias_noise_outlier_quantize_then_dropout():
    """Everything but the delay at once, predicted tick by tick from the two streams."""
    seed, q, b, s = 2, 0.02, 0.013, 0.004
    res, _, _ = run_logged(toy(sensor={"bias": b, "quantum": q, "dropout": 0.2,
                                       "outlier_prob": 0.05, "outlier_size": 0.3},
                               noise=[s], seed=seed))
    noise = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[1])
    r = sensor_stream(seed, len(res.t), 2)
    last = None
    for k in range(len(res.t)):
        y = res.x[k] + b + s * noise.standard_normal(2)
        y = y + np.where(r[k, 1] < 0.05, np.where(r[k, 2] < 0.5, -0.3, 0.3), 0.0)
        y = q * np.round(y / q)
        if k:
            y = np.where(r[k, 0] < 0.2, last, y)
        assert np.array_equal(res.y[k], y), k
        last = y


def test_a_larger_probability_drops_a_superset_of_samples():
    """Common random numbers: the draws do not depend on the probabilities."""
    from mjdob.sensors import Sensor, SensorSpec
    masks = []
    for p in (0.2, 0.5):
        sens = Sensor(SensorSpec(dropout=(p,)), ("a", "b"), 0.001, 10,
                      np.random.default_rng(1))
        held = []
        for k in range(400):
            y = sens.after_noise(k, np.full(2, float(k)))
            held.append(y != k)
        masks.append(np.array(held))
    assert masks[0].sum() > 0 and np.all(masks[1][masks[0]])
    assert masks[1].sum() > masks[0].sum()


# ---- actuators -----------------------------------------------------------------------------
SINE = [{"kind": "sine", "channel": "force", "amplitude": 1.0, "frequency": 2.0}]


def test_rate_limit_is_never_exceeded_and_binds_both_ways():
    """A 2 Hz, 1 N sine disturbance makes the (compensating) command swing at up to
    12.6 N/s; the limit is 2 N/s."""
    rate, T = 2.0, 0.01
    res, _, us = run_logged(toy(actuator={"rate": rate}, disturbances=SINE, horizon=1.5))
    du = np.diff(res.u[:, 0])
    assert np.all(np.abs(du) <= rate * T * (1 + 1e-12))
    up, down = (np.isclose(du, s * rate * T, rtol=1e-12) for s in (1, -1))
    assert up.sum() > 5 and down.sum() > 5             # the limit acts, both ways
    assert np.all(res.saturated[1:, 0][up | down] == 1)  # and is flagged
    assert np.array_equal(us[::SUB, 0], res.u[:-1, 0])  # u held over each tick


def test_range_limits_tighten_the_plant_and_flag_saturation():
    res, _, us = run_logged(toy(actuator={"low": -0.4, "high": 0.3}))
    assert us.min() >= -0.4 and us.max() <= 0.3
    at = (res.u[:, 0] <= -0.4) | (res.u[:, 0] >= 0.3)
    assert at.any() and np.array_equal(res.saturated[:, 0] == 1, at)
    assert np.abs(res.u_cmd).max() > 0.4                     # the command went beyond


@pytest.mark.parametrize("delay", [0.013, 0.02, 0.001])
def test_input_delay_shifts_the_applied_input_exactly(delay):
    """u(n) = command of the tick holding physics step n - m; before t = delay: u_0."""
    res, _, us = run_logged(toy(actuator={"delay": delay}))
    m = round(delay / 0.001)
    src = np.maximum(np.arange(len(us)) - m, 0) // SUB
    assert np.array_equal(us[:, 0], res.u_cmd[src, 0])
    assert np.array_equal(res.u[:-1, 0], us[::SUB, 0])      # recorded: the applied input
    assert not np.array_equal(res.u, res.u_cmd)


def test_rate_and_delay_together_keep_both_closed_forms():
    res, _, us = run_logged(toy(actuator={"rate": 1.0, "delay": 0.015, "high": 0.2}))
    r = res.u_cmd[:, 0].copy()   # the chain recomputed from the commands
    lim = np.empty_like(r)
    for k, c in enumerate(r):
        a = min(c, 0.2)
        lim[k] = a if k == 0 else lim[k - 1] + np.clip(a - lim[k - 1], -0.01, 0.01)
    src = np.maximum(np.arange(len(us)) - 15, 0) // SUB
    assert np.array_equal(us[:, 0], lim[src])


# ---- determinism, refusals, round trips ---------------------------------------------------
def test_same_seed_same_bits_other_seed_other_samples():
    spec = {"sensor": {"dropout": 0.3, "outlier_prob": 0.1, "outlier_size": 0.2,
                       "delay": 0.004}, "actuator": {"rate": 2.0, "delay": 0.003}}
    a, b = mjdob.run(toy(**spec)), mjdob.run(toy(**spec))
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    c = mjdob.run(toy(seed=99, **spec))
    assert not np.array_equal(a.y, c.y)


def test_more_spawned_children_keep_the_first_two_streams():
    for seed in (0, 3, 2**63 - 1):
        two, three = (np.random.SeedSequence(seed).spawn(n) for n in (2, 3))
        for x, y in zip(two, three):
            assert np.array_equal(np.random.default_rng(x).random(8),
                                  np.random.default_rng(y).random(8))


def test_an_all_zero_spec_is_the_ideal_sensor_and_actuator_bit_for_bit():
    base = mjdob.run(toy(noise=[0.01]), engine="numpy")
    zero = mjdob.run(toy(noise=[0.01], sensor={"bias": 0.0, "delay": 0.0, "quantum": 0.0},
                         actuator={"delay": 0.0}), engine="numpy")
    assert set(base.arrays) == set(zero.arrays)
    for key in base.arrays:
        assert np.array_equal(base.arrays[key], zero.arrays[key], equal_nan=True), key


BAD_SPECS = [
    ({"sensor": {"delay": 0.0105}}, "sensor.delay[0]: must be a whole multiple of dt_physics"),
    ({"sensor": {"dropout": 1.0}}, "sensor.dropout[0]: must be in [0, 1.0)"),
    ({"sensor": {"quantum": -0.1}}, "sensor.quantum[0]: must be >= 0"),
    ({"sensor": {"outlier_prob": 0.1}}, "sensor.outlier_size: needed"),
    ({"sensor": {"bias": "a"}}, "sensor.bias"),
    ({"sensor": {"noise": 1.0}}, "sensor: unknown field(s) noise"),
    ({"sensor": {"bias": [float("nan")]}}, "sensor.bias"),
    ({"actuator": {"rate": 0.0}}, "actuator.rate[0]: must be > 0"),
    ({"actuator": {"delay": -0.001}}, "actuator.delay[0]: must be >= 0"),
    ({"actuator": {"delay": 0.0005}}, "actuator.delay[0]: must be a whole multiple"),
    ({"actuator": {"low": 1.0, "high": 0.0}}, "actuator.low: must not exceed actuator.high"),
]


@pytest.mark.parametrize("fields,message", BAD_SPECS)
def test_invalid_specs_are_refused_naming_the_field(fields, message):
    with pytest.raises(ConfigError) as err:
        toy(**fields)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("fields,message", [
    ({"sensor": {"bias": [1.0, 2.0, 3.0]}},
     "sensor.bias: expected 0, 1 or 2 values (none, one for all, or one per channel x1, x2)"
     ", got 3"),
    ({"sensor": {"delay": [0.001, 0.002, 0.003]}}, "sensor.delay: expected 0, 1 or 2 delays"),
    ({"actuator": {"high": [1.0, 2.0]}},
     "actuator.high: expected 0 or 1 values (none, or one for the one channel u), got 2"),
    ({"params": {"u_max": 1.0}, "actuator": {"low": 2.0, "high": 3.0}},
     "actuator.low: the range of input u is empty once the plant's own limits"),
])
def test_sizes_and_ranges_are_checked_against_the_plant(fields, message):
    sc = toy(**fields)    # valid as a table: the plant's channels are known at build
    with pytest.raises(ConfigError) as err:
        mjdob.run(sc)
    assert message in str(err.value)


def test_set_toml_and_dict_round_trips(tmp_path):
    sc = mjdob.apply_overrides(toy(), ["sensor.bias=[0.1, -0.2]", "sensor.delay=0.003",
                                       "actuator.high=[0.5]", "actuator.rate=4"])
    assert sc.sensor.bias == (0.1, -0.2) and sc.sensor.delay == (0.003,)
    assert sc.actuator.high == (0.5,) and sc.actuator.rate == (4.0,)
    assert from_spec(sc.to_dict()) == sc
    save_toml(sc, tmp_path / "s.toml")
    assert load_toml(tmp_path / "s.toml") == sc
    text = mjdob.scenario.dumps_toml(sc, notes=True)
    assert "[sensor]" in text and "bias = [  # x1 m, x2 m/s" in text
    assert "rate = [  # u N/s" in text


def test_a_result_with_the_command_saves_and_loads(tmp_path):
    res = mjdob.run(toy(actuator={"rate": 1.0}))
    res.save(tmp_path / "r")
    back = mjdob.Result.load(tmp_path / "r")
    assert np.array_equal(back.u_cmd, res.u_cmd) and np.array_equal(back.u, res.u)
    assert back.signals["u_cmd"] == res.signals["u"]


# ---- the boundary ----------------------------------------------------------------------------
def test_observer_and_controller_see_only_the_measured_and_the_commanded():
    """Fresh observer and controller fed the recorded measurements y and commands u_cmd
    reproduce the recorded estimates and commands bit for bit; fed the applied u (which
    the plant got) or the true state they do not."""
    from test_boundary import reachable
    sc = toy(sensor={"bias": 0.05, "delay": 0.007, "quantum": 0.001},
             actuator={"rate": 1.0, "delay": 0.004, "high": 0.5})
    res = sim.run(sc, engine="numpy")
    assert not np.array_equal(res.y, res.x) and not np.array_equal(res.u, res.u_cmd)

    def replay(ys, us):
        parts = sim.build(sc)
        parts.plant.close()
        for side in (parts.observer, parts.controller):
            assert parts.sensor not in list(reachable(side))
            assert parts.actuator not in list(reachable(side))
        obs = OBSERVERS[sc.observer.type].build(sc.observer, parts.nominal)
        ctrl, lo, hi = parts.controller, parts.plant.input_low, parts.plant.input_high
        w_hat, u_out, u_prev = [], [], np.zeros(1)
        for k, t in enumerate(res.t):
            obs.reset(ys[k], u_prev) if k == 0 else obs.update(ys[k], u_prev, sc.dt_control)
            est = obs.estimate()
            if k == 0:
                ctrl.reset(t, ys[k], est)
            u_out.append(np.clip(ctrl.step(t, ys[k], est).u, lo, hi))
            w_hat.append(est.flat())
            u_prev = us[k]
        return np.array(w_hat), np.array(u_out)

    w_hat, u = replay(res.y, res.u_cmd)
    assert np.array_equal(w_hat, res.w_hat) and np.array_equal(u, res.u_cmd)
    w_hat_applied, _ = replay(res.y, res.u)
    assert not np.array_equal(w_hat_applied, res.w_hat)
    _, u_true = replay(res.x, res.u_cmd)
    assert not np.array_equal(u_true, res.u_cmd)


# ---- engines ------------------------------------------------------------------------------
@pytest.mark.parametrize("name,sets", [
    ("hvac-paper", ["sensor.quantum=0.1"]),
    ("amb-paper", ["sensor.delay=0.0001"]),
    ("ucat-paper", ["actuator.rate=[50, 50, 5]"]),
    ("ucat-limited", []),
])
def test_kernels_take_sensor_and_actuator_specs_the_lockstep_loop_does_not(name, sets):
    """The kernels run sensor and actuator models (issue 24); the numpy lockstep loop
    leaves them to the generic loop."""
    from mjdob.batch_loop import supports_batch
    from mjdob.kernels.select import module_for
    base = mjdob.get_scenario(name)
    sc = mjdob.apply_overrides(base, sets)
    for scen, batch in ((sc, False), (mjdob.apply_overrides(base, [
            "sensor={}", "actuator={}"]), True)):
        parts = sim.build(scen)
        try:
            assert module_for(scen.plant).supports(parts, scen)
            assert supports_batch([parts] * 8) is batch
        finally:
            parts.plant.close()


def test_run_batch_on_specs_matches_run_per_scenario():
    """Perturbed members (including ones of plants with kernels) and ideal ones in one
    call: each perturbed member is the generic loop of its own run, bit for bit; the ideal
    ones keep their engines."""
    from test_batch import assert_same_run
    specs = [toy(sensor={"delay": 0.001 * i, "dropout": 0.1}, seed=i) for i in range(1, 9)]
    specs += [toy(actuator={"rate": 0.5 + i}, seed=i) for i in range(3)]
    specs += [toy(seed=i) for i in range(8)]
    specs += [mjdob.apply_overrides(mjdob.get_scenario(n), [f"horizon={h}", *s]) for n, h, s in
              (("hvac-paper", 1800.0, ["sensor.quantum=0.05"]),
               ("ucat-limited", 1.0, []), ("ucat-paper", 1.0, []))]
    results = mjdob.run_batch(specs)
    for sc, got in zip(specs, results):
        want = mjdob.run(sc)
        if sc.sensor.active or sc.actuator.active:
            assert set(got.arrays) == set(want.arrays)
            for key in want.arrays:
                assert np.array_equal(got.arrays[key], want.arrays[key], equal_nan=True), key
        else:
            assert_same_run(got, want)


# ---- a closed-loop effect ---------------------------------------------------------------------
def test_a_sensor_delay_degrades_ucat_tracking():
    """ucat-paper over 20 s: a 46 ms measurement delay (23 physics steps, 4.6 controller
    periods) on every channel. The RMS distance to the reference after the approach (t >= 10
    s, the Table 5 measure) grows by more than twice (measured: 6.5 mm -> 21.2 mm, 3.3x);
    0.1 s makes the loop diverge."""
    def late_rms_distance(res):
        e = (res.z - res.y_ref)[res.t >= 10.0]
        return float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))

    base = mjdob.apply_overrides(mjdob.get_scenario("ucat-paper"), ["horizon=20"])
    late = mjdob.apply_overrides(base, ["sensor.delay=0.046"])
    r0, r1 = mjdob.run(base), mjdob.run(late)
    assert r0.ok and r1.ok, r1.failure
    e0, e1 = late_rms_distance(r0), late_rms_distance(r1)
    assert e1 > 2.0 * e0, (e0, e1)


def test_the_event_replay_of_a_limited_run_follows_the_command():
    """events.replay recomputes the controller's output: that is u_cmd, not the applied
    (saturated) u, in ucat-limited."""
    from mjdob import events
    res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("ucat-limited"), ["horizon=1"]))
    assert not np.array_equal(res.u, res.u_cmd)
    out = events.replay(res)
    assert out["event"].any() and np.array_equal(out["event"], res.event > 0)
