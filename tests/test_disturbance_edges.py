"""Disturbance terms at their edges, checked against independent values.

- pulses on a dyadic physics grid (every time exact in binary): a pulse covers exactly
  ``width / dt`` steps, the half-open window ``[start, start + width)``, so an impulse
  delivers exactly its area and a train exactly ``count * width * value``;
- a zero component of a vector amplitude gives exact zeros (not 0/0) outside the window;
- boundary values of each parameter: the documented bound itself is accepted (``>= 0``)
  or refused (``> 0``), and the message names the field, the bound and the value;
- a value of the wrong length names its field and the channel's width;
- several channels: each term lands in its own channel's columns of ``block`` and
  ``derivative_block``, and ``split`` cuts a row back into the channels; a plant with no
  channel gets ``(T, 0)`` blocks;
- the OU noise of a two-step grid is the exact recursion of the seeded normal draws.
"""
import dataclasses
import math

import numpy as np
import pytest

from mjdob.disturbances import (KINDS, OU, Chirp, Constant, DisturbanceSignals, Impulse,
                                Pulse, Ramp, Sine, Step, White, term_from_dict)
from mjdob.errors import ConfigError
from mjdob.plants.base import Channel, Signals

DT = 2.0 ** -10                 # a dyadic physics step: k * DT is exact
ONE = (Channel("w", Signals(("w",), ("W",))),)
THREE = (Channel("wrench", Signals(("Fx", "Fy", "Mz"), ("N", "N", "N m"))),)


def signals(terms, channels=THREE, horizon=2.0, dt=DT, seed=0):
    parsed = [term_from_dict(t, f"disturbances[{i}]") for i, t in enumerate(terms)]
    return DisturbanceSignals(parsed, channels, horizon, dt, np.random.default_rng(seed))


def refused(terms, message, channels=THREE, dt=DT):
    with pytest.raises(ConfigError) as err:
        signals(terms, channels, dt=dt)
    assert str(err.value) == message
    return err


# ---------------------------------------------------------------- pulses on the grid

def test_an_impulse_covers_exactly_width_over_dt_steps_and_delivers_its_area():
    width, area = 2.0 ** -5, 0.75             # 32 steps
    s = signals([{"kind": "impulse", "channel": "wrench", "time": 0.5, "area": area,
                  "width": width}])
    v = s.block(0, int(2.0 / DT))[:, 0]
    on = np.flatnonzero(v)
    assert on.tolist() == list(range(512, 512 + 32))    # steps 0.5/DT .. (0.5+width)/DT - 1
    assert np.sum(v) * DT == area                       # exact on the dyadic grid


def test_a_single_pulse_is_on_from_its_start_up_to_but_not_at_its_end():
    s = signals([{"kind": "pulse", "channel": "wrench", "start": 0.25, "width": 0.125,
                  "value": 2.0}])
    got = s._eval(0, np.array([0.25 - DT, 0.25, 0.375 - DT, 0.375]))[:, 0]
    assert got.tolist() == [0.0, 2.0, 2.0, 0.0]


def test_a_pulse_train_delivers_count_pulses_of_width_over_dt_steps_each():
    start, width, period, count, value = 0.25, 2.0 ** -5, 0.125, 3, -1.5
    s = signals([{"kind": "pulse", "channel": "wrench", "start": start, "width": width,
                  "value": value, "period": period, "count": count}])
    v = s.block(0, int(2.0 / DT))[:, 1]
    want = []
    for k in range(count):
        first = round((start + k * period) / DT)
        want += list(range(first, first + round(width / DT)))
    assert np.flatnonzero(v).tolist() == want
    assert np.sum(v) * DT == count * width * value


def test_a_zero_amplitude_component_is_exactly_zero_outside_the_window():
    chirp = signals([{"kind": "chirp", "channel": "wrench", "amplitude": [1.0, 0.0, -2.0],
                      "start": 0.5}])
    pulse = signals([{"kind": "pulse", "channel": "wrench", "start": 0.5, "width": 0.25,
                      "value": [3.0, 0.0, 1.0]}])
    t = np.array([0.0, 0.25])        # before the start
    with np.errstate(all="raise"):   # 0 / 0 would raise here
        for s in (chirp, pulse):
            assert np.array_equal(s._eval(0, t), np.zeros((2, 3)))
        assert np.array_equal(chirp.derivative_block(t), np.zeros((2, 3)))
        assert np.array_equal(pulse._eval(0, np.array([0.9])), np.zeros((1, 3)))


