"""Controller interface: a controller sees time, measurements, the observer's estimate and
the nominal model (given at construction), never the plant.

Called once per controller tick by the simulation loop::

    ctrl.reset(t0, y0, est0)
    out = ctrl.step(t, y, est)        # ControlOutput(u, event)

The input ``out.u`` is held until the next tick. Event-based controllers report the
ticks at which they replanned through ``out.event``.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

# ControlOutput and ESTIMATE_USES live in mjdob.signals; re-exported here
from ..signals import ESTIMATE_USES, ControlOutput, Estimate

__all__ = ["ESTIMATE_USES", "ControlOutput", "Controller"]


class Controller(ABC):
    @abstractmethod
    def reset(self, t: float, y: np.ndarray, est: Estimate) -> None:
        """Prepare for a run starting at ``t``."""

    @abstractmethod
    def step(self, t: float, y: np.ndarray, est: Estimate) -> ControlOutput:
        """Input for the coming controller period."""
