"""Feedback-linearization flatness control, eq. (18), with or without the disturbance
estimate (Sec. 3.1).

The nominal model supplies the flatness maps:

``flat_outputs(x, est) -> list`` of arrays, one per flat output i: ``(y_i, y_i', ...,
y_i^(r_i - 1))`` computed from the state (and the estimate, relations (16));
``flat_input(x, v, est) -> u``: the input giving ``y_i^(r_i) = v_i`` (relations (14)/(17)).

``v_i = r_i^(r_i) - sum_j q_ij (y_i^(j) - r_i^(j))`` (eq. (18)), with ``q_i`` the
coefficients of the desired error polynomial of output i.

Batches: every controller here takes ``(B, p)`` measurements and a batched estimate as
well as one run's ``(p,)``; ``type(ctrl).stack(controllers)`` makes one controller of B
members whose gains, estimate use, guard thresholds, nominal parameters and references
differ (:class:`~mjdob.signals.Batchable`).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import ConfigError, PlantFailure
from ..signals import ESTIMATE_USES, Batchable, ControlOutput, Estimate, col, stack_last
from .base import Controller


def zero_estimate(est: Estimate) -> Estimate:
    """The same shape of estimate with every value zero: what 'no estimate' means."""
    return Estimate(w=np.zeros_like(est.w), derivatives=tuple(np.zeros_like(d)
                    for d in est.derivatives), x=est.x)


def use_mask(use, mode: str):
    """Per member: whether estimate use ``use`` (a str, or a (B,) array of them) is
    ``mode``; a plain bool for a single controller."""
    if isinstance(use, str):
        return use == mode
    return np.asarray(use) == mode


def gains_from_poles(field: str, poles) -> np.ndarray:
    """q_0..q_{r-1} of eq. (18) from the desired error poles (prod (s - p) = s^r + ...)."""
    from ..observers.gains import char_poly, check_poles
    p = check_poles(field, poles)
    return char_poly(p)[1:][::-1]


class FeedbackLinearization(Batchable, Controller):
    """Eq. (18) on each flat output; ``gains[i] = (q_i0, ..., q_i,r_i-1)``.

    Parameters
    ----------
    nominal : NominalModel
        Supplies ``flat_outputs`` and ``flat_input``.
    reference : Reference
        ``derivatives(t, order)`` of the flat outputs' references.
    gains : list of (r_i,) arrays
        Error-polynomial coefficients per output (``(B, r_i)`` when stacked).
    use_estimate : {"none", "continuous"}
        Whether ``est`` enters the flatness maps (a (B,) array of them when stacked).
    state_from : callable ``(y (..., p), est) -> x (..., n)``
        The nominal state from the measurement (shared by a batch).
    """

    _batched = ("nominal", "reference", "gains", "use")

    def __init__(self, nominal, reference, gains: list, use_estimate: str,
                 state_from: Callable[[np.ndarray, Estimate], np.ndarray]):
        if use_estimate not in ("none", "continuous"):
            raise ConfigError(f"controller.use_estimate: allowed for feedback linearization: "
                              f"none, continuous; got {use_estimate!r}"
                              + (" (events is for the event-based controller)"
                                 if use_estimate in ESTIMATE_USES else ""))
        self.nominal, self.reference = nominal, reference
        self.gains = [np.asarray(q, float) for q in gains]
        self.orders = [len(q) for q in self.gains]
        self.use = use_estimate
        self.state_from = state_from

    def reset(self, t, y, est):
        pass

    def _estimate(self, est: Estimate) -> Estimate:
        keep = use_mask(self.use, "continuous")
        if keep is True or keep is False:
            return est if keep else zero_estimate(est)
        return est.where(keep, zero_estimate(est))

    def step(self, t, y, est):
        """Eq. (18) at time ``t`` (s) for measurements ``y`` (..., p): ``u`` (..., m)."""
        w = self._estimate(est)
        x = self.state_from(np.asarray(y, float), est)
        ys = self.nominal.flat_outputs(x, w)
        R = self.reference.derivatives(t, max(self.orders))
        if np.ndim(x) == 1 and R.ndim == 2:
            v = np.empty(len(self.gains))
            for i, (q, r) in enumerate(zip(self.gains, self.orders)):
                v[i] = R[r, i] - np.dot(q, ys[i][:r] - R[:r, i])
        else:
            v = stack_last(*(R[..., r, i] - _dot(q, ys[i][..., :r] - R[..., :r, i])
                             for i, (q, r) in enumerate(zip(self.gains, self.orders))))
        return ControlOutput(self.flat_input(x, v, w))

    def flat_input(self, x, v, est: Estimate):
        """The input of the flatness map (the nominal model's; a plant's own controller may
        pass design settings of the map)."""
        return self.nominal.flat_input(x, v, est)


def _dot(q: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Per member ``q . e`` over the last axis (q (..., r), e (..., r) -> (...)); through
    matmul, which gives each member the very number ``np.dot`` gives it alone."""
    return (np.asarray(q)[..., None, :] @ e[..., :, None])[..., 0, 0]


