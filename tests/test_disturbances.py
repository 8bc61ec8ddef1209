"""Disturbance signals against their closed forms and statistics."""
import numpy as np
import pytest

from mjdob.disturbances import DisturbanceSignals, term_from_dict
from mjdob.errors import ConfigError
from mjdob.plants.base import Channel, Signals

WRENCH = (Channel("wrench", Signals(("Fx", "Fy", "Mz"), ("N", "N", "N m"))),)


def signals(terms, horizon=10.0, dt=0.01, seed=0):
    parsed = [term_from_dict(t, f"disturbances[{i}]") for i, t in enumerate(terms)]
    return DisturbanceSignals(parsed, WRENCH, horizon, dt, np.random.default_rng(seed))


def test_sum_of_deterministic_terms_and_derivatives():
    s = signals([
        {"kind": "constant", "channel": "wrench", "value": [1.0, -1.0, 0.03]},
        {"kind": "step", "channel": "wrench", "time": 2.0, "value": 0.5},
        {"kind": "ramp", "channel": "wrench", "start": 1.0, "slope": [0.1, 0, 0], "stop": 3.0},
        {"kind": "sine", "channel": "wrench", "amplitude": [0, 2.0, 0], "frequency": 0.5,
         "phase": 0.3},
    ])
    for t in (0.0, 1.5, 2.0, 2.5, 4.0):
        v = s.value(0, t)["wrench"]
        expect = np.array([1.0, -1.0, 0.03]) + (0.5 if t >= 2.0 else 0.0)
        expect[0] += 0.1 * (min(max(t, 1.0), 3.0) - 1.0)
        expect[1] += 2.0 * np.sin(np.pi * t + 0.3)
        assert np.allclose(v, expect)
        dv = s.derivative(t)["wrench"]
        assert dv[0] == pytest.approx(0.1 if 1.0 <= t < 3.0 else 0.0)
        assert dv[1] == pytest.approx(2.0 * np.pi * np.cos(np.pi * t + 0.3))
    assert not s.noisy


def test_ou_noise_has_the_asked_std_and_correlation_time():
    dt, tau, std = 0.01, 0.2, 0.5
    s = signals([{"kind": "ou", "channel": "wrench", "std": [std, std, 0.02], "tau": tau}],
                horizon=2000.0, dt=dt)
    x = np.array([s.value(n, n * dt)["wrench"] for n in range(0, 200000)])
    assert np.std(x[:, 0]) == pytest.approx(std, rel=0.05)
    assert np.std(x[:, 2]) == pytest.approx(0.02, rel=0.05)
    lag = int(tau / dt)
    rho = np.corrcoef(x[:-lag, 1], x[lag:, 1])[0, 1]
    assert rho == pytest.approx(np.exp(-1.0), abs=0.03)
    assert s.noisy


def test_white_noise_std_and_determinism():
    a = signals([{"kind": "white", "channel": "wrench", "std": 0.3}], horizon=100.0)
    b = signals([{"kind": "white", "channel": "wrench", "std": 0.3}], horizon=100.0)
    xa = np.array([a.value(n, 0.0)["wrench"] for n in range(10000)])
    xb = np.array([b.value(n, 0.0)["wrench"] for n in range(10000)])
    assert np.array_equal(xa, xb)
    assert np.std(xa) == pytest.approx(0.3, rel=0.03)
    c = signals([{"kind": "white", "channel": "wrench", "std": 0.3}], horizon=100.0, seed=1)
    assert not np.array_equal(xa[:10], [c.value(n, 0.0)["wrench"] for n in range(10)])


@pytest.mark.parametrize("term, message", [
    ({"kind": "sine", "channel": "wrench", "amplitude": [1, 2]}, "expected 1 or 3 values"),
    ({"kind": "ou", "channel": "wrench", "std": 1, "tau": 0}, "tau: must be > 0"),
    ({"kind": "white", "channel": "wrench", "std": -1}, "std: must be >= 0"),
    ({"kind": "constant", "channel": "wrench", "value": "big"}, "expected a number"),
    ({"kind": "constant", "channel": "wrench", "value": float("nan")}, "must be finite"),
    ({"kind": "ramp", "channel": "wrench", "start": 2, "stop": 1}, "stop: must be >= start"),
    ({"kind": "step", "channel": "wrench", "when": 1}, "unknown field\\(s\\) when"),
    ({"channel": "wrench"}, "kind: missing; allowed: chirp, constant"),
    ({"kind": "constant", "channel": "force"}, "channel: unknown value 'force'; allowed: wrench"),
])
def test_bad_terms_are_refused_with_the_field_named(term, message):
    with pytest.raises(ConfigError, match=message):
        signals([term])
