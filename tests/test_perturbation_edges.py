"""The perturbation layer (mjdob/sensors.py, mjdob/actuators.py, mjdob/drift.py) at its
edges, on hand-driven objects whose answers are known: the sensor and the actuator driven
directly with the loop's protocol (``before_noise`` / ``after_noise`` / ``wants`` /
``store``; ``command`` / ``applied``) on integer-valued signals and dyadic steps (every
number exact in binary), the sensor's uniforms prescribed by a stub generator (so a draw
exactly at a probability or at the sign's 0.5 is a known case); every refusal message
word for word (field, index, bound, value); each documented bound itself (>= vs >); one
value for all channels vs one per channel; delays at exact multiples of the physics step
and of the controller period; the rate and range limits exactly at the limit; the drift
shapes at their start and end times. Expected values come from code written here (plain
loops over the documented formulas), never from the module under test."""
import dataclasses
import math

import numpy as np
import pytest

import mjdob
from mjdob import actuators, drift, sensors
from mjdob.actuators import Actuator, ActuatorSpec, build_actuator
from mjdob.drift import DriftTerm, LiveTruth, Schedule
from mjdob.errors import ConfigError
from mjdob.sensors import Sensor, SensorSpec, build_sensor, delay_steps, per_channel
from mjdob.validation import from_dict
from toy_plant import toy_spec

#: physics step, s (a power of two: every delay and time below is exact)
DT = 2.0 ** -10


def refused(fn, *args, **kw) -> str:
    """The one-line ConfigError message of ``fn(*args, **kw)``."""
    with pytest.raises(ConfigError) as err:
        fn(*args, **kw)
    text = str(err.value)
    assert "\n" not in text
    return text


class Draws:
    """A stand-in for the sensor's generator: ``random((3, p))`` returns the prescribed
    arrays in turn (dropout, outlier, sign rows) and counts the calls."""

    def __init__(self, *arrays):
        self.arrays, self.calls = [np.asarray(a, float) for a in arrays], 0

    def random(self, shape):
        out = self.arrays[self.calls]
        assert out.shape == shape
        self.calls += 1
        return out


# ---- per_channel, delay_steps ------------------------------------------------------------
def test_per_channel_empty_one_or_one_per_channel():
    z = per_channel((), ("a", "b", "c"), "f")
    assert z.dtype == float and z.tolist() == [0.0, 0.0, 0.0]
    assert per_channel((2.5,), ("a", "b", "c"), "f").tolist() == [2.5, 2.5, 2.5]
    assert per_channel(4, ("a", "b"), "f").tolist() == [4.0, 4.0]
    for ints in (4, [4], [1, 2]):                             # one float per channel
        assert per_channel(ints, ("a", "b"), "f").dtype == float
    src = [1.0, -2.0, 3.0]
    got = per_channel(src, ("a", "b", "c"), "f")
    assert got.tolist() == src and got.dtype == float
    arr = np.array(src)
    got = per_channel(arr, ("a", "b", "c"), "f")
    got[0] = 99.0
    assert arr[0] == 1.0                                   # a copy, not a view of the input


def test_per_channel_size_refusals_word_for_word():
    assert refused(per_channel, (1.0, 2.0, 3.0), ("x1", "x2"), "sensor.bias") == (
        "sensor.bias: expected 0, 1 or 2 values (none, one for all, or one per channel "
        "x1, x2), got 3")
    assert refused(per_channel, (1.0, 2.0), ("u",), "actuator.rate", "delays") == (
        "actuator.rate: expected 0 or 1 delays (none, or one for the one channel u), got 2")
    assert refused(per_channel, [0.1] * 2, ("a", "b", "c"), "sensor.dropout",
                   "probabilities") == (
        "sensor.dropout: expected 0, 1 or 3 probabilities (none, one for all, or one per "
        "channel a, b, c), got 2")


def test_delay_steps_whole_multiples_and_the_refusal():
    assert delay_steps("f", (0.0, DT, 7 * DT, 1000 * DT), DT) == (0, 1, 7, 1000)
    assert delay_steps("f", [], DT) == ()
    assert all(type(s) is int for s in delay_steps("f", (3 * DT,), DT))
    # off the grid: the message names the index, dt_physics, the delay and the steps
    assert refused(delay_steps, "sensor.delay", (DT, 2.5 * DT), DT) == (
        f"sensor.delay[1]: must be a whole multiple of dt_physics ({DT} s), got "
        f"{2.5 * DT} s = 2.5 physics steps")
    assert refused(delay_steps, "actuator.delay", (0.5 * DT,), DT).startswith(
        "actuator.delay[0]: must be a whole multiple of dt_physics")


def test_delay_steps_tolerance_is_relative_to_the_steps_and_at_least_one_step():
    """|steps - round(steps)| <= 1e-9 max(steps, 1): 1000 steps tolerate 1e-6 of a step,
    a fraction of a step only 1e-9 of a step."""
    dt = 0.001
    ok = (1000 + 5e-7) * dt                   # 5e-7 steps off, within 1e-6
    bad = (1000 + 5e-6) * dt                  # 5e-6 steps off, beyond
    assert delay_steps("f", (ok,), dt) == (1000,)
    assert "must be a whole multiple" in refused(delay_steps, "f", (bad,), dt)
    assert delay_steps("f", (DT * (1 + 5e-10),), DT) == (1,)      # 5e-10 of one step
    assert "must be a whole multiple" in refused(delay_steps, "f", (DT * 0.5e-8,), DT)
    assert "must be a whole multiple" in refused(delay_steps, "f", (DT * 1e-6,), DT)
    # the tolerance itself is allowed: 1e-9 of a step off 0 (exact: DT is a power of 2)
    assert delay_steps("f", (1e-9 * DT,), DT) == (0,)
    # below two steps the floor is one step: 1.5e-9 off 1 step is beyond it
    assert "must be a whole multiple" in refused(delay_steps, "f", ((1 + 1.5e-9) * DT,), DT)
    assert "must be a whole multiple" in refused(delay_steps, "f", (1.5e-9 * DT,), DT)


# ---- SensorSpec: refusals and bounds -----------------------------------------------------
def sensor_spec(**fields):
    return from_dict(SensorSpec, fields, "sensor")


