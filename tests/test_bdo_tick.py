"""The BDO's tick written once (mjdob/observers/bdo_tick.py): as plain Python (what
NUMBA_DISABLE_JIT=1 runs, and what coverage and mutation testing reach) and jitted (what
the kernels run, mjdob/kernels/observe.py), both against the numpy BDO, the independent
block-matrix implementation of eq. (4) (observers/bdo.py), over random gains, both forms
and both holds.

Tolerance, derived: each estimate is a short sum of products (at most n + k rho terms
per entry, each entry one or two such sums deep); in floating point such a sum is off by
at most about (terms) u times the sum of the magnitudes of its terms, u = 2^-53. The
magnitudes are bounded here by ``scale`` (|L| |y| + |z| + T |L| |F| + |w| per entry), and
the bound is 8 (n + k rho) u scale: the two implementations each make that error at
most, in different orders (BLAS, or loops).
"""
import numpy as np
import pytest

from mjdob.observers import bdo_tick
from mjdob.observers.bdo import BDO
from mjdob.signals import NominalModel, Signals

U = 2.0 ** -53


class Linear(NominalModel):
    """x' = A x + B u + g2 w: a nominal model whose drift the test computes itself."""

    def __init__(self, A, B, g2):
        n, m, rho = A.shape[0], B.shape[1], g2.shape[1]
        self.A, self.B, self.g2 = A, B, g2
        self.state = Signals(tuple(f"x{i}" for i in range(n)), ("",) * n)
        self.inputs = Signals(tuple(f"u{i}" for i in range(m)), ("",) * m)
        self.disturbance = Signals(tuple(f"w{i}" for i in range(rho)), ("",) * rho)

    def dynamics(self, x, u, w):
        return self.A @ x + self.B @ u + self.g2 @ w


def _model(rng, n=6, m=3, rho=3):
    g2 = np.zeros((n, rho))
    g2[np.arange(1, 2 * rho, 2), np.arange(rho)] = rng.uniform(0.5, 2.0, rho)
    return Linear(rng.normal(size=(n, n)), rng.normal(size=(n, m)), g2)


def _tick_functions(jitted: bool):
    if not jitted:
        return bdo_tick.bdo_start, bdo_tick.bdo_predictive, bdo_tick.bdo_current
    from mjdob.kernels import observe
    return observe.bdo_start, observe.bdo_predictive, observe.bdo_current


CASES = [(k, form, hold) for k in (1, 2, 3) for form in ("predictive", "current")
         for hold in ("foh", "zoh")]


@pytest.mark.parametrize("jitted", [False, True], ids=["plain", "jitted"])
@pytest.mark.parametrize("k, form, hold", CASES)
def test_the_tick_reproduces_the_numpy_bdo(rng, k, form, hold, jitted):
    model = _model(rng)
    n, rho = 6, 3
    poles = list(-rng.uniform(2.0, 30.0, k))
    obs = BDO(model, poles, k, x0=rng.normal(size=k * rho), form=form, hold=hold)
    T = 0.01
    rec = bdo_tick.stacked([obs], k, rho, n, T)
    start, predictive, current = _tick_functions(jitted)
    z, w, xp = np.zeros((k, rho)), np.zeros((k, rho)), np.zeros(n)
    s_n, s_rho, s_k = np.zeros(n), np.zeros(rho), np.zeros((k, rho))
    y = rng.normal(size=n)
    u = rng.normal(size=3)
    obs.reset(y, u)
    start(rec.L[0], rec.w0[0], y, z, w, xp)
    np.testing.assert_array_equal(w.ravel(), obs.w_hat.ravel())
    for _ in range(5):
        y_new = y + 0.01 * rng.normal(size=n)
        f0, f1 = model.dynamics(y, u, np.zeros(rho)), model.dynamics(y_new, u, np.zeros(rho))
        scale = (np.abs(obs.L_stack) @ np.abs(y_new) + np.abs(z.ravel()) + np.abs(w.ravel())
                 + T * np.abs(obs.L_stack) @ (np.abs(f0) + np.abs(f1)))
        if form == "current":
            predictive_or_current = current
            predictive_or_current(rec.L[0], rec.Phi[0], rec.Hm[0], rec.Lc[0], rec.g2p[0], T,
                                  y_new, f0, f1, rec.foh[0], z, w, xp, s_n, s_rho, s_k)
            scale = scale + np.abs(rec.Lc[0]) @ (np.abs(rec.g2p[0]) @ np.abs(y_new - y) / T)
        else:
            predictive(rec.L[0], rec.g2[0], T, y_new, f0, f1, rec.foh[0], z, w, xp, s_n, s_k)
        obs.update(y_new, u, T)
        tol = 8 * (n + k * rho) * U * scale
        assert np.all(np.abs(w.ravel() - obs.w_hat.ravel()) <= tol), (w, obs.w_hat)
        assert np.all(np.abs(z.ravel() - obs.z.ravel()) <= tol + 8 * n * U * np.abs(
            obs.L_stack) @ np.abs(y_new))
        np.testing.assert_array_equal(xp, y_new)
        y = y_new


def test_the_tolerance_sees_a_wrong_gain(rng):
    """A tick with one gain off by one part in 1e9 fails the bound above: the comparison
    can fail."""
    model = _model(rng)
    obs = BDO(model, [-5.0], 1, x0=np.zeros(3))
    rec = bdo_tick.stacked([obs], 1, 3, 6, 0.01)
    L = rec.L[0].copy()
    L[0, 1, 3] *= 1 + 1e-9
    z, w, xp = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(6)
    y = rng.normal(size=6)
    obs.reset(y, np.zeros(3))
    bdo_tick.bdo_start(L, rec.w0[0], y, z, w, xp)
    y_new = y + 0.01 * rng.normal(size=6)
    f0, f1 = model.dynamics(y, np.zeros(3), np.zeros(3)), model.dynamics(
        y_new, np.zeros(3), np.zeros(3))
    bdo_tick.bdo_predictive(L, rec.g2[0], 0.01, y_new, f0, f1, True, z, w, xp, np.zeros(6),
                            np.zeros((1, 3)))
    obs.update(y_new, np.zeros(3), 0.01)
    scale = np.abs(obs.L_stack) @ np.abs(y_new) + 0.01 * np.abs(obs.L_stack) @ (
        np.abs(f0) + np.abs(f1))
    assert np.any(np.abs(w.ravel() - obs.w_hat.ravel()) > 8 * 15 * U * scale)
