"""The HVAC zone's flatness controller (18) with the design's input gain.

Feedback linearization on y = x2 (:class:`~mjdob.controllers.flatness.FeedbackLinearization`)
whose last step, (21) solved for u, divides by the input gain the DESIGN assumes:
``gain_scale cp/C1 min(Ts - x1, -min_dT)`` (``HVACModel.input_gain``; HVACFlatnessParams
gain_scale, min_dT, nominal numbers only). With the defaults 1 and 0 K the HVAC builder
makes the plain FeedbackLinearization (the paper's map; the composed loop runs only that).
"""
from __future__ import annotations

from .flatness import FeedbackLinearization


class HVACFlatness(FeedbackLinearization):
    """Feedback linearization (18) on y = x2 with the design's input gain
    (HVACFlatnessParams.gain_scale, min_dT; :meth:`HVACModel.input_gain`)."""

    _batched = FeedbackLinearization._batched + ("gain_scale", "min_dT")

    def __init__(self, nominal, reference, gains, use_estimate, state_from,
                 gain_scale=1.0, min_dT=0.0):
        super().__init__(nominal, reference, gains, use_estimate, state_from)
        self.gain_scale, self.min_dT = gain_scale, min_dT

    def flat_input(self, x, v, est):
        return self.nominal.flat_input(x, v, est, self.gain_scale, self.min_dT)
