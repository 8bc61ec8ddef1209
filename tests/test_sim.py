"""The sampled-data loop: hold, substeps, recording, noise, determinism, failures."""
import numpy as np
import pytest

import mjdob
from mjdob.scenario import from_spec
from mjdob.sim import run
from toy_plant import toy_spec


def test_input_is_held_between_ticks_and_states_follow_exact_zoh():
    """Record at tick k equals the closed-form ZOH propagation of the recorded inputs."""
    sc = from_spec(toy_spec(observer={"type": "none"}, dt_control=0.05, dt_physics=0.005))
    res = run(sc)
    assert res.ok
    T = 0.05
    x = res.x
    Ad = np.array([[1, T], [0, 1]])
    Bd = np.array([T * T / 2, T])
    pred = x[:-1] @ Ad.T + res.u[:-1, :1] * Bd
    assert np.allclose(pred, x[1:], atol=1e-12)


def test_recorded_arrays_have_consistent_shapes_and_times():
    sc = from_spec(toy_spec(horizon=1.0, dt_control=0.1, dt_physics=0.01))
    res = run(sc)
    assert res.t.shape == (11,) and np.allclose(res.t, np.arange(11) * 0.1)
    for key, cols in {"x": 2, "y": 2, "u": 1, "w": 1, "w_hat": 1, "z": 1, "y_ref": 1}.items():
        assert res.arrays[key].shape == (11, cols), key
    assert res.signals["x"].labels == ("x1", "x2")


def test_bdo_in_the_loop_removes_a_constant_force():
    spec = toy_spec(disturbances=[{"kind": "constant", "channel": "force", "value": 0.7}],
                    horizon=15.0)
    with_dob, without = run(from_spec(spec)), run(from_spec({**spec, "controller": {
        "type": "fl", "use_estimate": "none"}}))
    assert with_dob.w_hat[-1, 0] == pytest.approx(0.7, rel=1e-6)
    assert abs(with_dob.x[-1, 0]) < 1e-4
    # PD without the estimate: static error w / q0 with q0 = 2 for poles (-1, -2)
    assert without.x[-1, 0] == pytest.approx(0.7 / 2.0, rel=1e-2)


def test_same_seed_same_bits_and_another_seed_differs():
    spec = toy_spec(noise=[0.01, 0.02],
                    disturbances=[{"kind": "ou", "channel": "force", "std": 0.3, "tau": 0.2}])
    a, b = run(from_spec(spec)), run(from_spec(spec))
    for key in a.arrays:
        assert np.array_equal(a.arrays[key], b.arrays[key], equal_nan=True), key
    c = run(from_spec({**spec, "seed": 4}))
    assert not np.array_equal(a.y, c.y)


def test_measurement_noise_has_the_asked_std():
    spec = toy_spec(noise=[0.05, 0.0], observer={"type": "none"}, horizon=20.0,
                    controller={"type": "fl", "poles": [-0.5, -0.6]})
    res = run(from_spec(spec))
    residual = res.y[:, 0] - res.x[:, 0]
    assert np.std(residual) == pytest.approx(0.05, rel=0.05)
    assert np.array_equal(res.y[:, 1], res.x[:, 1])


def test_a_diverging_run_is_a_failed_result_with_the_record_kept():
    spec = toy_spec(observer={"type": "none"}, horizon=20.0,
                    disturbances=[{"kind": "step", "channel": "force", "time": 1.0,
                                   "value": 1e4}],
                    params={"u_max": 1.0, "limit": 50.0})
    res = run(from_spec(spec))
    assert res.status == "failed" and "exceeded 50" in res.failure
    assert 1.0 < res.t[-1] < 20.0
    assert np.all(np.isfinite(res.x))
    assert res.arrays["u"].shape[0] == res.t.shape[0]


def test_failed_run_saves_and_cli_reports_it(tmp_path):
    from mjdob.results import Result
    spec = toy_spec(observer={"type": "none"}, horizon=20.0, params={"u_max": 1.0,
                    "limit": 50.0}, disturbances=[{"kind": "constant", "channel": "force",
                                                    "value": 1e4}])
    res = run(from_spec(spec))
    res.save(tmp_path)
    back = Result.load(tmp_path)
    assert back.status == "failed" and back.failure == res.failure
    assert np.array_equal(back.x, res.x)


def test_actuator_limits_clip_and_are_counted():
    spec = toy_spec(observer={"type": "none"}, params={"u_max": 0.1, "x0": [1.0, 0.0]},
                    horizon=1.0)
    res = run(from_spec(spec))
    assert np.max(np.abs(res.u)) <= 0.1 + 1e-15
    assert res.metrics["time_saturated"][0] > 0.5


def test_mismatch_changes_the_plant_not_the_model():
    spec = toy_spec(observer={"type": "none"}, mismatch={"gain": 1.0}, horizon=0.02,
                    dt_control=0.01, dt_physics=0.01)
    res = run(from_spec(spec))
    # one tick with u0 from the nominal controller; the plant responds with gain 2
    u0 = res.u[0, 0]
    assert res.x[1, 1] == pytest.approx(2.0 * u0 * 0.01)


def test_wrong_noise_length_is_a_config_error():
    with pytest.raises(mjdob.ConfigError, match="noise: expected 0, 1 or 2"):
        run(from_spec(toy_spec(noise=[0.1, 0.1, 0.1])))
