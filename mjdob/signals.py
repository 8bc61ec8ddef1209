"""The neutral vocabulary both sides of the boundary share.

The plant side (``mjdob.plants``) and the belief side (``mjdob.observers``,
``mjdob.controllers``, ``mjdob.references``) import these types from here and never from
each other: labelled signal columns, disturbance channels, the nominal-model interface,
the observer-form extended system an ESO needs, and what observers and controllers hand
on (:class:`Estimate`, :class:`ControlOutput`). This module imports only numpy.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable

import numpy as np

#: how a controller uses the disturbance estimate (paper Sec. 3 and Table 5)
ESTIMATE_USES = ("none", "continuous", "events")


@dataclass(frozen=True)
class Signals:
    """Labels and units of the columns of one recorded array."""

    labels: tuple[str, ...]
    units: tuple[str, ...]

    def __post_init__(self):
        if len(self.labels) != len(self.units):
            raise ValueError("Signals: labels and units differ in length")

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class Channel:
    """Where a disturbance enters the plant, e.g. ``wrench`` (Fx, Fy, Mz) in N and N m."""

    name: str
    signals: Signals


class NominalModel(ABC):
    """The paper's equations with nominal parameters: ``x' = f(x) + g1(x) u + g2 w``, eq. (1).

    Subclasses give ``dynamics``; disturbance-affine models with constant ``g2`` also set
    :attr:`g2` (n x rho), which the generalized BDO (4) needs. A nominal model is built
    from the nominal parameters alone (``PlantKind.nominal(params)``): it is all that
    observers and controllers know about the plant.
    """

    state: Signals
    inputs: Signals
    disturbance: Signals
    g2: np.ndarray | None = None

    @abstractmethod
    def dynamics(self, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Right-hand side ``x'`` of the nominal model for state, input and disturbance."""


@dataclass(frozen=True)
class ExtendedSystem:
    """A nominal model in observer form, for the ESO (eqs. (7), (22)).

    ``x_bar' = A x_bar + g(y, u)``, ``y = C x_bar``; ``n`` states then ``rho*order``
    disturbance states (w, then w', ...).
    """

    A: np.ndarray
    C: np.ndarray
    g: Callable[[np.ndarray, np.ndarray], np.ndarray]
    n: int
    rho: int
    order: int
    signals: Signals


@dataclass(frozen=True)
class Estimate:
    """What an observer tells the controller.

    ``w`` holds the disturbance estimates, ``derivatives[i]`` the estimate of the (i+1)-th
    time derivative of ``w`` (empty for order 1), ``x`` the state estimate (``None`` when the
    observer does not estimate the state).
    """

    w: np.ndarray
    derivatives: tuple[np.ndarray, ...] = ()
    x: np.ndarray | None = None

    def flat(self) -> np.ndarray:
        """w, w', ..., concatenated: what is recorded as ``w_hat``."""
        return np.concatenate([self.w, *self.derivatives])


@dataclass(frozen=True)
class NoEstimate:
    """Placeholder used when no observer runs: the controller gets zeros and no state."""

    w: np.ndarray
    derivatives: tuple[np.ndarray, ...] = ()
    x: np.ndarray | None = None

    def flat(self) -> np.ndarray:
        return np.zeros(0)


@dataclass(frozen=True)
class ControlOutput:
    """A controller's answer for one tick: the input to hold and whether it replanned."""

    u: np.ndarray
    event: bool = False