@pytest.mark.parametrize("fields, message", [
    ({"delay": [0.0, -0.5]}, "sensor.delay[1]: must be >= 0, got -0.5"),
    ({"quantum": [-0.25]}, "sensor.quantum[0]: must be >= 0, got -0.25"),
    ({"dropout": [0.5, 1.0]}, "sensor.dropout[1]: must be in [0, 1.0), got 1.0"),
    ({"dropout": [-0.125]}, "sensor.dropout[0]: must be in [0, 1.0), got -0.125"),
    ({"outlier_prob": [0.0, 1.5], "outlier_size": [1.0]},
     "sensor.outlier_prob[1]: must be in [0, 1.0], got 1.5"),
    ({"outlier_prob": [-0.5], "outlier_size": [1.0]},
     "sensor.outlier_prob[0]: must be in [0, 1.0], got -0.5"),
    ({"outlier_size": [1.0, -2.0]}, "sensor.outlier_size[1]: must be >= 0, got -2.0"),
    ({"outlier_prob": [0.1]}, "sensor.outlier_size: needed (> 0) when outlier_prob is set, "
                              "got []"),
    ({"outlier_prob": [0.0, 0.1], "outlier_size": [0.0, 0.0]},
     "sensor.outlier_size: needed (> 0) when outlier_prob is set, got [0.0, 0.0]"),
])
def test_sensor_spec_refusals_word_for_word(fields, message):
    assert refused(sensor_spec, **fields) == message


@pytest.mark.parametrize("name", ["bias", "delay", "quantum", "dropout", "outlier_prob",
                                  "outlier_size"])
def test_sensor_spec_validate_names_a_non_finite_field(name):
    """``validate`` called on a spec built in Python (from_dict refuses NaN per element
    before): the field's own name."""
    for bad in (float("nan"), float("inf")):
        spec = SensorSpec(**{name: (0.5, bad)}, **({"outlier_size": (1.0,)}
                                                    if name == "outlier_prob" else {}))
        assert refused(spec.validate, "sens") == (
            f"sens.{name}: must be finite (no NaN or inf), got (0.5, {bad})")


def test_sensor_spec_bounds_themselves_are_allowed():
    """0 everywhere, an outlier probability of exactly 1 (closed) and a dropout just
    below 1 (open); a zero outlier probability needs no size; the outlier size check
    looks at any channel."""
    sensor_spec(delay=[0.0], quantum=[0.0], dropout=[0.0], outlier_prob=[0.0],
                outlier_size=[0.0], bias=[-3.0])
    sensor_spec(outlier_prob=[1.0], outlier_size=[0.5])
    sensor_spec(dropout=[1.0 - 2.0 ** -40])
    sensor_spec(outlier_prob=[0.0, 0.25], outlier_size=[0.0, 0.5])
    sensor_spec(outlier_prob=[0.25, 0.0], outlier_size=[0.5, 0.0])


def test_sensor_spec_active_field_by_field():
    assert not SensorSpec().active
    assert not SensorSpec(bias=(0.0, 0.0), delay=(0.0,), quantum=(0.0,)).active
    for name in ("bias", "delay", "quantum", "dropout", "outlier_prob", "outlier_size"):
        assert SensorSpec(**{name: (0.0, 0.25)}).active, name
    assert build_sensor(SensorSpec(bias=(0.0,)), None, DT, 4, None) is None


def test_checked_refuses_an_off_grid_delay_naming_the_section():
    assert refused(sensors.checked, {"delay": [DT, 1.5 * DT]}, DT) == (
        f"sensor.delay[1]: must be a whole multiple of dt_physics ({DT} s), got "
        f"{1.5 * DT} s = 1.5 physics steps")
    spec = sensors.checked({"delay": [2 * DT], "bias": [0.5]}, DT)
    assert spec == SensorSpec(delay=(2 * DT,), bias=(0.5,))
    assert refused(actuators.checked, {"delay": [0.5 * DT]}, DT).startswith(
        "actuator.delay[0]: must be a whole multiple of dt_physics")
    assert actuators.checked({"rate": [2.0]}, DT) == ActuatorSpec(rate=(2.0,))


@pytest.mark.parametrize("field, what", [("bias", "values"), ("quantum", "values"),
                                         ("dropout", "probabilities"),
                                         ("outlier_prob", "probabilities"),
                                         ("outlier_size", "values"), ("delay", "delays")])
def test_sensor_sizes_are_checked_per_field_naming_it(field, what):
    extra = {"outlier_size": (1.0,)} if field == "outlier_prob" else {}
    spec = SensorSpec(**{field: (0.0, 0.0, 0.0)}, **extra)
    assert refused(Sensor, spec, ("x1", "x2"), DT, 4, None) == (
        f"sensor.{field}: expected 0, 1 or 2 {what} (none, one for all, or one per channel "
        "x1, x2), got 3")


def test_sensor_refuses_an_off_grid_delay_itself():
    assert refused(Sensor, SensorSpec(delay=(DT, 1.5 * DT)), ("a", "b"), DT, 4, None) == (
        f"sensor.delay[1]: must be a whole multiple of dt_physics ({DT} s), got "
        f"{1.5 * DT} s = 1.5 physics steps")


# ---- Sensor: delay at the physics step ------------------------------------------------------
def y_true(n, p):
    """A distinct, exact output per physics step and channel."""
    return np.array([1000.0 * (i + 1) + n for i in range(p)])


def drive_delay(steps, sub, ticks):
    """The loop's protocol on a sensor with delays ``steps`` (physics steps): the sample of
    each tick and the physics steps at which it asked to store."""
    p = len(steps)
    sens = Sensor(SensorSpec(delay=tuple(m * DT for m in steps)), tuple("abcdefgh"[:p]),
                  DT, sub, np.random.default_rng(0))
    out, stored = [], []
    n = 0
    for k in range(ticks):
        out.append(sens.after_noise(k, sens.before_noise(n, y_true(n, p))))
        for _ in range(sub):
            n += 1
            if sens.wants(n):
                stored.append(n)
                sens.store(n, y_true(n, p))
    return np.array(out), stored


