"""Observer interface: a disturbance observer sees measurements, inputs and the nominal model.

Observers are stepped once per controller tick by the simulation loop::

    obs.reset(y0, u0)                 # at t = 0
    obs.update(y_k, u_{k-1}, dt)      # at every later tick: from t_{k-1} to t_k
    est = obs.estimate()

``update`` integrates over the last controller period with the input that was held over
it; an observer may use the previous and the new measurement.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

# Estimate and NoEstimate live in mjdob.signals (shared with controllers); re-exported here
from ..signals import Estimate, NoEstimate, Signals

__all__ = ["Estimate", "NoEstimate", "Observer"]


class Observer(ABC):
    """Base class; see the module docstring for the calling convention."""

    #: columns of Estimate.flat(), with labels and units
    signals: Signals
    #: columns of Estimate.x (empty when the observer gives no state estimate)
    state_signals: Signals = Signals((), ())

    @abstractmethod
    def reset(self, y0: np.ndarray, u0: np.ndarray) -> None:
        """Start at t = 0 from the first measurement."""

    @abstractmethod
    def update(self, y: np.ndarray, u: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` with input ``u`` held; ``y`` is the measurement at the end."""

    @abstractmethod
    def estimate(self) -> Estimate:
        """The current estimate."""
