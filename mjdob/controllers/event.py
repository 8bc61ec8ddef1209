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

Every output's plan is computed at once: the coefficients of all outputs are one array
(..., n_out, r_max + 1) (zero-padded for outputs of lower degree), and a leading batch
axis broadcasts through it. ``EventFlatness.stack(controllers)`` makes one controller of
B members whose K, eps, estimate use, nominal parameters and references differ; events are
per member (a mask): a member replans only where its own deviation exceeds its own eps,
and the ``events`` estimate use latches per member.
"""
from __future__ import annotations

from math import comb, factorial
from typing import Callable

import numpy as np

from ..errors import ConfigError
from ..signals import ESTIMATE_USES, Batchable, ControlOutput, Estimate, Signals, stack_last
from .base import Controller
from .flatness import use_mask, zero_estimate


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


def neg_powers(K: np.ndarray, top: int) -> np.ndarray:
    """``(-K)**m`` for m = 0..top, (..., top + 1), each by the scalar power of one element
    (numpy's array power may differ from it in the last bit)."""
    K = np.asarray(K, float)
    flat = [[(-k) ** m for m in range(top + 1)] for k in K.reshape(-1)]
    return np.array(flat, float).reshape(K.shape + (top + 1,))


def fit_plans(E: np.ndarray, powK: np.ndarray) -> np.ndarray:
    """:func:`fit_plan` for every output (and member) at once.

    Parameters
    ----------
    E : (..., n_out, r + 1) array
        Initial values e_j of each plan's derivatives (flat outputs' units per s^j).
    powK : (..., n_out, >= r + 1) array
        ``(-K_i)**m`` (:func:`neg_powers`).

    Returns
    -------
    (..., n_out, r + 1) array
        Coefficients a_0..a_r of each output's polynomial (the same numbers
        :func:`fit_plan` gives output by output).
    """
    n = E.shape[-1]
    dp = []
    for j in range(n):
        acc = 0
        for l in range(j):
            acc = acc + comb(j, l) * dp[l] * powK[..., j - l]
        dp.append(E[..., j] - acc)
    return np.stack([dp[j] / factorial(j) for j in range(n)], axis=-1)


def derivative_table(a: np.ndarray, order: int) -> list[list[np.ndarray]]:
    """Coefficients (lowest power first) of p, p', ..., p^(order) of every polynomial in
    ``a`` (..., n): as :func:`mjdob.references.derivative_coefficients`, per element."""
    n = a.shape[-1]
    return [[a[..., j] * factorial(j) / factorial(j - i) for j in range(i, n)]
            for i in range(order + 1)]


def plan_values(dc: list, K: np.ndarray, powK: np.ndarray, s, order: int) -> np.ndarray:
    """:func:`plan_derivatives` for every output (and member) at once.

    Parameters
    ----------
    dc : list
        :func:`derivative_table` of the coefficients, at least ``order + 1`` rows.
    K : (..., n_out) array
        Decay rates, 1/s.
    powK : (..., n_out, >= order + 1) array
        ``(-K)**m``.
    s : float or (...,) array
        Time since each member's event, s.
    order : int

    Returns
    -------
    (..., n_out, order + 1) array
        ``(p e^{-K s})^(j)``, j = 0..order.
    """
    s_ = s if np.ndim(s) == 0 else np.asarray(s)[..., None]
    dp = []
    for i in range(order + 1):
        acc = 0.0
        for cj in reversed(dc[i]):
            acc = acc * s_ + cj
        dp.append(acc)
    ex = np.exp(-K * s_)
    out = np.empty(np.broadcast_shapes(np.shape(ex), powK.shape[:-1]) + (order + 1,))
    for j in range(order + 1):
        acc = 0
        for l in range(j + 1):
            acc = acc + comb(j, l) * dp[l] * powK[..., j - l]
        out[..., j] = acc * ex
    return out


class EventFlatness(Batchable, Controller):
    """Eqs. (19)-(20) on every flat output of ``nominal``.

    Parameters
    ----------
    nominal : NominalModel
        ``flat_orders``, ``flat_outputs``, ``flat_state``, ``flat_input``, ``flat_rates``.
    reference : Reference
        References of the flat outputs.
    K : float or (n_out,) array
        Decay rates K_i of eq. (19), 1/s ((B, n_out) when stacked).
    eps : float
        Event threshold on ``||y - y_r||`` in the flat outputs' units ((B,) when stacked).
    use_estimate : {"none", "continuous", "events"}
        Table 5 ((B,) array of them when stacked).
    min_dwell : float, optional
        Minimum dwell time between events, s (0: none, the paper's rule). An event
        needs ``t - t_e >= min_dwell`` besides the deviation: a guard against Zeno
        behaviour (events at every tick when the plan cannot be followed), at the price
        of deviations beyond ``eps`` for up to ``min_dwell``.
    state_from : callable ``(y (..., p), est) -> x (..., n)``, optional
        The nominal model's state from the measurement (default: ``y`` itself).
    u_limit : (m,) array, optional
        Nominal input limits |u_i| <= u_limit_i the replans (20) keep to: a replan whose
        planned nominal input would leave them decays more slowly (:meth:`_replan`);
        None (the default): the paper's K at every replan.

    Attributes
    ----------
    coeffs : (..., n_out, r_max + 1) array
        The current plan's polynomial coefficients (after ``reset``).
    t_e : float or (B,) array
        Time of each member's last event, s.
    deviation : float or (B,) array
        ``||y - y_r||`` at the last step.

    Each step's :class:`ControlOutput` carries ``plan`` (the planned flat outputs the
    event test compared with, before any replan at this tick) and ``deviation`` (the
    norm compared with ``eps``), which the loops record as ``Result.plan`` and
    ``Result.deviation``: an event at tick k is ``deviation_k > eps`` (and, with
    ``min_dwell``, ``t_k - t_e >= min_dwell``), checkable from the result alone.
    """

    _batched = ("nominal", "reference", "K", "eps", "use", "_powK", "u_prev", "latched",
                "coeffs", "_dc", "t_e", "deviation", "min_dwell", "Kn", "_powKn")

    def __init__(self, nominal, reference, K, eps: float, use_estimate: str,
                 state_from: Callable[[np.ndarray, Estimate], np.ndarray] | None = None,
                 min_dwell: float = 0.0, u_limit=None):
        if use_estimate not in ESTIMATE_USES:
            raise ConfigError(f"controller.use_estimate: allowed: {', '.join(ESTIMATE_USES)}; "
                              f"got {use_estimate!r}")
        self.orders = tuple(nominal.flat_orders)
        K = np.broadcast_to(np.asarray(K, float), (len(self.orders),)).copy()
        if not np.all(K > 0):
            raise ConfigError(f"controller.K: every K_i must be > 0 1/s, got {K.tolist()}")
        if not eps > 0:
            raise ConfigError(f"controller.eps: must be > 0, got {eps}")
        if not min_dwell >= 0:
            raise ConfigError(f"controller.min_dwell: must be >= 0 s, got {min_dwell}")
        self.min_dwell = float(min_dwell)
        self.nominal, self.reference = nominal, reference
        self.K, self.eps, self.use = K, float(eps), use_estimate
        #: the decay rates of the plan in force (K, or K slowed to keep a replan within
        #: u_limit)
        self.Kn = K
        self.state_from = state_from or _measured_state
        self.rmax = max(self.orders)
        self._powK = neg_powers(K, self.rmax)
        self._powKn = self._powK
        self.u_limit = None if u_limit is None else np.asarray(u_limit, float)
        orders = np.array(self.orders)
        #: which padded coefficients exist (None: every output has degree r_max)
        self._degree_mask = (None if np.all(orders == self.rmax) else
                             np.arange(self.rmax + 1) <= orders[:, None])

    # ---- planning ------------------------------------------------------------------------
    def _select(self, est: Estimate, latched: Estimate) -> Estimate:
        """The estimate in use per member: zero (none), the latched one (events) or the
        latest (continuous)."""
        use = self.use
        if isinstance(use, str):
            if use == "none":
                return zero_estimate(est)
            return latched if use == "events" else est
        zero = zero_estimate(est)
        return est.where(use_mask(use, "continuous"),
                         latched.where(use_mask(use, "events"), zero))

    def _estimate(self, est: Estimate) -> Estimate:
        return self._select(est, self.latched)

    def _fit(self, t: float, x: np.ndarray, est: Estimate, powK=None) -> np.ndarray:
        """Eq. (20): coefficients of plans that start at the measured outputs and the
        current input, (..., n_out, r_max + 1)."""
        ys = self.nominal.flat_outputs(x, est)
        top = self.nominal.flat_rates(x, self.u_prev, est)
        R = self.reference.derivatives(t, self.rmax)
        batch = np.broadcast_shapes(np.shape(top)[:-1], R.shape[:-2])
        E = np.zeros(batch + (len(self.orders), self.rmax + 1))
        for i, r in enumerate(self.orders):
            E[..., i, :r] = ys[i][..., :r] - R[..., :r, i]
            E[..., i, r] = top[..., i] - R[..., r, i]
        a = fit_plans(E, self._powK if powK is None else powK)
        if self._degree_mask is not None:
            a = np.where(self._degree_mask, a, 0.0)
        return a

    def _planned(self, t: float, order: int, dc=None, t_e=None, coeffs=None, K=None,
                 powK=None) -> np.ndarray:
        """Planned y_ir and derivatives up to ``order`` for every output,
        (..., n_out, order + 1), from the current plan or the one given."""
        if dc is None:
            dc, t_e, coeffs = self._dc, self.t_e, self.coeffs
        if K is None:
            K, powK = self.Kn, self._powKn
        if order > self.rmax:
            dc, powK = derivative_table(coeffs, order), neg_powers(K, order)
        P = plan_values(dc, K, powK, t - t_e, order)
        R = self.reference.derivatives(t, order)
        return P + np.swapaxes(R[..., :order + 1, :len(self.orders)], -1, -2)

    def planned(self, t: float, order: int | None = None) -> list[np.ndarray]:
        """Planned y_ir and its derivatives up to ``order`` (default r_i) at ``t``: one
        (..., k + 1) array per output."""
        P = self._planned(t, self.rmax if order is None else order)
        return [P[..., i, :(r if order is None else order) + 1]
                for i, r in enumerate(self.orders)]

    def _input(self, t: float, w: Estimate, dc, t_e, coeffs, K=None, powK=None) -> np.ndarray:
        P = self._planned(t, self.rmax, dc, t_e, coeffs, K, powK)
        yr = [P[..., i, :r + 1] for i, r in enumerate(self.orders)]
        xr = self.nominal.flat_state(yr, w)
        v = stack_last(*(P[..., i, r] for i, r in enumerate(self.orders)))
        return self.nominal.flat_input(xr, v, w)

    #: the slower decays a replan may take to keep its nominal input within u_limit
    SLOWER = (1.0, 0.5, 0.25, 0.125)
    #: samples of a replan's input checked against u_limit, over 4 / K s
    CHECKS = 16

    def _replan(self, t: float, x: np.ndarray, w: Estimate):
        """Eq. (20) at ``t``: the plan's coefficients and decay rates. Without
        ``u_limit``: K. With it: per member the fastest of ``K * SLOWER`` whose nominal
        input (the flat map of the plan, eq. (14)) stays within ``|u_i| <= u_limit_i`` at
        CHECKS points over 4 / K s; the slowest where none does."""
        if self.u_limit is None:
            return self._fit(t, x, w), self.K, self._powK
        done = None
        for scale in self.SLOWER:
            K = self.K * scale
            powK = neg_powers(K, self.rmax)
            a = self._fit(t, x, w, powK)
            dc = derivative_table(a, self.rmax)
            worst = 0.0
            for s in np.linspace(0.0, 4.0 / float(np.min(K)), self.CHECKS):
                u = self._input(t + s, w, dc, t, a, K, powK)
                worst = np.maximum(worst, np.max(np.abs(u) / self.u_limit, axis=-1))
            ok = np.asarray(worst <= 1.0)
            if done is None:
                a_s, K_s, P_s, done = a, np.broadcast_to(K, a.shape[:-1]), powK, ok
            else:
                take = ~done
                a_s = np.where(take[..., None, None], a, a_s)
                K_s = np.where(take[..., None], K, K_s)
                P_s = np.where(take[..., None, None], powK, P_s)
                done = done | ok
            if np.all(done):
                break
        return a_s, K_s, P_s

    # ---- Controller interface ------------------------------------------------------------
    def reset(self, t, y, est):
        """First plan from the initial state, at rest (input zero); not an event."""
        y = np.asarray(y, float)
        x = self.state_from(y, est)
        batch = np.shape(x)[:-1]
        self.u_prev = np.zeros(batch + (len(self.nominal.inputs),))  # at rest before the start
        use = self.use
        if isinstance(use, str):
            self.latched = est if use == "events" else zero_estimate(est)
        else:
            self.latched = est.where(use_mask(use, "events"), zero_estimate(est))
        self.coeffs, self.Kn, self._powKn = self._replan(t, x, self._estimate(est))
        self._dc = derivative_table(self.coeffs, self.rmax)
        self.t_e = t if not batch else np.full(batch, float(t))
        self.deviation = 0.0 if not batch else np.zeros(batch)

    def step(self, t, y, est):
        """Eqs. (19)-(20) at ``t`` (s) for measurements ``y`` (..., p): ``u`` (..., m) and
        whether (each member) replanned. Nothing changes if it raises."""
        x = self.state_from(np.asarray(y, float), est)
        plan = self._planned(t, 0)[..., 0]
        meas = stack_last(*(ys[..., 0] for ys in self.nominal.flat_outputs(x, est)))
        d = meas - plan
        if d.ndim == 1:
            deviation = float(np.sqrt(d @ d))
            event = deviation > self.eps
        else:
            deviation = np.sqrt((d[..., None, :] @ d[..., :, None])[..., 0, 0])
            event = deviation > self.eps
        if np.any(self.min_dwell > 0):  # (skipped without a dwell: the paper's numbers)
            event = event & (t - self.t_e >= self.min_dwell - 1e-9)
        latched, coeffs, dc, t_e = self.latched, self.coeffs, self._dc, self.t_e
        Kn, powKn = self.Kn, self._powKn
        if np.ndim(event) == 0:
            if event:
                if isinstance(self.use, str) and self.use == "events":
                    latched = est
                coeffs, Kn, powKn = self._replan(t, x, self._select(est, latched))
                dc, t_e = derivative_table(coeffs, self.rmax), t
        elif event.any():
            latched = est.where(event & use_mask(self.use, "events"), latched)
            new, Knew, Pnew = self._replan(t, x, self._select(est, latched))
            coeffs = np.where(event[..., None, None], new, coeffs)
            if self.u_limit is not None:
                Kn = np.where(event[..., None], Knew, Kn)
                powKn = np.where(event[..., None, None], Pnew, powKn)
            dc = derivative_table(coeffs, self.rmax)
            t_e = np.where(event, float(t), t_e)
        w = self._select(est, latched)
        u = self._input(t, w, dc, t_e, coeffs, Kn, powKn)
        self.deviation, self.latched, self.coeffs, self._dc, self.t_e = \
            deviation, latched, coeffs, dc, t_e
        self.Kn, self._powKn = Kn, powKn
        self.u_prev = u
        return ControlOutput(u, bool(event) if np.ndim(event) == 0 else event, plan=plan,
                             deviation=deviation)

    @property
    def recorded_signals(self) -> dict[str, Signals]:
        """Labels and units of what the loops record of this controller: ``plan`` (the
        flat outputs', from ``nominal.flat_signals`` where the model names them, else
        y1_r, y2_r, ...) and ``deviation`` (one column, the plan's unit if they share one)."""
        n = len(self.orders)
        sig = getattr(self.nominal, "flat_signals", None)
        if sig is None or len(sig) != n:
            sig = Signals(tuple(f"y{i + 1}" for i in range(n)), ("1",) * n)
        unit = sig.units[0] if len(set(sig.units)) == 1 else "1"
        return {"plan": Signals(tuple(f"{lab}_r" for lab in sig.labels), sig.units),
                "deviation": Signals(("deviation",), (unit,))}


def _measured_state(y, est):
    """The default ``state_from``: the measurement is the nominal state."""
    return np.asarray(y, float)