@pytest.mark.parametrize("steps, sub", [
    ([3], 4), ([4], 4), ([8], 4), ([0, 5], 4), ([1, 4, 6], 4), ([9, 0], 4), ([2], 1),
    ([7, 3], 8), ([16, 1], 8),
])
def test_sensor_delay_is_exact_at_the_physics_step(steps, sub):
    """y_k[i] = y_true(max(k sub - m_i, 0)); the loop is asked to store exactly the
    physics steps some channel reads (offsets -m_i mod sub, never a tick's own step)."""
    ticks = 12
    got, stored = drive_delay(steps, sub, ticks)
    for k in range(ticks):
        for i, m in enumerate(steps):
            assert got[k, i] == y_true(max(k * sub - m, 0), len(steps))[i], (k, i)
    offsets = {(-m) % sub for m in steps if m} - {0}
    want = [n for n in range(1, ticks * sub + 1) if n % sub in offsets]
    assert stored == want


def test_sensor_wants_nothing_without_a_delay_and_holds_the_initial_output():
    sens = Sensor(SensorSpec(bias=(0.5,)), ("a", "b"), DT, 4, np.random.default_rng(0))
    assert not any(sens.wants(n) for n in range(20))
    y = np.array([1.0, 2.0])
    assert sens.before_noise(0, y).tolist() == [1.5, 2.5]
    # a delay of a whole number of ticks: the tick's own step is stored, no other
    got, stored = drive_delay([8], 4, 5)
    assert stored == [] and got[:, 0].tolist() == [1000.0, 1000.0, 1000.0, 1004.0, 1008.0]


def test_sensor_bias_then_delay_per_channel():
    """Bias on the delayed value, one bias per channel (and one for all)."""
    sub = 4
    sens = Sensor(SensorSpec(delay=(2 * DT, 0.0), bias=(0.25, -0.5)), ("a", "b"), DT, sub,
                  np.random.default_rng(0))
    n = 0
    for k in range(4):
        y = sens.before_noise(n, y_true(n, 2))
        assert y.tolist() == [1000.0 + max(n - 2, 0) + 0.25, 2000.0 + n - 0.5]
        for _ in range(sub):
            n += 1
            if sens.wants(n):
                sens.store(n, y_true(n, 2))
    one = Sensor(SensorSpec(bias=(0.75,)), ("a", "b", "c"), DT, sub, None)
    assert one.before_noise(0, np.zeros(3)).tolist() == [0.75, 0.75, 0.75]


# ---- Sensor: outliers, quantization, dropout --------------------------------------------------
def test_outlier_draws_at_their_edges():
    """An outlier where the draw is < prob (strict), sign - where the sign draw is < 0.5
    (strict: 0.5 gives +); per channel size and probability."""
    sens = Sensor(SensorSpec(outlier_prob=(0.25, 0.5), outlier_size=(2.0, 8.0)), ("a", "b"),
                  DT, 4, Draws([[0.9, 0.9], [0.25, 0.4375], [0.0, 0.5]],
                               [[0.9, 0.9], [0.125, 0.5], [0.5, 0.25]],
                               [[0.9, 0.9], [0.0, 0.0], [0.4375, 0.75]]))
    y = np.array([1.0, 1.0])
    assert sens.after_noise(0, y).tolist() == [1.0, 9.0]      # 0.25 !< 0.25; + at 0.5
    assert sens.after_noise(1, y).tolist() == [3.0, 1.0]      # + at 0.5; 0.5 !< 0.5
    assert sens.after_noise(2, y).tolist() == [-1.0, 9.0]
    assert sens.rng.calls == 3


def test_outlier_probability_one_spikes_every_sample():
    sens = Sensor(SensorSpec(outlier_prob=(1.0,), outlier_size=(0.5,)), ("a",), DT, 4,
                  Draws([[0.0], [1.0 - 2.0 ** -53], [0.75]]))
    assert sens.after_noise(0, np.array([2.0])).tolist() == [2.5]


def test_quantization_rounds_to_the_nearest_step_per_channel_and_leaves_q_0_alone():
    """q round(y / q) where q > 0; a channel with q = 0 passes its value exactly."""
    sens = Sensor(SensorSpec(quantum=(0.25, 0.0, 4.0)), ("a", "b", "c"), DT, 4, None)
    y = np.array([1.3, 0.123456789, -5.9])
    with np.errstate(all="raise"):       # as in the loop: no 0 / 0 for the q = 0 channel
        got = sens.after_noise(0, y)
    assert got.tolist() == [1.25, 0.123456789, -4.0]
    assert sens.after_noise(1, np.array([0.374, -1e-3, 6.1])).tolist() == [0.25, -1e-3, 8.0]
    one = Sensor(SensorSpec(quantum=(0.5,)), ("a", "b"), DT, 4, None)
    assert one.after_noise(0, np.array([0.7, -0.8])).tolist() == [0.5, -1.0]


def test_dropout_holds_the_last_delivered_sample_never_the_first():
    """Lost where the draw is < p (strict); tick 0 is delivered whatever its draw; what is
    held is the last DELIVERED (quantized) sample; per channel probabilities."""
    draws = [[[0.0, 0.0], [1, 1], [1, 1]],         # tick 0: delivered anyway
             [[0.5, 0.25], [1, 1], [1, 1]],        # a: 0.5 !< 0.5 delivered; b lost
             [[0.125, 0.75], [1, 1], [1, 1]],      # a lost; b: 0.75 !< 0.5 delivered
             [[0.375, 0.0], [1, 1], [1, 1]]]       # both lost
    sens = Sensor(SensorSpec(dropout=(0.5, 0.5), quantum=(1.0,)), ("a", "b"), DT, 4,
                  Draws(*draws))
    out = [sens.after_noise(k, np.array([10.2 * (k + 1), -3.1 * (k + 1)])).tolist()
           for k in range(4)]
    assert out == [[10.0, -3.0], [20.0, -3.0], [20.0, -9.0], [20.0, -9.0]]
    assert sens.rng.calls == 4
    # the result is the sensor's own float copy
    y = np.array([1, 2])
    got = build_sensor(SensorSpec(dropout=(0.5,)), type("P", (), {
        "output_signals": type("S", (), {"labels": ("a", "b")})()})(), DT, 4,
        Draws([[1, 1], [1, 1], [1, 1]])).after_noise(0, y)
    assert got.dtype == float and got is not y and got.tolist() == [1.0, 2.0]


