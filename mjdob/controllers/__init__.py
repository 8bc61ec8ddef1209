"""Controllers: feedback-linearization flatness control (eq. (18)), its singularity guard,
and event-based flatness control (eqs. (19)-(20)).

Generic over the nominal model: a plant module configures them in its registered builders,
``build(params, nominal, reference) -> Controller``.
"""
from .base import ControlOutput, Controller
from .event import EventFlatness
from .flatness import FeedbackLinearization, GuardedFlatness

__all__ = ["ControlOutput", "Controller", "EventFlatness", "FeedbackLinearization",
           "GuardedFlatness"]
