"""One step of each observer and every disturbance term against a closed form written out
here (not the code under test): the ESO step against a high-accuracy integration of eq.
(23) with ``u`` held and ``y`` at the midpoint, the BDO step against eq. (4)'s discrete form
written chain by chain, each disturbance term at its boundaries, the seeded noise streams
against the generator they come from, and the OU noise's stationary start."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjdob.disturbances import DisturbanceSignals, term_from_dict
from mjdob.observers.bdo import BDO
from mjdob.observers.eso import ESO
from mjdob.plants.amb import AMBModel, AMBParams
from mjdob.plants.base import Channel, Signals
from mjdob.plants.hvac import HOUR, HVACModel, HVACParams

WRENCH = (Channel("wrench", Signals(("Fx", "Fy", "Mz"), ("N", "N", "N m"))),)


# ---- ESO, eqs. (22)-(23) -----------------------------------------------------------------
def hvac_extended(p: HVACParams, order: int):
    """Eq. (22) of the paper written out again: x1' = -(1/(C1 R) + 1/(C1 Ro)) x1 + x2/(C1 R)
    + w + cp/C1 (Ts - y) u + To/(C1 Ro); x2' = (x1 - x2)/(C2 R); w^(order) = 0."""
    N = 2 + order
    A = np.zeros((N, N))
    A[0, :3] = [-1 / (p.C1 * p.R) - 1 / (p.C1 * p.Ro), 1 / (p.C1 * p.R), 1.0]
    A[1, :2] = [1 / (p.C2 * p.R), -1 / (p.C2 * p.R)]
    for i in range(2, N - 1):
        A[i, i + 1] = 1.0
    C = np.zeros((1, N))
    C[0, 0] = 1.0

    def g(y, u):
        out = np.zeros(N)
        out[0] = p.cp / p.C1 * (p.Ts - y) * u + p.To / (p.C1 * p.Ro)
        return out
    return A, C, g


@pytest.mark.parametrize("order, T", [(1, 600.0), (1, 0.1), (2, 0.1)])
def test_one_eso_step_is_the_exact_solution_with_y_at_the_midpoint(order, T):
    """x_hat' = (A - LC) x_hat + g(y_m, u) + L y_m over one period, u held and y_m the
    midpoint of the two samples; solved by Radau at rtol 1e-12. A y that jumps from 27 to
    20 degC makes y_m, y_new and y_old give steps that differ by far more than the
    tolerance (checked below), so holding y at the new or the old sample fails."""
    p = HVACParams()
    model = HVACModel(p)
    poles = [-60 / HOUR, -70 / HOUR, -80 / HOUR, -90 / HOUR][: 2 + order]
    eso = ESO(model.extended_system(order), poles, x0=np.r_[26.0, 25.5, 20 / HOUR,
                                                               np.zeros(order - 1)])
    A, C, g = hvac_extended(p, order)
    L = eso.L
    np.testing.assert_allclose(eso.ALC, A - L @ C, rtol=1e-12, atol=1e-15)
    y0, y1, u = 27.0, 20.0, 3000 / HOUR
    eso.reset(np.array([y0]), np.array([u]))
    eso.update(np.array([y1]), np.array([u]), T)

    def exact(y_held):
        def f(t, x):
            return (A - L @ C) @ x + g(y_held, u) + L[:, 0] * y_held
        sol = solve_ivp(f, (0, T), eso.x0, method="Radau", rtol=1e-12, atol=1e-14)
        return sol.y[:, -1]

    want = exact(0.5 * (y0 + y1))
    scale = np.abs(want) + np.r_[1.0, 1.0, np.full(order, 1 / HOUR)] * 1e-3
    assert np.all(np.abs(eso.x_hat - want) <= 1e-7 * scale)
    for wrong in (y0, y1):   # the mutations this test is for would land here
        assert np.max(np.abs(exact(wrong) - want) / scale) > 1e3 * 1e-7
    # the estimate is the extended state's w part
    assert eso.estimate().w[0] == eso.x_hat[2]
    np.testing.assert_array_equal(eso.estimate().x, eso.x_hat[:2])
    if order == 2:
        assert eso.estimate().derivatives[0][0] == eso.x_hat[3]


