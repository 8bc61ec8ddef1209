"""The BDO's tick (eq. (4); k = 1 is eq. (2)) for compiled loops, written once.

Plain functions over one member's arrays, in the subset of Python that numba compiles:
:mod:`mjdob.kernels.observe` jits them (not copies) and every kernel whose plant has a BDO
calls them, with the nominal drift ``f(x) + g1 u`` (w = 0) of its own model computed by
the kernel at both ends of the period. The numpy :class:`~mjdob.observers.bdo.BDO` is the
independent reference they are tested against: the same equations in block-matrix form
(its module docstring), vectorized over a batch.

Shapes, for one member: ``L`` (k, rho, n) the gains L_i of eq. (5); ``g2`` (n, rho);
``z``, ``w_hat`` (k, rho) the observer state and the estimates (w, w', ..., w^(k-1)) per
channel; ``x_prev`` (n,) the last measurement. The ``current`` form's matrices (from
``BDO.discretize``): ``Phi`` (k rho, k rho), ``Hm`` (rho, k rho), ``Lc`` (k rho, rho) and
``g2p`` (rho, n), the pseudo-inverse of g2; the flattened chain index is ``i rho + a``.

The sums run in the order of the kernels that had their own copies before (j ascending,
from 0.0), which gave the numpy loop's bits on U-CAT and the AMB.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class BDOArrays(NamedTuple):
    """A group's BDO numbers, stacked over members b (leading axis B).

    L (B, k, rho, n), g2 (B, n, rho), w0 (B, k, rho) initial estimates; the current
    form's Phi (B, kr, kr), Hm (B, rho, kr), Lc (B, kr, rho), g2p (B, rho, n), zero for
    members of the predictive form; current (B,) whether a member runs the current form,
    foh (B,) whether its drift is the trapezoid (else the start value, ``hold = "zoh"``)."""

    L: np.ndarray
    g2: np.ndarray
    w0: np.ndarray
    Phi: np.ndarray
    Hm: np.ndarray
    Lc: np.ndarray
    g2p: np.ndarray
    current: np.ndarray
    foh: np.ndarray


def bdo_start(L, w0, y, z, w_hat, x_prev):
    """BDO.reset at the first measurement ``y``: ``hat(w^(i)) = z_i + L_i x``, so
    ``z_i = w0_i - L_i y``."""
    _from_estimates(L, w0, y, z, w_hat, x_prev)


def _Ly(L, y, i, a):
    """(L_i y)_a, summed in j order."""
    acc = 0.0
    for j in range(L.shape[2]):
        acc += L[i, a, j] * y[j]
    return acc


def _from_estimates(L, w, y, z, w_hat, x_prev):
    """The observer at estimates ``w`` and measurement ``y``: ``w_hat = w``,
    ``z = w - L y`` (since hat(w^(i)) = z_i + L_i x), and ``y`` kept for the next tick."""
    k, rho, n = L.shape
    for i in range(k):
        for a in range(rho):
            z[i, a] = w[i, a] - _Ly(L, y, i, a)
            w_hat[i, a] = w[i, a]
    for j in range(n):
        x_prev[j] = y[j]


def _drift(f0, f1, foh, j):
    """The drift F over the period: trapezoid (``foh``) or the start value."""
    return 0.5 * (f0[j] + f1[j]) if foh else f0[j]


def bdo_predictive(L, g2, T, y, f0, f1, foh, z, w_hat, x_prev, innov, z_new):
    """The predictive form over one period T with u held (BDO.update):
    ``z_i <- z_i + T (-L_i [F + g2 w0_hat] + w_{i+1}_hat)``, then ``w_i_hat = z_i + L_i y``.
    ``f0``, ``f1``: the nominal drift at ``x_prev`` and at ``y``."""
    k, rho, n = L.shape
    for j in range(n):
        acc = 0.0
        for a in range(rho):
            acc += g2[j, a] * w_hat[0, a]
        innov[j] = _drift(f0, f1, foh, j) + acc
    for i in range(k):            # every new z_i from the old estimates
        for a in range(rho):
            acc = 0.0
            for j in range(n):
                acc += -L[i, a, j] * innov[j]
            if i + 1 < k:
                acc = acc + w_hat[i + 1, a]
            z_new[i, a] = z[i, a] + T * acc
    _finish(L, y, z_new, z, w_hat, x_prev)


def bdo_current(L, Phi, Hm, Lc, g2p, T, y, f0, f1, foh, z, w_hat, x_prev, v, m, om):
    """The current form (BDO.update, ``form = "current"``): the mean of w over the period
    from the measured increment, ``m = g2^+ (y - x_prev - T F) / T``, and
    ``omega <- Phi omega + Lc (m - Hm omega)`` on the flattened estimates; then
    ``z = omega - L y``. Scratch: ``v`` (n,), ``m`` (rho,), ``om`` (k, rho)."""
    k, rho, n = L.shape
    for j in range(n):
        v[j] = y[j] - x_prev[j] - T * _drift(f0, f1, foh, j)
    for a in range(rho):
        acc = 0.0
        for j in range(n):
            acc += g2p[a, j] * v[j]
        prior = 0.0
        for q in range(k * rho):
            prior += Hm[a, q] * w_hat[q // rho, q % rho]
        m[a] = acc / T - prior    # the innovation m - H omega
    for p in range(k * rho):
        acc = 0.0
        for q in range(k * rho):
            acc += Phi[p, q] * w_hat[q // rho, q % rho]
        corr = 0.0
        for a in range(rho):
            corr += Lc[p, a] * m[a]
        om[p // rho, p % rho] = acc + corr
    _from_estimates(L, om, y, z, w_hat, x_prev)   # z = omega - L y, w_hat = omega


def _finish(L, y, z_new, z, w_hat, x_prev):
    """z <- z_new; ``w_i_hat = z_i + L_i y``; the measurement kept for the next tick."""
    k, rho, n = L.shape
    for i in range(k):
        for a in range(rho):
            z[i, a] = z_new[i, a]
            w_hat[i, a] = z[i, a] + _Ly(L, y, i, a)
    for j in range(n):
        x_prev[j] = y[j]


def stacked(observers, k: int, rho: int, n: int, T: float) -> BDOArrays:
    """The members' BDOArrays (``observers[b]`` a BDO, or None: inert zero rows)."""
    B, kr = len(observers), k * rho
    L, g2, w0 = np.zeros((B, k, rho, n)), np.zeros((B, n, rho)), np.zeros((B, k, rho))
    Phi, Hm, Lc = np.zeros((B, kr, kr)), np.zeros((B, rho, kr)), np.zeros((B, kr, rho))
    g2p = np.zeros((B, rho, n))
    current, foh = np.zeros(B, dtype=np.bool_), np.ones(B, dtype=np.bool_)
    for b, obs in enumerate(observers):
        if obs is None:
            continue
        L[b] = np.asarray(obs.L, float).reshape(k, rho, n)
        g2[b] = np.asarray(obs.g2, float).reshape(n, rho)
        w0[b] = np.asarray(obs.x0, float).reshape(k, rho)
        foh[b] = obs.hold == "foh"
        if obs.form == "current":
            obs.discretize(T)
            current[b] = True
            Phi[b], Hm[b], Lc[b] = obs.Phi, obs.H, obs.Lc
            g2p[b] = obs.g2_pinv
    return BDOArrays(L, g2, w0, Phi, Hm, Lc, g2p, current, foh)