def test_dropout_per_channel_zero_never_drops():
    sens = Sensor(SensorSpec(dropout=(0.0, 0.5)), ("a", "b"), DT, 4,
                  Draws(*[[[0.0, 0.0], [1, 1], [1, 1]]] * 3))
    out = [sens.after_noise(k, np.array([k, k], float)).tolist() for k in range(3)]
    assert out == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]


def test_every_random_tick_draws_three_uniforms_per_channel_from_the_stream():
    """Common random numbers: the same generator state after n ticks whatever the
    probabilities; no draw at all without a random component."""
    for spec in (SensorSpec(dropout=(0.5,)), SensorSpec(outlier_prob=(0.5,),
                                                        outlier_size=(1.0,)),
                 SensorSpec(dropout=(0.25,), outlier_prob=(1.0,), outlier_size=(1.0,))):
        rng = np.random.default_rng(4)
        sens = Sensor(spec, ("a", "b"), DT, 4, rng)
        for k in range(5):
            sens.after_noise(k, np.zeros(2))
        ref = np.random.default_rng(4)
        ref.random((5, 3, 2))
        assert rng.random() == ref.random()
    rng = np.random.default_rng(4)
    Sensor(SensorSpec(quantum=(1.0,), bias=(1.0,)), ("a",), DT, 4, rng).after_noise(0, np.zeros(1))
    assert rng.random() == np.random.default_rng(4).random()


def test_the_documented_order_on_one_sample():
    """delay -> bias -> (noise) -> outlier -> quantize -> dropout: with delay 1 step, bias
    0.3, an outlier +1 and q = 0.5: y_true(n - 1) + 0.3 + 1 rounded to 0.5."""
    sens = Sensor(SensorSpec(delay=(DT,), bias=(0.3,), outlier_prob=(0.5,),
                             outlier_size=(1.0,), quantum=(0.5,), dropout=(0.5,)),
                  ("a",), DT, 2, Draws([[0.9], [0.0], [0.9]], [[0.9], [0.0], [0.9]],
                                       [[0.0], [0.9], [0.9]]))
    ys = {0: 0.0, 1: 0.1, 2: 0.2, 3: 0.6, 4: 0.9}
    a = sens.after_noise(0, sens.before_noise(0, np.array([ys[0]])))
    assert sens.wants(1) and not sens.wants(2)
    sens.store(1, np.array([ys[1]]))
    b = sens.after_noise(1, sens.before_noise(2, np.array([ys[2]])))
    sens.store(3, np.array([ys[3]]))
    c = sens.after_noise(2, sens.before_noise(4, np.array([ys[4]])))
    # hand: 0 + 0.3 + 1 = 1.3 -> 1.5; 0.1 + 0.3 + 1 = 1.4 -> 1.5; lost -> 1.5
    assert (a.tolist(), b.tolist(), c.tolist()) == ([1.5], [1.5], [1.5])
    sens2 = Sensor(SensorSpec(delay=(DT,), bias=(0.3,), quantum=(0.5,)), ("a",), DT, 2, None)
    sens2.after_noise(0, sens2.before_noise(0, np.array([0.0])))
    sens2.store(1, np.array([0.5]))
    assert sens2.after_noise(1, sens2.before_noise(2, np.array([0.0]))).tolist() == [1.0]


def test_toml_notes_units_of_the_toy_plant():
    from toy_plant import ToyPlant
    notes = sensors.toml_notes(ToyPlant)
    assert notes == {"sensor.delay": "s", "actuator.delay": "s",
                     "sensor.dropout": "probability per sample",
                     "sensor.outlier_prob": "probability per sample",
                     "actuator.rate": "u N/s", "sensor.bias": "x1 m, x2 m/s",
                     "sensor.quantum": "x1 m, x2 m/s", "sensor.outlier_size": "x1 m, x2 m/s",
                     "actuator.low": "u N", "actuator.high": "u N"}
    assert sensors._units(object(), "output_signals") == ""


# ---- ActuatorSpec --------------------------------------------------------------------------
def actuator_spec(**fields):
    return from_dict(ActuatorSpec, fields, "actuator")


@pytest.mark.parametrize("fields, message", [
    ({"rate": [1.0, 0.0]}, "actuator.rate[1]: must be > 0 (input units per s; leave the list "
                           "empty for no rate limit), got 0.0"),
    ({"rate": [-2.0]}, "actuator.rate[0]: must be > 0 (input units per s; leave the list "
                       "empty for no rate limit), got -2.0"),
    ({"delay": [0.0, -0.25]}, "actuator.delay[1]: must be >= 0 s, got -0.25"),
    ({"low": [1.0], "high": [0.5]},
     "actuator.low: must not exceed actuator.high, got low 1 > high 0.5 (input 0)"),
    ({"low": [0.0, 2.5], "high": [1.0, 2.25]},
     "actuator.low: must not exceed actuator.high, got low 2.5 > high 2.25 (input 1)"),
    ({"low": [0.0, 3.0, 5.0], "high": [4.0]},
     "actuator.low: must not exceed actuator.high, got low 5 > high 4 (input 2)"),
    ({"low": [-1.0], "high": [1.0, -2.0]},
     "actuator.low: must not exceed actuator.high, got low -1 > high -2 (input 1)"),
    ({"low": [3.0]}, None), ({"high": [-3.0]}, None),
])
def test_actuator_spec_refusals_word_for_word(fields, message):
    if message is None:                       # one-sided limits: no range to compare
        actuator_spec(**fields)
    else:
        assert refused(actuator_spec, **fields) == message


@pytest.mark.parametrize("name", ["low", "high", "rate", "delay"])
def test_actuator_spec_validate_names_a_non_finite_field(name):
    for bad in (float("nan"), float("inf")):
        spec = ActuatorSpec(**{name: (0.5, bad)})
        assert refused(spec.validate, "act") == (
            f"act.{name}: must be finite (no NaN or inf), got (0.5, {bad})")