def test_two_eso_steps_use_the_previous_sample_not_the_first():
    """The second step's midpoint is (y1 + y2)/2: y_prev moves on after every update."""
    p = HVACParams()
    eso = ESO(HVACModel(p).extended_system(1), [-60 / HOUR, -70 / HOUR, -80 / HOUR])
    A, C, g = hvac_extended(p, 1)
    u, T = 1000 / HOUR, 300.0
    ys = (27.0, 24.0, 21.0)
    eso.reset(np.array([ys[0]]), np.array([u]))
    x = eso.x0.copy()
    import scipy.linalg
    for k in (1, 2):
        eso.update(np.array([ys[k]]), np.array([u]), T)
        ym = 0.5 * (ys[k - 1] + ys[k])
        M = np.zeros((4, 4))
        M[:3, :3] = A - eso.L @ C
        M[:3, 3] = g(ym, u) + eso.L[:, 0] * ym
        x = (scipy.linalg.expm(M * T) @ np.r_[x, 1.0])[:3]
        np.testing.assert_allclose(eso.x_hat, x, rtol=1e-7)   # cond(A - LC) ~ 1e7 here


# ---- BDO, eq. (4) ------------------------------------------------------------------------
def amb_drift(p: AMBParams, x, u):
    """The nominal drift of eq. (24) (w = 0), taken from the nominal model: it is checked
    against MuJoCo and scipy in test_amb_plant.py; only the observer step is under test."""
    return AMBModel(p).dynamics(x, u, np.zeros(1))


@pytest.mark.parametrize("order", [1, 2])
def test_one_bdo_step_chain_by_chain(order, rng):
    """hat(w_i) <- hat(w_i) + L_i (x_k - x_{k-1}) - T L_i (F + g2 hat(w_0)) + T hat(w_{i+1}),
    F the trapezoid of the drift at x_{k-1} and x_k with u held (module docstring of
    observers/bdo.py), gains from eq. (6) by hand: (s + 40)(s + 160) = s^2 + 200 s + 6400,
    L_i = m c_{i+1} e2 (w enters x2' as w / m)."""
    p = AMBParams()
    model = AMBModel(p)
    poles = [-40.0, -160.0][:order]
    c = [40.0] if order == 1 else [200.0, 6400.0]
    Ls = [np.array([0.0, p.m * ci, 0.0, 0.0]) for ci in c]
    g2 = np.array([0.0, 1 / p.m, 0.0, 0.0])
    w0 = rng.normal(scale=0.3, size=order)
    bdo = BDO(model, poles, order, x0=w0)
    for i in range(order):
        np.testing.assert_allclose(bdo.L[i, 0], Ls[i], rtol=1e-12)
    x_prev = np.array([1e-4, 2e-3, 0.4e-3, 0.5e-3])
    x = x_prev + np.array([3e-7, -4e-3, 1e-6, -2e-6])
    u = np.array([0.02, -0.03])
    T = 1e-4
    bdo.reset(x_prev, u)
    np.testing.assert_array_equal(bdo.estimate().w, w0[:1])
    bdo.update(x, u, T)
    F = 0.5 * (amb_drift(p, x_prev, u) + amb_drift(p, x, u))
    want = [w0[i] + Ls[i] @ (x - x_prev) - T * Ls[i] @ (F + g2 * w0[0])
            + (T * w0[i + 1] if i + 1 < order else 0.0) for i in range(order)]
    np.testing.assert_allclose(bdo.estimate().w[0], want[0], rtol=1e-10, atol=1e-12)
    if order == 2:
        np.testing.assert_allclose(bdo.estimate().derivatives[0][0], want[1], rtol=1e-10)
    # a second step starts from the new x_prev and estimates
    x2 = x + np.array([-1e-7, 1e-3, 0.0, 3e-6])
    bdo.update(x2, u, T)
    F2 = 0.5 * (amb_drift(p, x, u) + amb_drift(p, x2, u))
    want2 = want[0] + Ls[0] @ (x2 - x) - T * Ls[0] @ (F2 + g2 * want[0]) + (
        T * want[1] if order == 2 else 0.0)
    np.testing.assert_allclose(bdo.estimate().w[0], want2, rtol=1e-10, atol=1e-12)