# ---------------------------------------------------------------- bounds of each parameter

def test_the_documented_bounds_themselves_are_accepted():
    """``>= 0`` and ``>= 1`` bounds include the bound; the values at the bound are the
    closed forms: a ramp with stop == start is zero, a 0 Hz sine is amp sin(phase), an OU
    of std 0 is zero, a chirp from 0 Hz starts as sin(phase), one pulse is one window."""
    s = signals([
        {"kind": "ramp", "channel": "wrench", "start": 1.0, "slope": 3.0, "stop": 1.0},
        {"kind": "sine", "channel": "wrench", "amplitude": 2.0, "frequency": 0.0, "phase": 0.5},
        {"kind": "ou", "channel": "wrench", "std": 0.0, "tau": 1.0},
        {"kind": "white", "channel": "wrench", "std": [0.0, 0.0, 0.0]},
    ])
    t = np.array([0.0, 1.0, 1.5])
    assert np.array_equal(s._eval(0, t), np.full((3, 3), 2.0 * math.sin(0.5)))
    assert np.array_equal(s.derivative_block(t), np.zeros((3, 3)))
    chirp = signals([{"kind": "chirp", "channel": "wrench", "amplitude": 1.0, "f0": 0.0,
                      "f1": 0.0, "duration": 0.5, "phase": 0.25}])
    assert np.array_equal(chirp._eval(0, t), np.full((3, 3), math.sin(0.25)))
    one = signals([{"kind": "pulse", "channel": "wrench", "start": 0.0, "width": 0.25,
                    "value": 1.0, "period": 0.5, "count": 1}])
    assert one._eval(0, np.array([0.0, 0.5, 1.0]))[:, 0].tolist() == [1.0, 0.0, 0.0]


def test_a_pulse_exactly_one_physics_step_wide_is_accepted_and_fills_that_step():
    s = signals([{"kind": "pulse", "channel": "wrench", "start": 0.5, "width": DT,
                  "value": 1.0},
                 {"kind": "impulse", "channel": "wrench", "time": 1.0, "area": 1.0,
                  "width": DT}])
    v = s.block(0, int(2.0 / DT))[:, 0]
    assert np.flatnonzero(v).tolist() == [512, 1024]
    assert v[1024] * DT == 1.0
    refused([{"kind": "pulse", "channel": "wrench", "width": DT * 0.99, "value": 1.0}],
            f"disturbances[0].width: a pulse shorter than the physics step dt_physics = {DT} s "
            f"could fall between two steps; got {DT * 0.99} s")


@pytest.mark.parametrize("term, message", [
    ({"kind": "sine", "channel": "wrench", "frequency": -1.0},
     "disturbances[0].frequency: must be >= 0 Hz, got -1.0"),
    ({"kind": "ou", "channel": "wrench", "std": [0.1, -0.2, 0.0]},
     "disturbances[0].std: must be >= 0, got (0.1, -0.2, 0.0)"),
    ({"kind": "chirp", "channel": "wrench", "duration": 0.0},
     "disturbances[0].duration: must be > 0 s, got 0.0"),
    ({"kind": "pulse", "channel": "wrench", "width": 0.25, "period": 0.25},
     "disturbances[0].period: must be > width (0.25 s), got 0.25"),
    ({"kind": "ramp", "channel": "wrench", "start": 1.0, "stop": 0.5},
     "disturbances[0].stop: must be >= start (1.0), got 0.5"),
    ({"channel": "wrench"},
     # every registered kind, as the registry holds them (new kinds join the list)
     "disturbances[0].kind: missing; allowed: " + ", ".join(sorted(KINDS))),
])
def test_a_value_past_the_bound_is_refused_naming_field_bound_and_value(term, message):
    refused([term], message)