def test_actuator_spec_bounds_and_sizes():
    actuator_spec(rate=[2.0 ** -30], delay=[0.0], low=[1.0], high=[1.0])     # bounds allowed
    actuator_spec(low=[1.0, 1.0], high=[1.0, 2.0])
    actuator_spec(low=[5.0, 0.0], high=[1.0, 2.0, 3.0])   # sizes differ: refused at build
    assert not ActuatorSpec().active and not ActuatorSpec(delay=(0.0, 0.0)).active
    for spec in (ActuatorSpec(low=(0.0,)), ActuatorSpec(high=(0.0,)),
                 ActuatorSpec(rate=(1.0,)), ActuatorSpec(delay=(0.0, DT))):
        assert spec.active, spec


# ---- Actuator: range, rate, delay ---------------------------------------------------------------
def actuator(spec, n_in=1, plant_low=None, plant_high=None, sub=4, T=0.25):
    labels = ("u", "v", "w")[:n_in]
    lo = np.full(n_in, -np.inf) if plant_low is None else np.asarray(plant_low, float)
    hi = np.full(n_in, np.inf) if plant_high is None else np.asarray(plant_high, float)
    return Actuator(spec, labels, lo, hi, DT, T, sub)


def test_range_tightens_the_plant_limits_per_channel_and_flags_at_the_bounds():
    act = actuator(ActuatorSpec(low=(-1.0, -5.0), high=(2.0,)), 2,
                   plant_low=[-3.0, -4.0], plant_high=[1.5, 8.0])
    assert act.low.tolist() == [-1.0, -4.0] and act.high.tolist() == [1.5, 2.0]
    for c, r, sat in (([0.5, 0.0], [0.5, 0.0], [False, False]),
                      ([-1.0, 2.0], [-1.0, 2.0], [True, True]),        # at the bounds
                      ([-1.5, 3.0], [-1.0, 2.0], [True, True]),
                      ([1.75, -4.5], [1.5, -4.0], [True, True]),
                      ([1.25, -3.75], [1.25, -3.75], [False, False])):
        act.command(0, np.array(c))
        assert act.applied(0).tolist() == r and act.saturated.tolist() == sat, c
    # one side only: the other is the plant's
    lo_only = actuator(ActuatorSpec(low=(0.5,)), 1, plant_low=[-1.0], plant_high=[1.0])
    assert (lo_only.low.tolist(), lo_only.high.tolist()) == ([0.5], [1.0])
    hi_only = actuator(ActuatorSpec(high=(0.5,)), 1)
    assert (hi_only.low.tolist(), hi_only.high.tolist()) == ([-np.inf], [0.5])


@pytest.mark.parametrize("field, what", [("low", "values"), ("high", "values"),
                                         ("rate", "values"), ("delay", "delays")])
def test_actuator_sizes_are_checked_per_field_naming_it(field, what):
    spec = ActuatorSpec(**{field: (0.5, 0.5, 0.5)})
    assert refused(actuator, spec, 2) == (
        f"actuator.{field}: expected 0, 1 or 2 {what} (none, one for all, or one per "
        "channel u, v), got 3")


def test_actuator_refuses_an_off_grid_delay_itself():
    assert refused(actuator, ActuatorSpec(delay=(0.0, 2.5 * DT)), 2) == (
        f"actuator.delay[1]: must be a whole multiple of dt_physics ({DT} s), got "
        f"{2.5 * DT} s = 2.5 physics steps")


def test_an_empty_range_after_the_plant_limits_is_refused_word_for_word():
    msg = refused(actuator, ActuatorSpec(low=(0.0, 2.0)), 2, plant_low=[-1.0, -1.0],
                  plant_high=[1.0, 1.5])
    assert msg == ("actuator.low: the range of input v is empty once the plant's own "
                   "limits [-1, 1.5] apply (low 2 > high 1.5)")
    msg = refused(actuator, ActuatorSpec(high=(-2.0,)), 1, plant_low=[-1.0],
                  plant_high=[1.0])
    assert msg == ("actuator.low: the range of input u is empty once the plant's own "
                   "limits [-1, 1] apply (low -1 > high -2)")
    # touching ranges are not empty
    act = actuator(ActuatorSpec(low=(1.0,)), 1, plant_low=[-1.0], plant_high=[1.0])
    act.command(0, np.array([0.0]))
    assert act.applied(0).tolist() == [1.0]


def test_rate_limit_exactly_at_the_limit_and_the_first_command():
    """rate 2 per s, T = 0.25 s: steps of at most 0.5; r_0 = a_0 (no limit at k = 0);
    a change of exactly 0.5 passes unflagged."""
    act = actuator(ActuatorSpec(rate=(2.0,)), 1)
    seq = [(3.0, 3.0, False), (3.5, 3.5, False), (2.0, 3.0, True), (2.5, 2.5, False),
           (2.0, 2.0, False), (4.0, 2.5, True), (2.75, 2.75, False)]
    for k, (c, r, sat) in enumerate(seq):
        act.command(k, np.array([c]))
        assert act.applied(0).tolist() == [r] and act.saturated.tolist() == [sat], k
    assert act.arrays.step.tolist() == [0.5]
    per = actuator(ActuatorSpec(rate=(2.0, 8.0)), 2)
    per.command(0, np.zeros(2))
    per.command(1, np.array([5.0, 5.0]))
    assert per.applied(0).tolist() == [0.5, 2.0]
    assert np.isinf(actuator(ActuatorSpec(low=(0.0,))).arrays.step).all()   # no rate limit


def test_rate_limit_after_the_range_limit():
    """The rate acts on the range-limited value: r_k - r_{k-1} <= rate T toward
    clip(c, low, high)."""
    act = actuator(ActuatorSpec(rate=(2.0,), low=(-1.0,), high=(1.0,)), 1)
    out = []
    for k, c in enumerate([5.0, -5.0, -5.0, -5.0, -5.0, 0.75]):
        act.command(k, np.array([c]))
        out.append((act.applied(0)[0], bool(act.saturated[0])))
    assert out == [(1.0, True), (0.5, True), (0.0, True), (-0.5, True), (-1.0, True),
                   (-0.5, True)]


def applied_inputs(act, commands, sub):
    """u at every physics step of the run: (ticks * sub, m)."""
    rows = []
    for k, c in enumerate(commands):
        act.command(k, np.asarray(c, float))
        rows += [np.array(act.applied(j)) for j in range(sub)]
    return np.array(rows)


