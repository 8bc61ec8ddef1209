"""Controllers: feedback-linearization flatness control (eq. (18)) and event-based
flatness control (eqs. (19)-(20))."""
from .base import ControlOutput, Controller
from .event import EventFlatness
from .flatness import FeedbackLinearization, GuardedFlatness

__all__ = ["ControlOutput", "Controller", "EventFlatness", "FeedbackLinearization",
           "GuardedFlatness"]
