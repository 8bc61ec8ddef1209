"""Controllers as values: a user's function, python-control systems, the nominal model as
an nlsys. Each is compared with something built independently of it."""
import sys
from pathlib import Path

import numpy as np
import pytest

import mjdob
from mjdob.errors import ConfigError
from equivalence import differences

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from function_controller import paper_controller  # noqa: E402

ct = pytest.importorskip("control")


def hvac(horizon=86400.0, *more):
    """The paper's HVAC day sampled at 60 s (1441 ticks): the input sweeps its whole range
    (at 0.1 s the first minutes are clipped at u = 0, where any controller agrees)."""
    return mjdob.apply_overrides(mjdob.get_scenario("hvac-discrete-60s"),
                                 [f"horizon={horizon}", *more])


@pytest.mark.parametrize("more", [["noise=[0.02]"], ["controller.use_estimate=none"]])
def test_the_papers_controller_as_a_function_is_the_built_in_one(more):
    """scripts/function_controller.py's 15 lines against FeedbackLinearization (18): the
    tolerance is the run's own spread under rounding-size parameter nudges, run with the
    function (tests/equivalence.py)."""
    sc = hvac(86400.0, *more)
    ref = mjdob.run(sc, engine="numpy")
    assert np.ptp(ref.u) > 1.0   # the input spans its range (not clipped flat)
    got = mjdob.run(sc, controller=paper_controller(sc))
    assert got.engine == "numpy"       # no kernel runs a Python function
    assert differences(got, ref, sc,
                       runner=lambda s: mjdob.run(s, controller=paper_controller(s))) == []


def test_a_wrong_function_is_caught():
    """The comparison above can fail: the input 1 ppm off."""
    sc = hvac()
    good = paper_controller(sc)

    def bad(t, y, est, ref):
        return np.asarray(good(t, y, est, ref)) * (1 + 1e-6)
    ref = mjdob.run(sc, engine="numpy")
    assert differences(mjdob.run(sc, controller=bad), ref) != []


def leaky_pi(kp, ki, a):
    """xc' = a xc + (r - y), u = u0 + ki xc + kp (r - y): inputs (y, y_ref)."""
    return ct.ss([[a]], [[-1.0, 1.0]], [[ki]], [[-kp, kp]])


def closed_form_pi(kp, ki, a, T, u0=0.0):
    """The same controller discretized by hand: xc+ = e^{aT} xc + (e^{aT} - 1)/a e."""
    ead = np.exp(a * T)

    def f(t, y, est, ref):
        e = ref(t)[0] - y[0]
        u = ki * f.xc + kp * e + u0
        f.xc = ead * f.xc + (ead - 1.0) / a * e
        return [u]
    f.xc = 0.0
    return f


@pytest.mark.parametrize("form", ["continuous", "discrete", "discrete-true", "nlsys"])
def test_python_control_systems_are_discretized_at_the_control_period(form):
    sc = hvac(7200.0)
    kp, ki, a, T = -0.02, -1e-4, -1e-3, sc.dt_control
    sys_c = leaky_pi(kp, ki, a)
    if form == "discrete":
        ctrl = sys_c.sample(T, method="zoh")
    elif form == "discrete-true":
        d = sys_c.sample(T, method="zoh")
        ctrl = ct.ss(d.A, d.B, d.C, d.D, True)
    elif form == "nlsys":
        ctrl = ct.nlsys(lambda t, x, v, p: a * x + (v[1] - v[0]),
                        lambda t, x, v, p: ki * x + kp * (v[1] - v[0]),
                        inputs=2, outputs=1, states=1)
    else:
        ctrl = sys_c
    got = mjdob.run(sc, controller=ctrl)
    want = mjdob.run(sc, controller=closed_form_pi(kp, ki, a, T))
    assert got.ok and want.ok
    assert np.ptp(want.u) > 0.01 and want.saturated.mean() < 0.1   # it acts, unclipped
    if form == "nlsys":
        # RK4, 10 steps of 6 s: local error ~ (|a| h)^5 / 120 = 7e-14 relative per step
        # and ~1e-11 over the run; far inside 1e-9, far below a wrong discretization's
        # (Euler's ~ (a T)^2 / 2 = 2e-3 per period)
        np.testing.assert_allclose(got.u, want.u, rtol=1e-9, atol=1e-12)
    else:   # zoh is exact: only rounding, the tolerance tests/equivalence.py derives
        assert differences(got, want, sc, runner=lambda s: mjdob.run(
            s, controller=closed_form_pi(kp, ki, a, s.dt_control))) == []