def test_short_chirps_and_single_pulses_are_not_refused():
    """Neither ``duration > 1`` nor ``count >= 2`` is a rule: 0.5 s and one pulse are fine."""
    s = signals([{"kind": "chirp", "channel": "wrench", "amplitude": 1.0, "f0": 1.0, "f1": 1.0,
                  "duration": 0.5},
                 {"kind": "pulse", "channel": "wrench", "width": 0.25, "value": 1.0,
                  "period": 0.5, "count": 1}])
    t = np.array([0.125])
    assert s._eval(0, t)[0, 0] == pytest.approx(math.sin(2 * math.pi * 0.125) + 1.0, abs=1e-15)


@pytest.mark.parametrize("term, field", [
    (Constant("wrench", float("nan")), "value"),
    (Step("wrench", 0.0, float("inf")), "value"),
    (Ramp("wrench", 0.0, float("nan")), "slope"),
    (Sine("wrench", float("nan")), "amplitude"),
    (White("wrench", float("nan")), "std"),
    (OU("wrench", float("nan")), "std"),
    (Chirp("wrench", float("nan")), "amplitude"),
    (Chirp("wrench", 1.0, phase=float("inf")), "phase"),
    (Pulse("wrench", value=float("nan")), "value"),
    (Impulse("wrench", area=float("nan")), "area"),
])
def test_a_terms_own_validate_names_the_non_finite_field(term, field):
    """``validate`` called on a term built in Python (not through ``from_dict``)."""
    with pytest.raises(ConfigError) as err:
        term.validate("d[3]")
    assert str(err.value).startswith(f"d[3].{field}: must be finite (no NaN or inf), got ")


# ---------------------------------------------------------------- wrong lengths name their field

@pytest.mark.parametrize("kind, field, extra", [
    ("constant", "value", {}), ("step", "value", {}), ("ramp", "slope", {}),
    ("sine", "amplitude", {}), ("sine", "phase", {"amplitude": 1.0}),
    ("chirp", "amplitude", {}), ("chirp", "phase", {"amplitude": 1.0}),
    ("pulse", "value", {}), ("impulse", "area", {}),
    ("white", "std", {}), ("ou", "std", {}),
])
def test_a_value_of_the_wrong_length_names_its_field_and_the_channel_width(kind, field, extra):
    term = {"kind": kind, "channel": "wrench", field: [1.0, 2.0], **extra}
    ok = {"kind": "constant", "channel": "wrench", "value": 0.0}
    refused([ok, term],
            f"disturbances[1].{field}: expected 1 or 3 values for this channel, got 2")
    refused([{**term, "channel": "w"}],
            f"disturbances[0].{field}: expected 1 value for this channel, got 2", channels=ONE)


def test_an_unknown_channel_is_named_with_the_terms_index():
    refused([{"kind": "constant", "channel": "wrench"}, {"kind": "constant", "channel": "force"}],
            "disturbances[1].channel: unknown value 'force'; allowed: wrench")


def test_a_term_of_no_known_kind_is_refused_by_name():
    @dataclasses.dataclass(frozen=True)
    class Gust:
        channel: str

    with pytest.raises(ConfigError) as err:
        DisturbanceSignals([Gust("wrench")], THREE, 1.0, DT, np.random.default_rng(0))
    assert str(err.value).startswith("disturbances[0]: unsupported disturbance term ")
    assert "Gust(channel='wrench')" in str(err.value)


# ---------------------------------------------------------------- several channels, none

def test_each_term_lands_in_its_own_channels_columns():
    chans = (Channel("a", Signals(("a",), ("N",))),
             Channel("b", Signals(("b1", "b2"), ("N", "N"))),
             Channel("c", Signals(("c",), ("N",))))
    s = signals([{"kind": "constant", "channel": "c", "value": 7.0},
                 {"kind": "constant", "channel": "a", "value": 1.0},
                 {"kind": "ramp", "channel": "b", "slope": [2.0, 3.0]},
                 {"kind": "sine", "channel": "c", "amplitude": 1.0, "frequency": 0.25}],
                channels=chans)
    t = 0.5
    sin, cos = math.sin(2 * math.pi * 0.25 * t), 2 * math.pi * 0.25 * math.cos(2 * math.pi * 0.25 * t)
    row = s.block(int(t / DT), 1)[0]
    assert row == pytest.approx([1.0, 2.0 * t, 3.0 * t, 7.0 + sin], abs=1e-15)
    parts = s.value(int(t / DT), t)
    assert list(parts) == ["a", "b", "c"]
    assert [p.tolist() for p in parts.values()] == [[1.0], [2.0 * t, 3.0 * t], [row[3]]]
    d = s.derivative(t)
    assert [p.tolist() for p in d.values()] == [[0.0], [2.0, 3.0], [pytest.approx(cos, abs=1e-15)]]
    assert s.derivative_block(np.array([t, t])).shape == (2, 4)


