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
from dataclasses import dataclass

import numpy as np

from ..observers.base import Estimate

#: how a controller uses the disturbance estimate (paper Sec. 3 and Table 5)
ESTIMATE_USES = ("none", "continuous", "events")


@dataclass(frozen=True)
class ControlOutput:
    u: np.ndarray
    event: bool = False


class Controller(ABC):
    @abstractmethod
    def reset(self, t: float, y: np.ndarray, est: Estimate) -> None:
        """Prepare for a run starting at ``t``."""

    @abstractmethod
    def step(self, t: float, y: np.ndarray, est: Estimate) -> ControlOutput:
        """Input for the coming controller period."""
