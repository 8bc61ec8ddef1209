"""Generalized BDO (4), k = 2, on the AMB (eq. (27)) against analytic answers.

Error system (6) with constant gains: ``e0' = -c1 e0 + e1``, ``e1' = -c2 e0 + w''`` for
``e_i = w^(i) - hat(w^(i))`` and ``s^2 + c1 s + c2 = (s + w0)(s + w1)``. For
``w = W sin(wt)`` the steady state has ``|e0| = W w^2 / |w0 w1 - w^2 + (w0 + w1) j w|`` and
``|e1| = |jw + c1| |e0|``; for a polynomial w of degree < k the error goes to zero.
"""
import numpy as np
import pytest

import mjdob
from mjdob.observers.bdo import BDO
from mjdob.plants.amb import AMBModel, AMBParams

W, F = 0.2, 2.0                # the paper's disturbance: 0.2 sin(2 pi 2 t) N
OMEGA = 2 * np.pi * F
POLES = (40.0, 160.0)          # error poles -40, -160 1/s


def analytic_amplitudes(W, om, w0, w1):
    den = abs(w0 * w1 - om**2 + (w0 + w1) * 1j * om)
    e0 = W * om**2 / den
    return e0, abs(1j * om + (w0 + w1)) * e0


def fitted_amplitude(t, e, om):
    """Amplitude of the sinusoid at ``om`` in ``e`` (least squares with an offset)."""
    M = np.column_stack([np.sin(om * t), np.cos(om * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(M, e, rcond=None)
    return float(np.hypot(c[0], c[1]))


def run(*overrides):
    sc = mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), list(overrides))
    res = mjdob.run(sc)
    assert res.ok, res.failure
    return res


def steady_errors(res, t_from=0.5):
    """e0, e1 over whole periods after the transients (error poles <= -40 1/s: e^-20)."""
    sel = res.t >= t_from - 1e-12
    t = res.t[sel]
    e0 = res.w[sel, 0] - res.w_hat[sel, 0]
    e1 = res.d_dot[sel, 0] - res.w_hat[sel, 1]
    return fitted_amplitude(t, e0, OMEGA), fitted_amplitude(t, e1, OMEGA)


def test_gains_from_poles_are_those_of_eq_27():
    bdo = BDO(AMBModel(AMBParams()), [-40.0, -160.0], 2)
    np.testing.assert_allclose(bdo.L[0], [[0, 500, 0, 0]], atol=1e-9)
    np.testing.assert_allclose(bdo.L[1], [[0, 16000, 0, 0]], atol=1e-6)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(bdo.error_matrix).real),
                               [-160, -40], rtol=1e-12)


@pytest.mark.parametrize("w0, w1", [POLES, (60.0, 90.0)])
def test_analytic_amplitudes_against_the_error_system_integrated(w0, w1):
    """The helper against two independent answers: the transfer function of error system
    (6), E0(s) / W(s) = s^2 / (s^2 + c1 s + c2), E1 = (s + c1) E0, evaluated by
    scipy.signal.freqs; and a Radau integration (rtol 1e-11) of e0' = -c1 e0 + e1,
    e1' = -c2 e0 + w'' for w = W sin(om t), amplitudes fitted over the last 0.5 s."""
    from scipy.integrate import solve_ivp
    from scipy.signal import freqs
    c1, c2 = w0 + w1, w0 * w1
    a0, a1 = analytic_amplitudes(W, OMEGA, w0, w1)
    _, h0 = freqs([1.0, 0.0, 0.0], [1.0, c1, c2], worN=[OMEGA])
    _, h1 = freqs([1.0, c1, 0.0, 0.0], [1.0, c1, c2], worN=[OMEGA])
    assert a0 == pytest.approx(W * abs(h0[0]), rel=1e-12)
    assert a1 == pytest.approx(W * abs(h1[0]), rel=1e-12)

    def f(t, e):
        return [-c1 * e[0] + e[1], -c2 * e[0] - W * OMEGA**2 * np.sin(OMEGA * t)]
    t = np.linspace(0.5, 1.0, 2001)
    # start from e = (0, W om) (w_hat = 0, w' = W om at t = 0); transients die as e^-20
    sol = solve_ivp(f, (0, 1.0), [0.0, W * OMEGA], method="Radau", rtol=1e-11, atol=1e-13,
                    t_eval=t)
    assert fitted_amplitude(t, sol.y[0], OMEGA) == pytest.approx(a0, rel=1e-6)
    assert fitted_amplitude(t, sol.y[1], OMEGA) == pytest.approx(a1, rel=1e-6)
    # the paper's design in numbers
    if (w0, w1) == POLES:
        assert a0 == pytest.approx(4.693e-3, rel=1e-3) and a1 == pytest.approx(0.9406, rel=1e-3)


