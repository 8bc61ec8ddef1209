"""Controllers: feedback-linearization flatness control (eq. (18)) and event-based
flatness control (eqs. (19)-(20))."""
from .base import ControlOutput, Controller
from .flatness import FeedbackLinearization

__all__ = ["ControlOutput", "Controller", "FeedbackLinearization"]