def test_system_inputs_outputs_and_dt_are_checked():
    sc = hvac(600.0)
    with pytest.raises(ConfigError, match=r"4 inputs; allowed: 1 \(y\), 2 \(y, y_ref\) or 3"):
        mjdob.run(sc, controller=ct.ss([[-1.0]], [[1.0] * 4], [[1.0]], [[0.0] * 4]))
    with pytest.raises(ConfigError, match="2 outputs"):
        mjdob.run(sc, controller=ct.ss([[-1.0]], [[1.0]], [[1.0], [1.0]], [[0.0], [0.0]]))
    with pytest.raises(ConfigError, match="dt = 0.5 s; the control period is 60"):
        mjdob.run(sc, controller=ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.5))
    with pytest.raises(ConfigError, match="expected a function"):
        mjdob.run(sc, controller=3.0)
    with pytest.raises(ConfigError, match="returned 2 value"):
        mjdob.run(sc, controller=lambda t, y, e, r: [0.0, 0.0])


@pytest.mark.parametrize("name", ["hvac-paper", "amb-paper", "ucat-paper"])
def test_function_controllers_take_the_generic_loop_with_a_reason(name):
    from mjdob.kernels.select import module_for
    from mjdob.sim import build_with
    sc = mjdob.get_scenario(name)
    module = module_for(sc.plant)
    if module is None:
        pytest.skip("no kernel here (numba missing)")
    parts = build_with(sc, controller=lambda t, y, e, r: np.zeros(1))
    try:
        reason = module.unsupported(parts, sc)
    finally:
        parts.plant.close()
    assert reason and "FunctionController" in reason


@pytest.mark.parametrize("name", ["hvac-paper", "amb-paper", "ucat-paper"])
def test_nominal_nlsys_is_the_nominal_model(name):
    """The nlsys' right-hand side is the nominal model's at random points, and it is
    built from the nominal parameters, not the true ones (the scenario's mismatch)."""
    sc = mjdob.get_scenario(name)
    sys_ = mjdob.nominal_nlsys(sc)
    model = sc.kind.nominal(sc.params)
    rng = np.random.default_rng(0)
    m, n = len(model.inputs), len(model.state)
    assert (sys_.ninputs, sys_.nstates, sys_.noutputs) == (m + len(model.disturbance), n, n)
    assert sys_.input_labels == list(model.inputs.labels) + list(model.disturbance.labels)
    for _ in range(5):
        x = np.asarray(sc.params.x0 if hasattr(sc.params, "x0") else np.zeros(n), float)
        x = x + 0.01 * rng.standard_normal(n) * np.maximum(1.0, np.abs(x))
        v = 0.1 * rng.standard_normal(sys_.ninputs)
        np.testing.assert_array_equal(sys_.dynamics(0.0, x, v),
                                      model.dynamics(x, v[:m], v[m:]))
    if sc.mismatch:
        true_model = sc.kind.nominal(sc.true_params())
        assert not np.array_equal(sys_.dynamics(0.0, x, v),
                                  true_model.dynamics(x, v[:m], v[m:]))


@pytest.mark.parametrize("name", ["hvac-paper", "amb-paper", "ucat-paper"])
def test_a_function_controller_sees_no_plant_side_object(name):
    """The truth/belief boundary (tests/test_boundary.py) for controllers given as values:
    nothing the function is called with, nor the wrapper around it, reaches the plant."""
    from test_boundary import FORBIDDEN, reachable
    sc = mjdob.get_scenario(name) if name != "hvac-paper" else hvac(600.0)
    sc = mjdob.apply_overrides(sc, [f"horizon={20 * sc.dt_control}"])
    seen = []
    m = len(mjdob.Env(sc).signals["u"])
    res = mjdob.run(sc, controller=lambda t, y, est, ref: (seen.append((t, y, est, ref)),
                                                           np.zeros(m))[1])
    assert res.ok and len(seen) == len(res.t)
    bad = {type(o).__name__ for args in seen[:3] for o in reachable(args)
           if isinstance(o, FORBIDDEN)}
    assert not bad
    from mjdob.sim import build_with
    parts = build_with(sc, controller=leaky_pi(-0.02, -1e-4, -1e-3) if name == "hvac-paper"
                       else (lambda t, y, e, r: np.zeros(m)))
    try:
        assert not [o for o in reachable(parts.controller) if isinstance(o, FORBIDDEN)]
    finally:
        parts.plant.close()
