"""Event-based flatness control, eqs. (19)-(20) (Sec. 3.2), with or without the disturbance
estimate.

Between events the input is pure feedforward from the planned flat-output trajectories

    y_ir(t) = p_i(t - t_e) exp(-K_i (t - t_e)) + r_i(t),                      eq. (19)

``u = phi_u(y_r, ..., y_r^(k+1), w_hat)``; at an event time ``t_e`` each polynomial ``p_i``
(degree = relative degree ``r_i`` of output i) is refitted so that the plan starts at the
measured ``y_i, ..., y_i^(r_i - 1)`` and at the ``y_i^(r_i)`` that the input applied just
before the event produces with the estimate now in use — state and input continuous,
eq. (20). An event fires when the Euclidean norm of the measured flat outputs minus the
planned ones exceeds ``eps``. The first plan, made at ``reset`` from the initial state (at
rest, input zero), is not counted as an event.

Estimate use (Table 5): ``none`` (w_hat = 0), ``continuous`` (the latest estimate at every
tick), ``events`` (the estimate sent to the controller only at event times, held between).

The nominal model supplies, besides ``flat_outputs`` and ``flat_input`` (see
:mod:`mjdob.controllers.flatness`): ``flat_orders`` (relative degrees), ``flat_state(ys,
est)`` (phi_x, relations (13)/(16)) and ``flat_rates(x, u, est)`` (the highest derivatives
of the flat outputs that input ``u`` gives at state ``x``; the inverse of ``flat_input``).
"""
from __future__ import annotations

from math import comb, factorial
from typing import Callable

import numpy as np

from ..errors import ConfigError
from ..signals import ESTIMATE_USES, ControlOutput, Estimate
from .base import Controller
from .flatness import zero_estimate


def fit_plan(e: np.ndarray, K: float) -> np.ndarray:
    """Coefficients a_0..a_r of ``p(s) = sum a_j s^j`` with ``(p e^{-K s})^(j)(0) = e[j]``.

    Leibniz: ``(p e^{-Ks})^(j)(0) = sum_l C(j, l) p^(l)(0) (-K)^(j-l)``, solved forward.
    """
    r = len(e) - 1
    dp = np.zeros(r + 1)
    for j in range(r + 1):
        dp[j] = e[j] - sum(comb(j, l) * dp[l] * (-K) ** (j - l) for l in range(j))
    return np.array([dp[j] / factorial(j) for j in range(r + 1)])


def plan_derivatives(a: np.ndarray, K: float, s: float, order: int) -> np.ndarray:
    """``(p e^{-K s})^(j)`` at ``s`` for j = 0..order."""
    from ..references import polynomial_derivatives
    dp = polynomial_derivatives(a, s, order)
    ex = np.exp(-K * s)
    return np.array([sum(comb(j, l) * dp[l] * (-K) ** (j - l) for l in range(j + 1)) * ex
                     for j in range(order + 1)])


class EventFlatness(Controller):
    """Eqs. (19)-(20) on every flat output of ``nominal``.

    ``state_from(y, est) -> x`` gives the nominal model's state from the measurement.
    """

    def __init__(self, nominal, reference, K, eps: float, use_estimate: str,
                 state_from: Callable[[np.ndarray, Estimate], np.ndarray] | None = None):
        if use_estimate not in ESTIMATE_USES:
            raise ConfigError(f"controller.use_estimate: allowed: {', '.join(ESTIMATE_USES)}; "
                              f"got {use_estimate!r}")
        self.orders = tuple(nominal.flat_orders)
        K = np.broadcast_to(np.asarray(K, float), (len(self.orders),)).copy()
        if not np.all(K > 0):
            raise ConfigError(f"controller.K: every K_i must be > 0 1/s, got {K.tolist()}")
        if not eps > 0:
            raise ConfigError(f"controller.eps: must be > 0, got {eps}")
        self.nominal, self.reference = nominal, reference
        self.K, self.eps, self.use = K, float(eps), use_estimate
        self.state_from = state_from or (lambda y, est: np.asarray(y, float))
        self.rmax = max(self.orders)

    # ---- planning ------------------------------------------------------------------------
    def _estimate(self, est: Estimate) -> Estimate:
        if self.use == "none":
            return zero_estimate(est)
        if self.use == "events":
            return self.latched
        return est

    def _replan(self, t: float, x: np.ndarray, est: Estimate) -> None:
        """Eq. (20): the plan starts at the measured outputs and the current input."""
        ys = self.nominal.flat_outputs(x, est)
        top = self.nominal.flat_rates(x, self.u_prev, est)
        R = self.reference.derivatives(t, self.rmax)
        self.t_e = t
        self.coeffs = []
        for i, r in enumerate(self.orders):
            e = np.append(ys[i][:r], top[i]) - R[: r + 1, i]
            self.coeffs.append(fit_plan(e, self.K[i]))

    def planned(self, t: float, order: int | None = None) -> list[np.ndarray]:
        """Planned y_ir and its derivatives up to ``order`` (default r_i) at ``t``."""
        R = self.reference.derivatives(t, self.rmax if order is None else order)
        out = []
        for i, r in enumerate(self.orders):
            k = r if order is None else order
            out.append(plan_derivatives(self.coeffs[i], self.K[i], t - self.t_e, k)
                       + R[: k + 1, i])
        return out

    # ---- Controller interface ------------------------------------------------------------
    def reset(self, t, y, est):
        self.u_prev = np.zeros(len(self.nominal.inputs))  # at rest before the start
        self.latched = est if self.use == "events" else zero_estimate(est)
        self._replan(t, self.state_from(np.asarray(y, float), est), self._estimate(est))
        self.deviation = 0.0

    def step(self, t, y, est):
        x = self.state_from(np.asarray(y, float), est)
        plan = self.planned(t, 0)
        meas = [ys[0] for ys in self.nominal.flat_outputs(x, est)]
        self.deviation = float(np.linalg.norm([m - p[0] for m, p in zip(meas, plan)]))
        event = self.deviation > self.eps
        if event:
            if self.use == "events":
                self.latched = est
            self._replan(t, x, self._estimate(est))
        w = self._estimate(est)
        yr = self.planned(t)
        xr = self.nominal.flat_state(yr, w)
        u = self.nominal.flat_input(xr, np.array([yr[i][r] for i, r in enumerate(self.orders)]),
                                    w)
        self.u_prev = u
        return ControlOutput(u, bool(event))