def test_a_plant_without_channels_gets_empty_blocks():
    s = DisturbanceSignals([], (), 1.0, DT, np.random.default_rng(0))
    assert s.block(0, 3).shape == (3, 0)
    assert s.derivative_block(np.array([0.0, 1.0])).shape == (2, 0)
    assert s.value(0, 0.0) == {} and s.noisy is False


def test_derivative_block_takes_one_time_or_a_list():
    s = signals([{"kind": "sine", "channel": "wrench", "amplitude": 1.0, "frequency": 1.0}])
    want = 2 * math.pi * math.cos(2 * math.pi * 0.125)
    assert s.derivative_block(0.125).tolist() == s.derivative_block([0.125]).tolist()
    assert s.derivative_block(0.125)[0] == pytest.approx([want] * 3, abs=1e-15)
    assert s.noisy is False


# ---------------------------------------------------------------- OU on the shortest grid

def test_ou_on_a_two_step_grid_is_the_exact_recursion_of_the_seeded_draws():
    """horizon 0 prepares two physics steps: x0 = std w0 (stationary start), x1 =
    std (a w0 + sqrt(1 - a^2) w1) with a = exp(-dt / tau), w the seeded normal draws."""
    dt, tau, std = 0.01, 0.05, 0.5
    s = signals([{"kind": "ou", "channel": "wrench", "std": std, "tau": tau}],
                horizon=0.0, dt=dt, seed=7)
    w = np.random.default_rng(7).standard_normal((2, 3))
    a = math.exp(-dt / tau)
    want = std * np.array([w[0], a * w[0] + math.sqrt(1 - a * a) * w[1]])
    assert s.block(0, 2) == pytest.approx(want, rel=1e-14, abs=0)
    assert s.noisy is True


# ---------------------------------------------------------------- scheduled and state-dependent kinds

HOUR = 3600.0
DAY = {"kind": "daily", "channel": "w", "occupancy": 0.5, "occupied_from": 8.0,
       "occupied_to": 18.0, "solar": 0.25, "sunrise": 6.0, "sunset": 20.0}


def test_daily_edges_an_empty_occupancy_window_and_the_slope_at_sunrise_and_sunset():
    """occupied_from == occupied_to is an empty window (never occupied, not always); the
    solar slope is pi solar / (day length) cos(0) at sunrise and cos(pi) at sunset (both
    ends inside the lit half-sine), and zero an hour before and after."""
    s = signals([dict(DAY, occupied_from=9.0, occupied_to=9.0, solar=0.0)], ONE)
    t = np.arange(0.0, 24 * HOUR, 0.25 * HOUR)
    assert not np.any(s._eval(0, t))
    s = signals([dict(DAY, occupancy=0.0)], ONE)
    slope = math.pi * 0.25 / (14 * HOUR)
    t = np.array([5.0, 6.0, 20.0, 21.0]) * HOUR     # exact hours: h = t / 3600 exactly
    assert s.derivative_block(t)[:, 0].tolist() == [0.0, slope, -slope, 0.0]
    # an unoccupied hour with a zero occupancy is a plain zero plus the sun (not 0/0)
    v = s._eval(0, np.array([7.0 * HOUR]))[0, 0]
    assert v == 0.25 * math.sin(math.pi / 14)
    assert signals([dict(DAY, occupied_to=24.0, sunset=24.0, clock=24.0)], ONE)


def test_daily_and_runup_refusals_word_for_word():
    refused([dict(DAY, sunset=6.0)], "disturbances[0].sunset: must be after sunrise (6.0 h), "
            "got 6.0", channels=ONE)
    refused([dict(DAY, clock=24.5)], "disturbances[0].clock: expected an hour of the day in "
            "0..24, got 24.5", channels=ONE)
    runup = {"kind": "runup", "channel": "wrench", "mass": 0.01, "radius": 0.01,
             "omega1": 2 * math.pi * 512}       # 512 Hz exactly: dt = 2^-10's Nyquist
    refused([runup], "disturbances[0].omega1: 512 Hz of spin is at or above the physics "
            "step's Nyquist frequency 1 / (2 dt_physics) = 512 Hz; the force would alias")
    assert signals([dict(runup, omega1=2 * math.pi * 511)])