@pytest.fixture(scope="module")
def on_nominal():
    """The nominal model eq. (24) as the plant (RK4 at 1e-5 s), 1 s."""
    return run("horizon=1.0", 'params.engine="ode"')


@pytest.fixture(scope="module")
def on_mujoco():
    return run("horizon=1.0")


def test_sine_error_amplitude_on_the_nominal_model(on_nominal):
    e0, e1 = steady_errors(on_nominal)
    a0, a1 = analytic_amplitudes(W, OMEGA, *POLES)
    assert e0 == pytest.approx(a0, rel=0.02)
    assert e1 == pytest.approx(a1, rel=0.02)


def test_sine_error_amplitude_on_the_mujoco_plant(on_mujoco):
    e0, e1 = steady_errors(on_mujoco)
    a0, a1 = analytic_amplitudes(W, OMEGA, *POLES)
    assert e0 == pytest.approx(a0, rel=0.05)
    assert e1 == pytest.approx(a1, rel=0.05)


def test_other_poles_follow_the_formula_too():
    """Not tuned to one design: poles -60, -90 on the nominal model."""
    res = run("horizon=1.0", 'params.engine="ode"', "observer.poles=[-60.0, -90.0]")
    e0, _ = steady_errors(res)
    assert e0 == pytest.approx(analytic_amplitudes(W, OMEGA, 60.0, 90.0)[0], rel=0.02)


@pytest.mark.parametrize("engine", ["ode", "mujoco"])
def test_constant_disturbance_error_goes_to_zero(engine):
    res = run("horizon=0.8", f'params.engine="{engine}"',
              'disturbances=[{kind="constant", channel="force", value=0.3}]')
    late = res.t > 0.6
    assert np.max(np.abs(res.w_hat[late, 0] - 0.3)) < 1e-9
    assert np.max(np.abs(res.w_hat[late, 1])) < 1e-7


@pytest.mark.parametrize("engine", ["ode", "mujoco"])
def test_ramp_error_goes_to_zero(engine):
    """Degree 1 < k = 2. The sampled observer (update over each controller period T with the
    input held) estimates the force over the coming period: for a ramp ``w_hat_k`` tends to
    ``w(t_k + T/2)``, up to the physics step's own hold of w (``a dt_physics / 2`` for the
    RK4 plant, which holds w over each step); w' to the slope."""
    a = 0.5
    res = run("horizon=0.8", f'params.engine="{engine}"',
              f'disturbances=[{{kind="ramp", channel="force", slope={a}}}]')
    late = res.t > 0.6
    T, h = res.spec["dt_control"], res.spec["dt_physics"]
    assert np.max(np.abs(res.w_hat[late, 0] - a * (res.t[late] + T / 2))) < a * h
    assert np.max(np.abs(res.w_hat[late, 1] - a)) < 1e-7


def test_ramp_is_not_followed_by_order_1():
    """A ramp with k = 1 (observer (2)): error a / c1 = 0.1 / 40 N, not zero — the
    zero-error tests above can fail. (Controller (25) needs w' too, so it runs without the
    estimate here; the slope is small enough to keep the rotor off the touchdown bearing.)"""
    res = run("horizon=0.8", 'params.engine="ode"', "observer.order=1", "observer.poles=[-40.0]",
              'controller.use_estimate="none"',
              'disturbances=[{kind="ramp", channel="force", slope=0.1}]')
    assert res.column("extra", "touchdowns")[-1] == 0
    late = res.t > 0.6
    np.testing.assert_allclose(0.1 * res.t[late] - res.w_hat[late, 0], 0.1 / 40, rtol=0.01)
