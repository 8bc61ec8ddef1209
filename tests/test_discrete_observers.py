"""Discrete observer forms (observer.form): the current estimator designed in z, the holds of
y and u, and the closed-form discrete-time error of each form for constant, ramp and sine
disturbances (docs/SAMPLING.md).

Plant: a double integrator ``x1' = x2, x2' = b u + w`` with ``u`` constant, whose samples
are known in closed form for each disturbance, so every error below is compared with an
independent formula, not with a second run of the same code."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import mjdob
from mjdob import sim
from mjdob.errors import ConfigError
from mjdob.observers.bdo import BDO
from mjdob.observers.eso import ESO
from mjdob.observers.gains import hold_matrices
from mjdob.signals import ExtendedSystem, NominalModel, Signals

B_U, U0, T = 0.5, 0.3, 0.2
W0, R, AMP, OMEGA = 0.7, 0.4, 1.1, 2.0
X0 = (0.2, -0.1)


def truth(kind, t):
    """(x1, x2, w, w', w'') at times t for the disturbance ``kind``."""
    t = np.asarray(t, float)
    if kind == "constant":
        w, dw, ddw, I1, I2 = W0 + 0 * t, 0 * t, 0 * t, W0 * t, W0 * t ** 2 / 2
    elif kind == "ramp":
        w, dw, ddw = W0 + R * t, R + 0 * t, 0 * t
        I1, I2 = W0 * t + R * t ** 2 / 2, W0 * t ** 2 / 2 + R * t ** 3 / 6
    else:
        w, dw = AMP * np.sin(OMEGA * t), AMP * OMEGA * np.cos(OMEGA * t)
        ddw = -AMP * OMEGA ** 2 * np.sin(OMEGA * t)
        I1 = AMP * (1 - np.cos(OMEGA * t)) / OMEGA
        I2 = AMP * (t / OMEGA - np.sin(OMEGA * t) / OMEGA ** 2)
    x2 = X0[1] + B_U * U0 * t + I1
    x1 = X0[0] + X0[1] * t + B_U * U0 * t ** 2 / 2 + I2
    return np.stack([x1, x2, w, dw, ddw], axis=-1)


def ext_system(order):
    N = 2 + order
    A = np.eye(N, k=1)
    C = np.zeros((1, N))
    C[0, 0] = 1.0

    def g(y, u):
        out = np.zeros(np.shape(y)[:-1] + (N,))
        out[..., 1] = B_U * u[..., 0]
        return out
    labels = ("x1", "x2") + tuple("w" + "'" * i for i in range(order))
    return ExtendedSystem(A, C, g, 2, 1, order, Signals(labels, ("",) * N))


def w_high(kind, order, t0, tau):
    """w^(order)(t0 + tau): the part of w the chain of that order does not model."""
    tr = truth(kind, t0 + tau)
    return tr[..., 2 + order]


def run_eso(eso, kind, n):
    t = np.arange(n + 1) * T
    tr = truth(kind, t)
    u = np.array([U0])
    eso.reset(tr[0, :1], u)
    est = [eso.x_hat.copy()]
    for k in range(1, n + 1):
        eso.update(tr[k, :1], u, T)
        est.append(eso.x_hat.copy())
    N = eso.x_hat.shape[-1]
    return t, tr[:, :N], np.array(est)


CASES = [("constant", 1), ("ramp", 1), ("ramp", 2), ("sine", 1), ("sine", 2)]


@pytest.mark.parametrize("kind, order", CASES)
@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_eso_current_form_error_is_the_closed_form_recursion(kind, order, hold):
    """Current estimator: e_k = M e_{k-1} + (I - Lc C) delta_k, M = (I - Lc C) Ad, with
    delta_k = int_0^T e^{A(T-s)} E w^(order)(t_{k-1}+s) ds in closed form (g does not
    depend on y and u is constant, so both holds are exact for the known input)."""
    sysm = ext_system(order)
    N = 2 + order
    poles = [-3.0, -3.5, -4.0, -4.5][:N]
    eso = ESO(sysm, poles, x0=np.zeros(N), form="current", hold=hold)
    t, xbar, xh = run_eso(eso, kind, 60)
    A, C = sysm.A, sysm.C
    Ad = scipy.linalg.expm(A * T)
    Lc = eso.Lc
    M = (np.eye(N) - Lc @ C) @ Ad
    assert np.allclose(np.sort(np.linalg.eigvals(M).real), np.sort(np.exp(np.array(poles) * T)))
    E = np.zeros(N)
    E[-1] = 1.0
    resolvent = np.linalg.solve(1j * OMEGA * np.eye(N) - A, np.eye(N))
    e = xbar[0] - xh[0]
    for k in range(1, len(t)):
        t0 = t[k - 1]
        if kind == "sine":
            # w^(order) = Re(c e^{j omega t}); int e^{A(T-s)} e^{j omega s} ds = (e^{j w T} - Ad)(j w - A)^-1
            c = AMP * OMEGA * (1.0 if order == 1 else 1j * OMEGA)
            delta = np.real(c * np.exp(1j * OMEGA * t0) *
                            (np.exp(1j * OMEGA * T) * np.eye(N) - Ad) @ resolvent @ E)
        elif kind == "ramp" and order == 1:
            delta = hold_matrices(A, T)[1] @ E * R
        else:
            delta = np.zeros(N)  # in the model: the discretization is exact
        e = M @ e + (np.eye(N) - Lc @ C) @ delta
        np.testing.assert_allclose(xbar[k] - xh[k], e, rtol=1e-7, atol=1e-10)
    if kind == "ramp" and order == 1:  # closed-form steady state
        c = (np.eye(N) - Lc @ C) @ hold_matrices(A, T)[1] @ E * R
        e_inf = np.linalg.solve(np.eye(N) - M, c)
        np.testing.assert_allclose(xbar[-1] - xh[-1], e_inf, rtol=1e-4, atol=1e-9)
        assert abs(e_inf[2]) > 1e-3  # a real lag, not a trivial zero


def test_eso_current_deadbeat_is_exact_after_n_steps():
    """poles_z = 0: a constant w (order 1) and a ramp (order 2) are estimated exactly after
    N ticks -- the discrete design, not an approximation of a continuous one."""
    for kind, order in (("constant", 1), ("ramp", 2)):
        N = 2 + order
        eso = ESO(ext_system(order), [], x0=np.zeros(N), form="current",
                  poles_z=[0.0] * N)
        t, xbar, xh = run_eso(eso, kind, N + 3)
        assert np.max(np.abs(xbar[N:] - xh[N:])) < 1e-9
        assert np.max(np.abs(xbar[1] - xh[1])) > 1e-3


def _gauss_nodes(n=40):
    """40-point Gauss-Legendre nodes on [0, T] and their weights (times T / 2)."""
    s, wts = np.polynomial.legendre.leggauss(n)
    return 0.5 * T * (s + 1), 0.5 * T * wts


@pytest.mark.parametrize("kind, order", CASES)
@pytest.mark.parametrize("hold", ["midpoint", "zoh", "foh"])
def test_eso_predictive_form_error_is_the_exact_discretization(kind, order, hold):
    """Predictive (today's) form: e' = (A - LC) e + L (y(t) - y_held(t)) + E w^(order), so
    e_k = Phi e_{k-1} + int_0^T e^{(A-LC)(T-s)} v(s) ds, the integral by 40-point
    Gauss-Legendre on the closed-form y(t) (exact to rounding here). The midpoint hold
    leaves a bias that the first-order hold removes on a ramp-free y."""
    sysm = ext_system(order)
    N = 2 + order
    poles = [-3.0, -3.5, -4.0, -4.5][:N]
    eso = ESO(sysm, poles, x0=np.zeros(N), hold=None if hold == "midpoint" else hold)
    t, xbar, xh = run_eso(eso, kind, 40)
    ALC, L = eso.ALC, eso.L
    Phi = scipy.linalg.expm(ALC * T)
    E = np.zeros(N)
    E[-1] = 1.0
    tau, wts = _gauss_nodes()
    # e^{(A - LC)(T - s)} at the nodes: the same every tick, so computed once
    kernels = [wi * scipy.linalg.expm(ALC * (T - si)) for wi, si in zip(wts, tau)]
    e = xbar[0] - xh[0]
    for k in range(1, len(t)):
        t0, y0, y1 = t[k - 1], xbar[k - 1, 0], xbar[k, 0]
        y, w = truth(kind, t0 + tau)[:, 0], w_high(kind, order, t0, tau)
        yh = {"midpoint": np.full_like(tau, 0.5 * (y0 + y1)), "zoh": np.full_like(tau, y0),
              "foh": y0 + (y1 - y0) * tau / T}[hold]
        e = Phi @ e + sum(Ki @ (L[:, 0] * (yi - yhi) + E * wi)
                          for Ki, yi, yhi, wi in zip(kernels, y, yh, w))
        np.testing.assert_allclose(xbar[k] - xh[k], e, rtol=1e-7, atol=1e-10)


def test_hold_matrices_match_the_exact_discretization():
    A = np.array([[-0.3, 1.0, 0.0], [0.0, -0.05, 1.0], [0.0, 0.0, 0.0]])
    Ad, B0, B1 = hold_matrices(A, 1.7)
    Ad_ref, B_ref, *_ = scipy.signal.cont2discrete((A, np.eye(3), np.eye(3), 0 * np.eye(3)),
                                                    1.7, method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-12)
    np.testing.assert_allclose(B0, B_ref, rtol=1e-12, atol=1e-14)
    s, w = np.polynomial.legendre.leggauss(40)
    tau = 0.85 * (s + 1)
    B1_ref = 0.85 * sum(wi * scipy.linalg.expm(A * (1.7 - ti)) * ti / 1.7
                        for wi, ti in zip(w, tau))
    np.testing.assert_allclose(B1, B1_ref, rtol=1e-10, atol=1e-13)


# ---- BDO ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DIParams:
    b: float = B_U


class DoubleIntegrator(NominalModel):
    state = Signals(("x1", "x2"), ("", ""))
    inputs = Signals(("u",), ("",))
    disturbance = Signals(("w",), ("",))
    batchable = True

    def __init__(self, p=DIParams()):
        self.p = p
        self.g2 = np.array([[0.0], [1.0]])

    def dynamics(self, x, u, w):
        return np.stack([x[..., 1], self.p.b * u[..., 0] + w[..., 0]], axis=-1)


def run_bdo(bdo, kind, n):
    t = np.arange(n + 1) * T
    tr = truth(kind, t)
    u = np.array([U0])
    bdo.reset(tr[0, :2], u)
    est = [bdo.w_hat.reshape(-1).copy()]
    for k in range(1, n + 1):
        bdo.update(tr[k, :2], u, T)
        est.append(bdo.w_hat.reshape(-1).copy())
    return t, tr, np.array(est)


@pytest.mark.parametrize("kind, order", CASES)
@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_bdo_current_form_error_is_the_closed_form_recursion(kind, order, hold):
    """e_k = (Phi - Lc H) e_{k-1} + delta_k - Lc eta_k, with delta_k = omega(t_k) - Phi
    omega(t_{k-1}) and eta_k = mean(w over the period) - H omega(t_{k-1}) from the closed-form
    w (both zero for a polynomial w of degree < k). The measured increment gives the exact
    mean of w whatever the hold: g2 = (0, 1) reads x2, whose drift b u is constant."""
    bdo = BDO(DoubleIntegrator(), [-3.0, -4.0][:order], order, form="current", hold=hold)
    t, tr, wh = run_bdo(bdo, kind, 60)
    Phi, H, Lc = bdo.Phi, bdo.H, bdo.Lc
    assert np.allclose(np.sort(np.linalg.eigvals(Phi - Lc @ H).real),
                       np.sort(np.exp(np.array([-3.0, -4.0][:order]) * T)))
    om = tr[:, 2:2 + order]
    mean_w = (tr[1:, 1] - tr[:-1, 1] - T * B_U * U0) / T   # closed-form int w / T
    e = om[0] - wh[0]
    for k in range(1, len(t)):
        delta = om[k] - Phi @ om[k - 1]
        eta = mean_w[k - 1] - H @ om[k - 1]
        e = (Phi - Lc @ H) @ e + delta - Lc @ eta
        np.testing.assert_allclose(om[k] - wh[k], e, rtol=1e-7, atol=1e-10)
    if kind == "ramp" and order == 1:
        l = float(Lc[0, 0])   # closed form: e_inf = R T (1 - l/2) / l
        assert abs((om[-1] - wh[-1])[0] - R * T * (1 - l / 2) / l) < 1e-6
    if (kind, order) in (("constant", 1), ("ramp", 2)):
        assert np.max(np.abs(om[-1] - wh[-1])) < 1e-9


def test_bdo_current_deadbeat_and_large_period():
    """poles_z = 0 is exact after k ticks; and at a period where the predictive (Euler)
    BDO's pole 1 - c1 T leaves the unit circle, the current form still converges."""
    bdo = BDO(DoubleIntegrator(), [], 2, form="current", poles_z=[0.0, 0.0])
    t, tr, wh = run_bdo(bdo, "ramp", 5)
    assert np.max(np.abs(tr[2:, 2:4] - wh[2:])) < 1e-9
    # c1 = 30 /s at T = 0.2 s: Euler pole 1 - 6 = -5
    fast = dict(poles=[-30.0], order=1)
    pred = BDO(DoubleIntegrator(), **fast)
    cur = BDO(DoubleIntegrator(), **fast, form="current")
    with np.errstate(over="ignore", invalid="ignore"):
        _, tr, wp = run_bdo(pred, "constant", 30)
    _, tr, wc = run_bdo(cur, "constant", 30)
    assert not np.all(np.abs(wp[-1] - W0) < 1.0)
    assert abs(wc[-1, 0] - W0) < 1e-9


# ---- batches -----------------------------------------------------------------------
def test_stack_and_take_work_for_the_current_forms():
    """A stacked current-form ESO (HVAC model, members with different poles) and BDO give
    each member the bits of its single run; take() gives a member back."""
    from mjdob.plants.hvac import HVACModel, HVACParams
    nominal = HVACModel(HVACParams())

    def make(poles):
        return ESO(nominal.extended_system(1), poles, x0=[27.0, 27.0, 0.0], form="current",
                   hold="foh")
    designs = ([-0.02, -0.025, -0.03], [-0.01, -0.04, -0.05])
    rng = np.random.default_rng(3)
    ys = 27.0 - np.cumsum(rng.uniform(0, 0.05, 30))[:, None]
    us = rng.uniform(0, 1.0, (30, 1))
    singles = []
    for q in designs:
        o = make(q)
        o.reset(ys[0], us[0])
        for k in range(1, 30):
            o.update(ys[k], us[k - 1], 60.0)
        singles.append(o.x_hat)
    st = ESO.stack([make(q) for q in designs])
    st.reset(np.stack([ys[0]] * 2), np.stack([us[0]] * 2))
    for k in range(1, 30):
        st.update(np.stack([ys[k]] * 2), np.stack([us[k - 1]] * 2), 60.0)
    np.testing.assert_array_equal(st.x_hat, np.stack(singles))
    np.testing.assert_array_equal(st.take(1).x_hat, singles[1])
    u = np.array([[U0], [U0]])

    p = [BDO(DoubleIntegrator(), q, 2, form="current") for q in ([-3.0, -4.0], [-1.0, -6.0])]
    ref = [run_bdo(BDO(DoubleIntegrator(), q, 2, form="current"), "sine", 15)[2][-1]
           for q in ([-3.0, -4.0], [-1.0, -6.0])]
    sb = BDO.stack(p)
    trb = truth("sine", np.arange(16) * T)
    sb.reset(np.stack([trb[0, :2]] * 2), u)
    for k in range(1, 16):
        sb.update(np.stack([trb[k, :2]] * 2), u, T)
    np.testing.assert_array_equal(sb.w_hat.reshape(2, -1), np.stack(ref))
    np.testing.assert_array_equal(sb.take(0).w_hat.reshape(-1), ref[0])


# ---- configuration errors ----------------------------------------------------------
def test_unobservable_sampled_system_is_refused_with_the_period():
    """An oscillator sampled at half its period (e^{A T} = -I on it) loses x2: refused."""
    om = 2.0
    A = np.array([[0.0, om, 0.0], [-om, 0.0, 1.0], [0.0, 0.0, 0.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    sysm = ExtendedSystem(A, C, lambda y, u: np.zeros(np.shape(y)[:-1] + (3,)), 2, 1, 1,
                          Signals(("x1", "x2", "w"), ("", "", "")))
    eso = ESO(sysm, [-1.0, -2.0, -3.0], form="current")
    eso.reset(np.zeros(1), np.zeros(1))
    with pytest.raises(ConfigError, match=r"sampled at T = 1.5708 s is not observable.*rank 2"):
        eso.update(np.zeros(1), np.zeros(1), math.pi / om)
    eso.update(np.zeros(1), np.zeros(1), 0.3)   # any other period is fine


@pytest.mark.parametrize("sets, match", [
    (["observer.form='bogus'"], "observer.form: unknown value 'bogus'"),
    (["observer.form='current'", "observer.hold='midpoint'"],
     "observer.hold: 'midpoint' is not available with form 'current'"),
    (["observer.poles_z=[0.5, 0.5, 0.5]"], "only the 'current' form"),
    (["observer.form='current'", "observer.poles_z=[0.5, 1.0, 0.5]"], "inside the unit circle"),
    (["observer.form='current'", "observer.poles_z=[0.5, 0.5]"], "expected 3 poles"),
])
def test_bad_forms_are_config_errors(sets, match):
    with pytest.raises(ConfigError, match=match):
        sim.build(mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), sets))


def test_kernels_take_the_forms_they_implement():
    """The BDO's tick (observers/bdo_tick) runs both forms in the U-CAT and AMB kernels,
    the ESO's (observers/eso_tick) every form and hold in the HVAC kernel."""
    from importlib import import_module
    for name, sets, takes in [("hvac-paper", ["observer.form='current'"], True),
                              ("hvac-paper", ["observer.hold='foh'"], True),
                              ("amb-paper", ["observer.form='current'"], True),
                              ("ucat-paper", ["observer.form='current'"], True),
                              ("ucat-paper", ["observer.hold='zoh'"], True)]:
        sc = mjdob.apply_overrides(mjdob.get_scenario(name), sets)
        parts = sim.build(sc)
        kern = import_module(f"mjdob.kernels.{sc.plant}")
        assert kern.supports(parts, sc) is takes, (name, sets)
        base = mjdob.get_scenario(name)
        assert kern.supports(sim.build(base), base), name