class GuardedFlatness(Batchable, Controller):
    """A controller behind a singularity guard on one measured component ``y[index]``.

    Flatness maps that divide by a state (AMB's (25) divides by x4) blow up where it
    crosses zero. The guard fails the run with a :class:`~mjdob.errors.PlantFailure` (a
    recorded failure, not inf/NaN inputs) once ``y[index]`` leaves its initial sign or
    comes within ``threshold`` of zero. The sign is part of the test because the
    component may cross zero between two samples, which a band ``|y| < threshold`` alone
    could miss.

    In a batch the guard is per member: the members that reach the singularity are named
    in a :class:`GuardFailure` (raised before the inner controller runs, so nothing has
    changed) and the caller goes on without them.

    Parameters
    ----------
    inner : Controller
        The guarded controller (e.g. :class:`FeedbackLinearization`).
    index : int
        Which measured component is guarded.
    threshold : float
        Smallest allowed magnitude, in the component's unit ((B,) when stacked).
    label, unit : str
        Name and unit of the component, for the failure text (``label_min`` names the
        threshold).
    who : str
        What fails, for the failure text (e.g. ``"controller (25)"``).
    """

    _batched = ("inner", "threshold", "sign")

    def __init__(self, inner: Controller, index: int, threshold: float, label: str = "y",
                 unit: str = "", who: str = "controller"):
        if not threshold > 0:
            raise ConfigError(f"controller.{label}_min: must be > 0 {unit}, got {threshold}")
        self.inner, self.index, self.threshold = inner, int(index), float(threshold)
        self.label, self.unit, self.who = label, unit, who

    def reset(self, t, y, est):
        v = col(np.asarray(y), self.index)
        self.sign = (1.0 if v >= 0 else -1.0) if np.ndim(v) == 0 else np.where(v >= 0, 1.0,
                                                                                   -1.0)
        self.inner.reset(t, y, est)

    def _message(self, v, threshold, t) -> str:
        lab, unit = self.label, self.unit
        return (f"{self.who}: {lab} = {v:.3g} {unit} at t = {t:.6g} s has "
                f"reached the singularity {lab} = 0 (|{lab}| < {lab}_min = "
                f"{threshold} {unit} or sign change since the start)")

    def step(self, t, y, est):
        v = col(np.asarray(y), self.index)
        if np.ndim(v) == 0:
            if self.sign * v < self.threshold:
                raise PlantFailure(self._message(v, self.threshold, t))
            return self.inner.step(t, y, est)
        bad = self.sign * v < self.threshold
        if bad.any():
            idx = np.flatnonzero(bad)
            th = np.broadcast_to(self.threshold, bad.shape)
            raise GuardFailure(idx, [self._message(v[b], float(th[b]), t) for b in idx])
        return self.inner.step(t, y, est)


class GuardFailure(PlantFailure):
    """Members of a batch that reached a controller's singularity: ``members`` (indices
    into the batch) and one failure text each, ``messages`` (as the single run words it)."""

    def __init__(self, members, messages):
        super().__init__("; ".join(messages))
        self.members = np.asarray(members, dtype=int)
        self.messages = list(messages)