@pytest.mark.parametrize("term, field", [
    (dataclasses.replace(term_from_dict(DAY, "d"), occupancy=float("nan")), "occupancy"),
    (dataclasses.replace(term_from_dict(DAY, "d"), solar=float("inf")), "solar"),
    (term_from_dict({"kind": "runup", "channel": "wrench"}, "d").__class__(
        "wrench", phase=float("nan")), "phase"),
])
def test_a_scheduled_terms_own_validate_names_the_non_finite_field(term, field):
    with pytest.raises(ConfigError) as err:
        term.validate("d[3]")
    assert str(err.value).startswith(f"d[3].{field}: must be finite (no NaN or inf), got ")


@pytest.mark.parametrize("term, field", [
    (DAY, "solar"), (DAY, "occupancy"),
    ({"kind": "runup", "channel": "w", "mass": 0.01, "radius": 0.01}, "phase")])
def test_a_scheduled_value_of_the_wrong_length_names_its_field(term, field):
    refused([{**term, field: [1.0, 2.0]}],
            f"disturbances[0].{field}: expected 1 value for this channel, got 2", channels=ONE)


def test_runup_phase_shifts_each_component_by_its_own_angle():
    """F_i = m e (omega^2 sin(phi + phase_i) - alpha cos(phi + phase_i)) and its derivative
    3 alpha omega sin + omega^3 cos, written here from the closed forms of omega and phi,
    before, on and after the ramp (start 0.25 s, duration 0.5 s)."""
    me, w0, w1, start, D = 0.02 * 0.05, 3.0, 11.0, 0.25, 0.5
    phase = np.array([0.3, 0.0, -1.2])
    s = signals([{"kind": "runup", "channel": "wrench", "mass": 0.02, "radius": 0.05,
                  "omega0": w0, "omega1": w1, "start": start, "duration": D,
                  "phase": phase.tolist()}])
    t = np.array([0.1, 0.4, 0.6, 1.0])
    tau = np.clip(t - start, 0.0, D)
    om = w0 + (w1 - w0) * tau / D
    al = np.where((t >= start) & (t < start + D), (w1 - w0) / D, 0.0)
    phi = w0 * t + (w1 - w0) * tau ** 2 / (2 * D) + (w1 - w0) * np.maximum(t - start - D, 0.0)
    arg = phi[:, None] + phase
    want = me * ((om ** 2)[:, None] * np.sin(arg) - al[:, None] * np.cos(arg))
    dwant = me * ((3 * al * om)[:, None] * np.sin(arg) + (om ** 3)[:, None] * np.cos(arg))
    np.testing.assert_allclose(s._eval(0, t), want, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(s.derivative_block(t), dwant, rtol=1e-13, atol=1e-16)


def test_current_bounds_and_the_plant_check_word_for_word():
    """speed 0 and a width below 1 m are allowed; a plant with a flow channel but no
    flow_wrench is refused by name, and so is a current on another channel than the
    plant's flow channel."""
    current = {"kind": "current", "channel": "wrench", "speed": 0.0, "width": 0.5}
    s = signals([current])

    class Bare:
        flow_channel = "wrench"

    with pytest.raises(ConfigError) as err:
        s.check_plant(Bare())
    assert str(err.value) == ("disturbances[0].kind: a water current needs a plant that "
                              "moves in water (one with flow_wrench, e.g. ucat); the Bare "
                              "has none")

    class Swimmer(Bare):
        def flow_wrench(self, vc):
            return np.zeros(3)

    s.check_plant(Swimmer())
    two = THREE + (Channel("extra", Signals(("a", "b", "c"), ("N",) * 3)),)
    with pytest.raises(ConfigError) as err:
        signals([dict(current, channel="extra")], two).check_plant(Swimmer())
    assert str(err.value) == ("disturbances[0].channel: a water current enters through "
                              "'wrench', got 'extra'")
