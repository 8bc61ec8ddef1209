"""Chirp, pulse train and impulse against closed forms: the chirp's instantaneous
frequency sweeps linearly and its derivative is the analytic one; pulses are on exactly
where they should be; an impulse delivers its area; bad parameters get one line."""
import numpy as np
import pytest

import mjdob
from mjdob.disturbances import DisturbanceSignals, term_from_dict
from mjdob.plants.base import Channel, Signals

CH = (Channel("force", Signals(("Fx",), ("N",))),)
DT = 1e-4


def signals(*terms, horizon=3.0):
    built = [term_from_dict(t, f"disturbances[{i}]") for i, t in enumerate(terms)]
    return DisturbanceSignals(built, CH, horizon, DT, np.random.default_rng(0))


def test_chirp_frequency_sweeps_linearly_and_its_derivative_is_analytic():
    s = signals({"kind": "chirp", "channel": "force", "amplitude": 2.0, "f0": 1.0, "f1": 5.0,
                 "duration": 2.0, "start": 0.5})
    n = int(3.0 / DT)
    t = np.arange(n) * DT
    v = s.block(0, n)[:, 0]
    assert np.all(v[t < 0.5] == 0.0) and np.max(np.abs(v)) <= 2.0
    # zero crossings: the local frequency (half periods) follows f0 + (f1 - f0) tau / D
    up = np.flatnonzero(np.diff(np.signbit(v[t >= 0.5]).astype(int)) != 0)
    tc = t[t >= 0.5][up] - 0.5
    f_local = 0.5 / np.diff(tc)
    tau_mid = 0.5 * (tc[1:] + tc[:-1])
    want = np.where(tau_mid <= 2.0, 1.0 + 4.0 * tau_mid / 2.0, 5.0)
    inside = np.abs(tau_mid - 2.0) > 0.2  # away from the kink, where half periods straddle it
    assert np.allclose(f_local[inside], want[inside], rtol=0.02)
    # the analytic derivative against a central difference of the values
    d = s.derivative_block(t)[:, 0]
    fd = (v[2:] - v[:-2]) / (2 * DT)
    assert np.allclose(d[1:-1][t[1:-1] > 0.51], fd[t[1:-1] > 0.51], atol=2e-3 * np.max(np.abs(d)))


def test_a_pulse_train_is_on_exactly_its_count_of_windows():
    s = signals({"kind": "pulse", "channel": "force", "start": 0.2, "width": 0.1,
                 "value": 3.0, "period": 0.5, "count": 3})
    n = int(3.0 / DT)
    t = np.arange(n) * DT
    v = s.block(0, n)[:, 0]
    want = np.zeros(n)
    for k in range(3):
        a = 0.2 + 0.5 * k
        want[(t >= a - 1e-12) & (t < a + 0.1 - 1e-12)] = 3.0
    assert np.count_nonzero(v != want) <= 6  # only rounding at the 6 edges may differ
    assert np.isclose(np.sum(v) * DT, 3 * 0.1 * 3.0, rtol=1e-3)


def test_an_impulse_delivers_its_area():
    s = signals({"kind": "impulse", "channel": "force", "time": 1.0, "area": 0.02,
                 "width": 0.005})
    v = s.block(0, int(3.0 / DT))[:, 0]
    assert np.isclose(np.sum(v) * DT, 0.02, rtol=1e-9)
    assert np.max(v) == pytest.approx(0.02 / 0.005)


def test_an_impulse_in_the_loop_moves_the_rotor_by_its_momentum():
    """amb-paper-nodob with only an impulse: right after it the rotor's speed change is
    close to area / m (the controller has had no time to act)."""
    sc = mjdob.get_scenario("amb-paper-nodob")
    d = sc.to_dict()
    d["horizon"] = 0.0105
    d["disturbances"] = [{"kind": "impulse", "channel": "force", "time": 0.01,
                          "area": 1e-4, "width": 1e-4}]
    res = mjdob.run(mjdob.from_spec(d))
    base = mjdob.run(mjdob.from_spec({**d, "disturbances": []}))
    k = int(round(0.0101 / sc.dt_control))
    dv = res.x[k, 1] - base.x[k, 1]
    assert dv == pytest.approx(1e-4 / sc.params.m, rel=0.05)


