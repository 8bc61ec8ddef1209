"""The truth side: the :class:`Plant` interface.

A plant is the truth (MuJoCo physics or an ODE side model) with its true parameters. The
nominal model (:class:`~mjdob.signals.NominalModel`, re-exported here) is what the
engineer believes: the paper's equations with nominal parameters. Observers and
controllers receive only the nominal model; only :mod:`mjdob.sim` touches a plant.
"""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

# the shared vocabulary lives in mjdob.signals; re-exported here for existing imports
from ..signals import Channel, NominalModel, Signals

__all__ = ["Channel", "NominalModel", "Plant", "Signals"]


class Plant(ABC):
    """The truth. Stepped by the simulation loop only.

    ``measure()`` returns the noiseless measurement; the loop adds seeded sensor noise.
    ``state()`` is the true state in the nominal model's order and units, for recording.
    """

    dt: float                 # physics / integration step, s
    state_signals: Signals     # columns of state(), in the nominal model's order and units
    output_signals: Signals    # columns of measure()
    input_signals: Signals     # columns of u
    controlled_signals: Signals  # columns of controlled(): what the reference is for
    channels: tuple[Channel, ...]  # where disturbances may enter
    input_low: np.ndarray      # actuator limits (-inf / inf where none)
    input_high: np.ndarray
    #: |state| beyond this (per column of state()) means the run diverged: the loop stops it
    #: as a failed run instead of recording finite but meaningless numbers. None: no bound.
    state_bound: np.ndarray | None = None

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial state of the scenario."""

    @abstractmethod
    def step(self, u: np.ndarray, d: dict[str, np.ndarray]) -> None:
        """Advance one physics step ``dt`` with input ``u`` held and disturbances ``d``.

        ``d`` maps each channel name to its value over this step (the channel's units).
        """

    @abstractmethod
    def state(self) -> np.ndarray:
        """True state in the nominal model's order and units."""

    @abstractmethod
    def measure(self) -> np.ndarray:
        """Noiseless measurement."""

    @abstractmethod
    def controlled(self) -> np.ndarray:
        """True values of the controlled outputs (the ones the reference is for)."""

    @abstractmethod
    def nominal_disturbance(self, d: dict[str, np.ndarray]) -> np.ndarray:
        """The injected disturbances expressed as the nominal model's ``w`` (its units)."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Plant time in s."""

    def extras(self) -> dict[str, float]:
        """Per-tick plant-specific values to record (e.g. touchdown flag); none by default."""
        return {}

    def extra_signals(self) -> Signals:
        return Signals((), ())

    def close(self) -> None:
        """Release resources (viewer handles, files); nothing by default."""