@pytest.mark.parametrize("steps, sub", [
    ([1], 4), ([4], 4), ([3], 4), ([5], 4), ([8], 4), ([0, 6], 4), ([9, 2, 4], 4),
    ([2], 1), ([7, 16], 8),
])
def test_input_delay_at_exact_physics_and_tick_multiples(steps, sub):
    """u(n) = r_{(n - m) // sub} with r_0 held before t = delay, channel by channel."""
    ticks = 10
    m_in = len(steps)
    act = actuator(ActuatorSpec(delay=tuple(m * DT for m in steps)), m_in, sub=sub)
    cmds = [[100.0 * (i + 1) + k for i in range(m_in)] for k in range(ticks)]
    U = applied_inputs(act, cmds, sub)
    for n in range(ticks * sub):
        for i, m in enumerate(steps):
            assert U[n, i] == cmds[max(n - m, 0) // sub][i], (n, i)
    assert bool(act.arrays.delayed[0]) is any(steps)


def test_zero_delays_alone_use_the_limited_command():
    act = actuator(ActuatorSpec(delay=(0.0,), rate=(1.0,)), 1, sub=4)
    assert not act.arrays.delayed[0]
    U = applied_inputs(act, [[0.0], [1.0]], 4)
    assert U[:, 0].tolist() == [0.0] * 4 + [0.25] * 4


def test_build_actuator_passes_the_plant_limits_and_is_none_when_ideal():
    from toy_plant import ToyParams, ToyPlant
    plant = ToyPlant(ToyParams(u_max=2.0), DT)
    assert build_actuator(ActuatorSpec(delay=(0.0,)), plant, DT, 0.25, 4) is None
    act = build_actuator(ActuatorSpec(rate=(1.0,)), plant, DT, 0.25, 4)
    assert (act.low.tolist(), act.high.tolist()) == ([-2.0], [2.0])
    assert act.arrays.step.tolist() == [0.25]
    act = build_actuator(ActuatorSpec(delay=(3 * DT,)), plant, DT, 0.25, 4)
    assert applied_inputs(act, [[1.0], [2.0]], 4)[:, 0].tolist() == [1.0] * 7 + [2.0]


def test_a_delayed_actuator_in_the_loop_records_the_first_applied_input():
    """The generic loop on the toy plant: u recorded at tick k is u(k sub), u_cmd the
    command; with a delay of one tick exactly u_k = u_cmd_{k-1}."""
    sc = mjdob.from_spec(toy_spec(horizon=0.1, actuator={"delay": [0.01]}))
    res = mjdob.run(sc)
    assert res.ok
    assert np.array_equal(res.u[1:, 0], res.u_cmd[:-1, 0])
    assert res.u[0, 0] == res.u_cmd[0, 0]


# ---- drift: terms, shapes, refusals ----------------------------------------------------------
def term(**fields):
    return from_dict(DriftTerm, {"param": "C2", **fields}, "drift[0]")


@pytest.mark.parametrize("fields, message", [
    ({"start": -0.5}, "drift[0].start: must be >= 0 s, got -0.5"),
    ({"shape": "ramp"}, "drift[0].duration: a ramp needs duration > 0 s, got None"),
    ({"shape": "ramp", "duration": 0.0}, "drift[0].duration: a ramp needs duration > 0 s, "
                                         "got 0.0"),
    ({"shape": "sine", "period": -1.0}, "drift[0].period: a sine needs period > 0 s, "
                                        "got -1.0"),
    ({"shape": "sine"}, "drift[0].period: a sine needs period > 0 s, got None"),
    ({"duration": 1.0}, "drift[0].duration: only a ramp takes duration; shape is 'step'"),
    ({"period": 1.0}, "drift[0].period: only a sine takes period; shape is 'step'"),
    ({"shape": "sine", "period": 1.0, "duration": 1.0},
     "drift[0].duration: only a ramp takes duration; shape is 'sine'"),
    ({"shape": "ramp", "duration": 1.0, "period": 1.0},
     "drift[0].period: only a sine takes period; shape is 'ramp'"),
    ({"amount": -1.0}, "drift[0].amount: the parameter would reach 0 times its true value; "
                       "it must stay > 0 (amount > -1), got -1.0"),
    ({"shape": "ramp", "duration": 2.0, "amount": -1.5},
     "drift[0].amount: the parameter would reach -0.5 times its true value; it must stay "
     "> 0 (amount > -1), got -1.5"),
    ({"shape": "sine", "period": 1.0, "amount": 1.0},
     "drift[0].amount: the parameter would reach 0 times its true value; it must stay > 0 "
     "(amount > -1, |amount| < 1 for a sine), got 1.0"),
    ({"shape": "sine", "period": 1.0, "amount": -1.25},
     "drift[0].amount: the parameter would reach -0.25 times its true value; it must stay "
     "> 0 (amount > -1, |amount| < 1 for a sine), got -1.25"),
    ({"shape": "wave"}, "drift[0].shape: unknown value 'wave'; allowed: ramp, sine, step"),
])
def test_drift_term_refusals_word_for_word(fields, message):
    assert refused(term, **fields) == message


def test_drift_term_bounds_themselves():
    term(start=0.0, amount=-0.999)
    term(shape="ramp", duration=2.0 ** -20, amount=-0.999)
    term(shape="sine", period=2.0 ** -20, amount=-0.999)
    term(shape="sine", period=1.0, amount=0.999)
    term(amount=5.0)                                        # a step may grow without bound
    term(shape="ramp", duration=1.0, amount=5.0)


def test_drift_shapes_at_their_start_and_end_times():
    """s(start) is the shape's value at tau = 0 (a step is on at its start, strict tau < 0
    off); a ramp reaches amount exactly at start + duration and stays; a sine follows
    sin(2 pi tau / period) from its start."""
    step = DriftTerm("C2", "step", start=0.5, amount=-0.25)
    assert [step.relative(t) for t in (0.0, 0.5 - 2.0 ** -40, 0.5, 0.75, 1e6)] == \
        [0.0, 0.0, -0.25, -0.25, -0.25]
    ramp = DriftTerm("C2", "ramp", start=0.5, amount=0.75, duration=2.0)
    assert [ramp.relative(t) for t in (0.25, 0.5, 1.0, 1.5, 2.5, 3.0, 100.0)] == \
        [0.0, 0.0, 0.1875, 0.375, 0.75, 0.75, 0.75]
    sine = DriftTerm("C2", "sine", start=0.5, amount=0.5, period=2.0)
    for t in (0.0, 0.25, 0.5, 1.0, 1.25, 2.0, 3.1):
        tau = t - 0.5
        assert sine.relative(t) == (0.0 if tau < 0 else 0.5 * math.sin(math.pi * tau)), t
    assert sine.relative(1.0) == 0.5 and sine.relative(2.0) == pytest.approx(-0.5, abs=0)
    assert DriftTerm("C2", "ramp", start=0.0, amount=1.0, duration=4.0).relative(0.0) == 0.0


def test_drift_extremes_per_shape_and_sign():
    assert DriftTerm("C2", "step", amount=0.25).extremes() == (0.0, 0.25)
    assert DriftTerm("C2", "step", amount=-0.25).extremes() == (-0.25, 0.0)
    assert DriftTerm("C2", "ramp", amount=-0.5, duration=1.0).extremes() == (-0.5, 0.0)
    assert DriftTerm("C2", "ramp", amount=0.5, duration=1.0).extremes() == (0.0, 0.5)
    assert DriftTerm("C2", "sine", amount=-0.5, period=1.0).extremes() == (-0.5, 0.5)
    assert DriftTerm("C2", "sine", amount=0.5, period=1.0).extremes() == (-0.5, 0.5)


# ---- drift_terms: the plant's side --------------------------------------------------------------
def hvac_terms(data, dt=0.5, **mismatch):
    from mjdob.plants.hvac import HVACParams
    from mjdob.registry import PLANTS
    p = HVACParams()
    true = dataclasses.replace(p, **{k: getattr(p, k) * (1 + v) for k, v in mismatch.items()})
    return drift.drift_terms(data, PLANTS["hvac"], p, true, dt)


def test_drift_terms_refusals_word_for_word():
    assert refused(hvac_terms, {"param": "C2"}) == (
        "drift: expected a list of tables ([[drift]]), got {'param': 'C2'}")
    assert refused(hvac_terms, "C2") == "drift: expected a list of tables ([[drift]]), got 'C2'"
    assert hvac_terms([]) == () and hvac_terms(()) == ()
    assert refused(hvac_terms, [{"param": "C2", "amount": 0.1},
                                {"param": "To", "amount": 0.1}]) == (
        "drift[1].param: To of plant 'hvac' cannot change during a run; parameters that "
        "can: C1, C2, R, Ro, cp")
    assert refused(hvac_terms, [{"param": "C2", "shape": "sine", "amount": 0.1,
                                 "period": 1.0}]) == (
        "drift[0].period: 1.0 s is at or below two physics steps (2 dt_physics = 1 s); "
        "the schedule would alias")
    hvac_terms([{"param": "C2", "shape": "sine", "amount": 0.1, "period": 1.0 + 2 ** -40}])
    # terms on one parameter add their extremes: exactly 0 is refused
    assert refused(hvac_terms, [{"param": "R", "amount": -0.5},
                                {"param": "R", "shape": "ramp", "amount": -0.5,
                                 "duration": 1.0}]) == (
        "drift: the terms on R together reach 0 times its true value; it must stay > 0")
    got = hvac_terms([{"param": "R", "amount": -0.5},
                      {"param": "R", "shape": "ramp", "amount": -0.25, "duration": 1.0},
                      {"param": "cp", "shape": "sine", "amount": 0.5, "period": 10.0}])
    assert [(t.param, t.shape) for t in got] == [("R", "step"), ("R", "ramp"),
                                                  ("cp", "sine")]


def test_drift_of_a_parameter_that_is_zero_in_the_true_plant():
    assert refused(hvac_terms, [{"param": "C2", "amount": 0.1}], C2=-1.0) == (
        "drift[0].param: C2 is 0 in the true plant, and a relative change leaves it 0; "
        "set params.C2 first")


@dataclasses.dataclass(frozen=True)
class ManyParams:
    """13 drifting floats; valid while a + b <= 3 (a check that only a corner can fail)."""
    DRIFTING = {f"p{i}": "1" for i in range(13)} | {"a": "1", "b": "1"}
    a: float = 1.0
    b: float = 1.0
    p0: float = 1.0
    p1: float = 1.0
    p2: float = 1.0
    p3: float = 1.0
    p4: float = 1.0
    p5: float = 1.0
    p6: float = 1.0
    p7: float = 1.0
    p8: float = 1.0
    p9: float = 1.0
    p10: float = 1.0
    p11: float = 1.0
    p12: float = 1.0
    n: int = 3

    def validate(self, where):
        if self.a + self.b > 3.0:
            raise ConfigError(f"{where}.a: a + b must be <= 3, got {self.a + self.b:.6g}")


class ManyKind:
    name = "many"
    params = ManyParams


def many_terms(data):
    return drift.drift_terms(data, ManyKind, ManyParams(), ManyParams(), 0.5)


def test_drift_at_most_twelve_parameters_and_every_corner_checked():
    twelve = [{"param": f"p{i}", "amount": 0.1} for i in range(12)]
    assert len(many_terms(twelve)) == 12
    assert len(many_terms(twelve + [{"param": "p0", "amount": 0.2}])) == 13   # 12 names
    assert refused(many_terms, twelve + [{"param": "p12", "amount": 0.1}]) == (
        "drift: at most 12 parameters may drift, got 13 (" +
        ", ".join(f"p{i}" for i in range(13)) + ")")
    assert refused(many_terms, [{"param": "n", "amount": 0.1}]).startswith(
        "drift[0].param: unknown value 'n'; allowed: a, b, p0")
    # a = 1.5, b = 1.5 only together break a + b <= 3: every corner is checked
    many_terms([{"param": "a", "amount": 0.5}, {"param": "b", "amount": 0.5}])
    assert refused(many_terms, [{"param": "a", "amount": 0.5},
                                {"param": "b", "amount": 0.75}]) == (
        # issue 19 J: the drift terms are named, the plant's check is the reason
        "drift[0].amount, drift[1].amount: at the drift's extreme a = 1.5 (1.5 x its true "
        "value), b = 1.75 (1.75 x its true value) the plant is invalid (params.a: a + b "
        "must be <= 3, got 3.25); drift less")
    assert refused(many_terms, [{"param": "a", "shape": "sine", "amount": 0.75,
                                 "period": 10.0},
                                {"param": "b", "amount": -0.5},
                                {"param": "b", "shape": "ramp", "amount": 1.0,
                                 "duration": 1.0}]) == (     # highs: a 1.75, b 1 + 0 + 1
        "drift[0].amount, drift[1].amount, drift[2].amount: at the drift's extreme a = 1.75 "
        "(1.75 x its true value), b = 2 (2 x its true value) the plant is invalid (params.a: "
        "a + b must be <= 3, got 3.75); drift less")


# ---- Schedule and LiveTruth ------------------------------------------------------------------
def test_schedule_values_sum_the_terms_on_one_parameter():
    from mjdob.plants.hvac import HVACParams
    p = HVACParams()
    terms = (DriftTerm("R", "step", 1.0, 0.5), DriftTerm("cp", "ramp", 0.0, -0.5, duration=4.0),
             DriftTerm("R", "ramp", 0.0, 0.25, duration=2.0))
    s = Schedule(terms, p)
    assert s.names == ("R", "cp") and s.signals.labels == ("R", "cp")
    assert s.signals.units == (HVACParams.DRIFTING["R"], HVACParams.DRIFTING["cp"])
    assert s.values(0.0) == (p.R, p.cp)
    assert s.values(1.0) == (p.R * (1 + 0.5 + 0.125), p.cp * (1 - 0.125))
    assert s.values(8.0) == (p.R * 1.75, p.cp * 0.5)
    new = s.params((2.0, 3.0))
    assert new.R == 2.0 and new.cp == 3.0 and new.C1 == p.C1 and type(new) is HVACParams
    assert p.R != 2.0                                        # the base is untouched


def test_schedule_params_of_a_slotted_dataclass():
    @dataclasses.dataclass(frozen=True, slots=True)
    class Slotted:
        k: float = 1.0
        c: float = 2.0
    s = Schedule((DriftTerm("c", "step", 0.0, 1.0),), Slotted())
    assert s.signals.units == ("",)
    assert s.params((5.0,)) == Slotted(1.0, 5.0)


class Recording:
    """A plant stand-in that logs set_true_params."""
    dt = 0.5

    def __init__(self):
        self.log = []

    def set_true_params(self, p):
        self.log.append(p)


class NoTerms:
    state_dependent = False

    def add_state(self, row, plant, t):  # pragma: no cover - never called
        raise AssertionError


class StateTerms:
    state_dependent = True

    def __init__(self):
        self.calls = []

    def add_state(self, row, plant, t):
        self.calls.append((plant, t))
        row += t


def test_live_truth_sets_the_parameters_only_when_they_change():
    from mjdob.plants.hvac import HVACParams
    p = HVACParams()
    s = Schedule((DriftTerm("R", "step", 1.0, 0.5),), p)
    live = LiveTruth(s, NoTerms(), 0.5)
    assert live.theta == (p.R,) and live.signals()["theta"] == s.signals
    plant = Recording()
    thetas = []
    for n in range(5):                                        # t = 0, 0.5, 1, 1.5, 2
        live.before_step(plant, n, np.zeros(1))
        thetas.append(live.theta)
    assert thetas == [(p.R,)] * 2 + [(1.5 * p.R,)] * 3
    assert [q.R for q in plant.log] == [1.5 * p.R]           # once, at the step
    # a reset run: step 0 starts from the built parameters again
    live.before_step(plant, 0, np.zeros(1))
    assert [q.R for q in plant.log] == [1.5 * p.R] and live.theta == (p.R,)
    live.before_step(plant, 2, np.zeros(1))
    assert [q.R for q in plant.log] == [1.5 * p.R] * 2
    arrays = {"theta": np.zeros((3, 1))}
    live.record(arrays, 1)
    assert arrays["theta"][:, 0].tolist() == [0.0, 1.5 * p.R, 0.0]


def test_live_truth_without_a_schedule_adds_the_state_terms_at_the_step_time():
    dist = StateTerms()
    live = LiveTruth(None, dist, 0.25)
    assert live.theta is None and live.signals() == {}
    row, plant = np.zeros(2), Recording()
    live.before_step(plant, 3, row)
    assert dist.calls == [(plant, 0.75)] and row.tolist() == [0.75, 0.75]
    arrays = {}
    live.record(arrays, 0)
    assert arrays == {}


def test_live_truth_and_runs_in_loop_from_a_scenario():
    base = mjdob.from_spec(toy_spec(horizon=0.1))
    assert drift.live_truth(base, None, NoTerms()) is None
    assert not drift.runs_in_loop(base)
    d = mjdob.get_scenario("ucat-paper").to_dict()
    d["disturbances"] = [{"kind": "current", "channel": "wrench", "speed": 0.1}]
    current = mjdob.from_spec(d)
    assert not current.drift and drift.runs_in_loop(current)
    from mjdob.sim import build
    parts = build(current)             # a state term alone: a LiveTruth without schedule
    try:
        assert parts.live.schedule is None and parts.live.theta is None
        assert parts.live.dt == current.dt_physics
    finally:
        parts.plant.close()
    hv = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                               ["drift.0.param=C2", "drift.0.amount=0.1"])
    assert drift.runs_in_loop(hv)

    class Rigid:
        pass
    assert refused(drift.live_truth, hv, Rigid(), NoTerms()) == (
        "drift: the Rigid of plant 'hvac' cannot change its parameters during a run (it "
        "has no set_true_params)")


def test_writable_model_copies_once_and_leaves_the_shared_model():
    from mjdob.plants.ucat import UCATParams, UCATPlant
    plant = UCATPlant(UCATParams(), 0.005)
    shared = plant.model
    own = drift.writable_model(plant)
    assert own is plant.model and own is not shared
    assert drift.writable_model(plant) is own            # made on the first call only
    scratch = plant._scratch
    drift.writable_model(plant)
    assert plant._scratch is scratch
    plant.close()
