"""mjdob.Env: a run's recorded inputs fed back step by step reproduce the run.

The Env steps mjdob.sim.Loop, the tick of ``run(engine="numpy")``, so the replay is
compared bit for bit with the numpy run; the compiled kernel's run is compared with the
derived tolerance of tests/equivalence.py (the kernel rounds differently)."""
import warnings

import numpy as np
import pytest

import mjdob
from mjdob.errors import ConfigError
from equivalence import differences

#: arrays that only the scenario's own controller writes (the event controller's test):
#: inputs fed from outside have no plan
CONTROLLER_RECORDS = ("plan", "deviation", "event")

SHORT = {"hvac-paper": ["horizon=30", "record_period=0.1", "noise=[0.01]"],
         "amb-paper": ["horizon=0.03"],
         "ucat-paper": ["horizon=2"],
         "amb-paper-nodob": ["horizon=0.03", "noise=[1e-6]"]}


def scenario(name):
    return mjdob.apply_overrides(mjdob.get_scenario(name), SHORT[name])


def replay(sc, u):
    env = mjdob.Env(sc)
    obs, info = env.reset()
    seen = [obs]
    for row in u[:-1]:
        obs, _, terminated, truncated, info = env.step(row)
        assert not terminated
        seen.append(obs)
    assert truncated
    return env.result(final_u=u[-1]), np.array(seen), env


@pytest.mark.parametrize("name", sorted(SHORT))
def test_replay_reproduces_the_numpy_run(name):
    sc = scenario(name)
    ref = mjdob.run(sc, engine="numpy")
    got, seen, env = replay(sc, ref.u)
    assert got.status == ref.status == "ok"
    for key, want in ref.arrays.items():
        if key not in CONTROLLER_RECORDS:
            assert np.array_equal(got.arrays[key], want, equal_nan=True), key
    assert not {"plan", "deviation"} & set(got.arrays) and not got.event.any()
    # the observations are the measurements (noise and all), not the state
    np.testing.assert_array_equal(seen, ref.y)
    env.close()


def test_replay_is_the_kernel_run_within_the_derived_tolerance():
    sc = scenario("hvac-paper")
    ref = mjdob.run(sc)                 # the compiled kernel where numba is there
    got, _, _ = replay(sc, ref.u)
    got.engine = ref.engine
    assert differences(got, ref) == []


def test_other_inputs_give_another_run():
    """The replay above can fail: the inputs are what moves the plant."""
    sc = scenario("amb-paper")
    ref = mjdob.run(sc, engine="numpy")
    got, _, _ = replay(sc, ref.u * 1.01)
    assert not np.allclose(got.x, ref.x, rtol=1e-9, atol=0)


def test_info_and_reward_are_the_recorded_truth():
    sc = scenario("amb-paper")
    ref = mjdob.run(sc, engine="numpy")
    env = mjdob.Env(sc)
    _, info = env.reset()
    for k in range(5):
        np.testing.assert_array_equal(info["truth"]["x"], ref.x[k])
        np.testing.assert_array_equal(info["truth"]["w"], ref.w[k])
        np.testing.assert_array_equal(info["estimate"]["w_hat"], ref.w_hat[k])
        np.testing.assert_array_equal(info["reference"]["y_ref"], ref.y_ref[k])
        assert info["t"] == ref.t[k]
        _, reward, _, _, info = env.step(ref.u[k])
        assert reward == -np.sum((ref.z[k] - ref.y_ref[k]) ** 2)
    assert env.signals["w_hat"] == ref.signals["w_hat"]
    for part, key in (("truth", "x"), ("truth", "w"), ("estimate", "w_hat"),
                      ("reference", "y_ref")):
        got = info[part][key]
        assert (got.labels, got.units) == (ref.signals[key].labels, ref.signals[key].units)
    lab = ref.signals["x"].labels[0]
    assert info["truth"]["x"][lab] == ref.x[5, 0]


def test_a_diverging_input_terminates_with_the_record_kept():
    env = mjdob.Env(scenario("amb-paper"))
    env.reset()
    terminated, k = False, 0
    while not terminated:
        _, _, terminated, truncated, info = env.step(np.full(len(env.u_low), 1e3))
        assert not truncated
        k += 1
    assert "diverged" in info["failure"] or "not finite" in info["failure"]
    res = env.result()
    # the failing tick's check comes before its row is written, as in run
    assert res.status == "failed" and len(res.t) == k - 1
    assert res.failure == info["failure"]
    with pytest.raises(ConfigError, match="reset"):
        env.step(np.zeros(len(env.u_low)))


def test_seed_and_bad_calls():
    sc = scenario("hvac-paper")
    env = mjdob.Env(sc)
    with pytest.raises(ConfigError, match="reset"):
        env.step([0.0])
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    c, _ = env.reset(seed=1)
    assert not np.array_equal(a, b) and np.array_equal(a, c)
    with pytest.raises(ConfigError, match="u has 2 values"):
        env.step([0.0, 1.0])
    with pytest.raises(ConfigError, match="scenario"):
        mjdob.Env("hvac-paper")


def test_gymnasium_env_checker_passes():
    gym = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env
    for name in ("hvac-paper", "amb-paper"):
        env = gym.make("mjdob.gym_env:mjdob/Scenario-v0", scenario=name,
                       overrides=SHORT[name])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        # only the advice about unbounded Box spaces (the plants' signals are unbounded)
        others = [str(w.message) for w in caught if "infinity" not in str(w.message)
                  and "symmetric and normalized" not in str(w.message)]
        assert others == []
        u = env.unwrapped
        assert u.action_space.shape == (len(u.env.signals["u"]),)
        assert u.observation_space.shape == (len(u.env.signals["y"]),)
        env.close()