def test_bdo_is_at_rest_when_the_increment_is_explained():
    """If the measured increment is what the nominal model gives with w = hat(w), the
    order-1 estimate does not move (the fixed point of the discrete eq. (2))."""
    p = AMBParams()
    model = AMBModel(p)
    bdo = BDO(model, [-40.0], 1, x0=[0.25])
    x_prev = np.array([1e-4, 0.0, 0.4e-3, 0.5e-3])
    u = np.array([0.0, 0.0])
    T = 1e-6
    f = model.dynamics(x_prev, u, np.array([0.25]))
    x = x_prev + T * f            # explained to first order; drift trapezoid to second
    bdo.reset(x_prev, u)
    bdo.update(x, u, T)
    assert bdo.estimate().w[0] == pytest.approx(0.25, abs=1e-6)


# ---- disturbance terms -------------------------------------------------------------------
def signals(terms, horizon=2.0, dt=0.01, seed=0):
    parsed = [term_from_dict(t, f"disturbances[{i}]") for i, t in enumerate(terms)]
    return DisturbanceSignals(parsed, WRENCH, horizon, dt, np.random.default_rng(seed))


def test_constant_and_step_terms_at_their_boundaries():
    c = signals([{"kind": "constant", "channel": "wrench", "value": [1.0, -2.0, 0.5]}])
    np.testing.assert_array_equal(c.value(3, 0.03)["wrench"], [1.0, -2.0, 0.5])
    np.testing.assert_array_equal(c.derivative(0.3)["wrench"], [0, 0, 0])
    s = signals([{"kind": "step", "channel": "wrench", "time": 0.5, "value": [1.0, 2.0, 3.0]}])
    np.testing.assert_array_equal(s.value(0, 0.5 - 1e-9)["wrench"], [0, 0, 0])
    np.testing.assert_array_equal(s.value(0, 0.5)["wrench"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(s.value(0, 1.7)["wrench"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(s.derivative(0.5)["wrench"], [0, 0, 0])
    # the block on the physics grid: step n starts at t = n dt
    np.testing.assert_array_equal(s.block(48, 4)[:, 1], [0.0, 0.0, 2.0, 2.0])


def test_ramp_term_at_its_boundaries():
    r = signals([{"kind": "ramp", "channel": "wrench", "start": 1.0, "slope": [0.5, -1.0, 2.0],
                  "stop": 3.0}], horizon=5.0)
    s = np.array([0.5, -1.0, 2.0])
    for t, val, der in [(0.5, 0.0, 0.0), (1.0, 0.0, 1.0), (2.0, 1.0, 1.0), (2.999, 1.999, 1.0),
                        (3.0, 2.0, 0.0), (4.5, 2.0, 0.0)]:
        np.testing.assert_allclose(r.value(0, t)["wrench"], s * val, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(r.derivative(t)["wrench"], s * der)
    open_ended = signals([{"kind": "ramp", "channel": "wrench", "start": 1.0, "slope": 0.5}],
                         horizon=50.0)
    np.testing.assert_allclose(open_ended.value(0, 41.0)["wrench"], [20.0] * 3)
    np.testing.assert_array_equal(open_ended.derivative(41.0)["wrench"], [0.5] * 3)


def test_sine_term_value_and_derivative():
    amp, f, ph = np.array([1.0, 0.0, 2.0]), 0.7, np.array([0.0, 0.4, -1.1])
    s = signals([{"kind": "sine", "channel": "wrench", "amplitude": amp.tolist(),
                  "frequency": f, "phase": ph.tolist()}])
    for t in (0.0, 0.13, 1.9):
        np.testing.assert_allclose(s.value(0, t)["wrench"],
                                   amp * np.sin(2 * np.pi * f * t + ph), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(s.derivative(t)["wrench"],
                                   amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph),
                                   rtol=1e-13, atol=1e-15)


def test_white_noise_is_the_seeded_stream_held_per_physics_step():
    dt, horizon, std = 0.01, 1.0, np.array([0.3, 0.1, 0.02])
    s = signals([{"kind": "white", "channel": "wrench", "std": std.tolist()}], horizon, dt, 7)
    draws = np.random.default_rng(7).standard_normal((int(round(horizon / dt)) + 2, 3))
    for n in (0, 1, 50, 100):
        np.testing.assert_array_equal(s.value(n, n * dt)["wrench"], draws[n] * std)
        # held over the step: the time inside the step does not matter
        np.testing.assert_array_equal(s.value(n, n * dt + 0.7 * dt)["wrench"], draws[n] * std)
    np.testing.assert_array_equal(s.block(10, 5), draws[10:15] * std)
    assert s.noisy
    np.testing.assert_array_equal(s.derivative(0.3)["wrench"], [0, 0, 0])


def test_ou_noise_is_the_exact_discretization_of_the_seeded_stream():
    """x_{k+1} = a x_k + sqrt(1 - a^2) std xi_{k+1}, a = exp(-dt / tau), x_0 = std xi_0."""
    dt, tau, horizon, std = 0.01, 0.2, 1.0, np.array([0.5, 0.5, 0.02])
    s = signals([{"kind": "ou", "channel": "wrench", "std": std.tolist(), "tau": tau}],
                horizon, dt, 3)
    xi = np.random.default_rng(3).standard_normal((int(round(horizon / dt)) + 2, 3))
    a = np.exp(-dt / tau)
    x = np.empty_like(xi)
    x[0] = xi[0]
    for k in range(1, len(xi)):
        x[k] = a * x[k - 1] + np.sqrt(1 - a * a) * xi[k]
    np.testing.assert_allclose(s.block(0, len(xi)), x * std, rtol=1e-12, atol=1e-15)


def test_ou_noise_starts_stationary():
    """Over 3000 seeds the first and second samples have the stationary variance std^2
    (standard error sqrt(2/3000) = 2.6 %, tolerance 10 %); a start at 0 would give 0 and
    (1 - a^2) std^2 = 0.095 std^2."""
    dt, tau, std = 0.01, 0.2, np.array([0.5, 0.5, 0.02])
    first = np.array([signals([{"kind": "ou", "channel": "wrench", "std": std.tolist(),
                                "tau": tau}], 0.02, dt, seed).block(0, 2)
                      for seed in range(3000)])
    for k in (0, 1):
        np.testing.assert_allclose(np.var(first[:, k], axis=0), std**2, rtol=0.1)


def test_terms_on_one_channel_add_and_noise_terms_draw_in_order():
    dt, horizon = 0.01, 0.5
    s = signals([{"kind": "constant", "channel": "wrench", "value": 1.0},
                 {"kind": "white", "channel": "wrench", "std": 0.2},
                 {"kind": "white", "channel": "wrench", "std": [0.0, 0.0, 3.0]},
                 {"kind": "step", "channel": "wrench", "time": 0.25, "value": [0, 5.0, 0]}],
                horizon, dt, 11)
    g = np.random.default_rng(11)
    n = int(round(horizon / dt)) + 2
    first, second = g.standard_normal((n, 3)), g.standard_normal((n, 3))
    want = 1.0 + 0.2 * first + np.array([0, 0, 3.0]) * second
    want[25:, 1] += 5.0
    np.testing.assert_allclose(s.block(0, 40), want[:40], rtol=1e-14, atol=1e-15)
