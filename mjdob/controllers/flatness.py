"""Feedback-linearization flatness control, eq. (18), with or without the disturbance
estimate (Sec. 3.1).

The nominal model supplies the flatness maps:

``flat_outputs(x, est) -> list`` of arrays, one per flat output i: ``(y_i, y_i', ...,
y_i^(r_i - 1))`` computed from the state (and the estimate, relations (16));
``flat_input(x, v, est) -> u``: the input giving ``y_i^(r_i) = v_i`` (relations (14)/(17)).

``v_i = r_i^(r_i) - sum_j q_ij (y_i^(j) - r_i^(j))`` (eq. (18)), with ``q_i`` the
coefficients of the desired error polynomial of output i.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import ConfigError, PlantFailure
from ..signals import ESTIMATE_USES, ControlOutput, Estimate
from .base import Controller


def zero_estimate(est: Estimate) -> Estimate:
    """The same shape of estimate with every value zero: what 'no estimate' means."""
    return Estimate(w=np.zeros_like(est.w), derivatives=tuple(np.zeros_like(d)
                    for d in est.derivatives), x=est.x)


def gains_from_poles(field: str, poles) -> np.ndarray:
    """q_0..q_{r-1} of eq. (18) from the desired error poles (prod (s - p) = s^r + ...)."""
    from ..observers.gains import char_poly, check_poles
    p = check_poles(field, poles)
    return char_poly(p)[1:][::-1]


class FeedbackLinearization(Controller):
    """Eq. (18) on each flat output; ``gains[i] = (q_i0, ..., q_i,r_i-1)``."""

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

    def step(self, t, y, est):
        w = est if self.use == "continuous" else zero_estimate(est)
        x = self.state_from(np.asarray(y, float), est)
        ys = self.nominal.flat_outputs(x, w)
        R = self.reference.derivatives(t, max(self.orders))
        v = np.empty(len(self.gains))
        for i, (q, r) in enumerate(zip(self.gains, self.orders)):
            v[i] = R[r, i] - np.dot(q, ys[i][:r] - R[:r, i])
        return ControlOutput(self.nominal.flat_input(x, v, w))


class GuardedFlatness(Controller):
    """A controller behind a singularity guard on one measured component ``y[index]``.

    Flatness maps that divide by a state (AMB's (25) divides by x4) blow up where it
    crosses zero. The guard fails the run with a :class:`~mjdob.errors.PlantFailure` (a
    recorded failure, not inf/NaN inputs) once ``y[index]`` leaves its initial sign or
    comes within ``threshold`` of zero. The sign is part of the test because the
    component may cross zero between two samples, which a band ``|y| < threshold`` alone
    could miss.

    Parameters
    ----------
    inner : Controller
        The guarded controller (e.g. :class:`FeedbackLinearization`).
    index : int
        Which measured component is guarded.
    threshold : float
        Smallest allowed magnitude, in the component's unit.
    label, unit : str
        Name and unit of the component, for the failure text (``label_min`` names the
        threshold).
    who : str
        What fails, for the failure text (e.g. ``"controller (25)"``).
    """

    def __init__(self, inner: Controller, index: int, threshold: float, label: str = "y",
                 unit: str = "", who: str = "controller"):
        if not threshold > 0:
            raise ConfigError(f"controller.{label}_min: must be > 0 {unit}, got {threshold}")
        self.inner, self.index, self.threshold = inner, int(index), float(threshold)
        self.label, self.unit, self.who = label, unit, who

    def reset(self, t, y, est):
        self.sign = 1.0 if y[self.index] >= 0 else -1.0
        self.inner.reset(t, y, est)

    def step(self, t, y, est):
        v = y[self.index]
        if self.sign * v < self.threshold:
            lab, unit = self.label, self.unit
            raise PlantFailure(f"{self.who}: {lab} = {v:.3g} {unit} at t = {t:.6g} s has "
                               f"reached the singularity {lab} = 0 (|{lab}| < {lab}_min = "
                               f"{self.threshold} {unit} or sign change since the start)")
        return self.inner.step(t, y, est)