@pytest.mark.parametrize("term, message", [
    ({"kind": "pulse", "channel": "force", "width": 0.0}, "width: must be > 0"),
    ({"kind": "pulse", "channel": "force", "width": 0.2, "period": 0.1}, "period: must be >"),
    ({"kind": "chirp", "channel": "force", "duration": -1.0}, "duration: must be > 0"),
    ({"kind": "impulse", "channel": "force", "width": 1e-6}, "shorter than the physics step"),
])
def test_bad_parameters_get_one_line(term, message):
    with pytest.raises(mjdob.ConfigError, match=message):
        signals(term)


def test_chirp_values_equal_the_closed_form_before_during_and_after_the_sweep():
    """Independent of the code's phase function: sin of the integral of the linear
    frequency law, from the start time on, with the phase offset."""
    A, f0, f1, D, t0, ph = 1.5, 0.5, 3.0, 1.2, 0.3, 0.4
    s = signals({"kind": "chirp", "channel": "force", "amplitude": A, "f0": f0, "f1": f1,
                 "duration": D, "start": t0, "phase": ph})
    t = np.array([0.0, 0.29, 0.3, 0.9, 1.5, 1.51, 2.2, 2.999])
    got = s._eval(0, t)[:, 0]
    tau = t - t0
    during = 2 * np.pi * (f0 * tau + (f1 - f0) * tau**2 / (2 * D))
    after = 2 * np.pi * ((f0 + f1) / 2 * D + f1 * (tau - D))
    want = np.where(tau < 0, 0.0, A * np.sin(np.where(tau <= D, during, after) + ph))
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    rate = 2 * np.pi * np.where(tau <= D, f0 + (f1 - f0) * tau / D, f1)
    dwant = np.where(tau < 0, 0.0, A * rate * np.cos(np.where(tau <= D, during, after) + ph))
    assert np.allclose(s.derivative_block(t)[:, 0], dwant, rtol=0, atol=1e-12)


def test_a_single_pulse_and_an_endless_train():
    one = signals({"kind": "pulse", "channel": "force", "start": 0.5, "width": 0.2,
                   "value": 2.0})
    t = np.array([0.49, 0.5, 0.69, 0.71, 1.0, 5.5])  # (0.7 - 0.5 rounds below 0.2)
    assert one._eval(0, t)[:, 0].tolist() == [0.0, 2.0, 2.0, 0.0, 0.0, 0.0]
    train = signals({"kind": "pulse", "channel": "force", "start": 0.0, "width": 0.1,
                     "value": -1.0, "period": 1.0})
    t = np.array([0.05, 0.15, 1.05, 2.95, 2.05, 2.5])
    assert train._eval(0, t)[:, 0].tolist() == [-1.0, 0.0, -1.0, 0.0, -1.0, 0.0]


@pytest.mark.parametrize("term, message", [
    ({"kind": "chirp", "channel": "force", "f0": -1.0}, "f0: must be >= 0 Hz"),
    ({"kind": "chirp", "channel": "force", "f1": -0.5}, "f1: must be >= 0 Hz"),
    ({"kind": "chirp", "channel": "force", "amplitude": float("nan")}, "amplitude"),
    ({"kind": "pulse", "channel": "force", "width": 0.1, "count": 0}, "count: must be >= 1"),
    ({"kind": "impulse", "channel": "force", "width": 0.0}, "width: must be > 0"),
])
def test_more_bad_parameters_get_one_line(term, message):
    with pytest.raises(mjdob.ConfigError, match=message) as err:
        signals(term)
    assert "\n" not in str(err.value)
