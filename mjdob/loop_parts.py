"""What both closed loops (the generic loop of :mod:`mjdob.sim`, the lockstep batch loop
and the compiled kernels' driver) share: the :class:`Parts` of a run, the recorded
signals, the checks of a tick (noise size, state bound) and the observer's tick.

A module of its own so that the loops import it, not each other."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .disturbances import DisturbanceSignals
from .errors import PlantFailure
from .observers.base import NoEstimate, Observer
from .plants.base import NominalModel, Plant, Signals
from .results import Result
from .scenario import Scenario

Progress = Callable[[int, int], None]


@dataclass
class Parts:
    """Everything one run needs, built from a scenario."""

    plant: Plant
    nominal: NominalModel
    observer: Observer | None
    controller: Any
    reference: Any
    disturbances: DisturbanceSignals
    noise_rng: np.random.Generator
    sensor: Any = None     # mjdob.sensors.Sensor, None for the ideal sensor
    actuator: Any = None   # mjdob.actuators.Actuator, None for the ideal actuator
    #: drift and state-dependent disturbances, applied by the loop (mjdob.drift); or None
    live: Any = None


def signals_of(parts: Parts, scenario: Scenario) -> dict[str, Signals]:
    plant, obs = parts.plant, parts.observer
    d_labels, d_units = [], []
    for ch in plant.channels:
        d_labels += list(ch.signals.labels)
        d_units += list(ch.signals.units)
    d_sig = Signals(tuple(d_labels), tuple(d_units))
    dd = Signals(tuple(f"d({lab})/dt" for lab in d_labels), tuple(f"{u}/s" for u in d_units))
    sig = {
        "t": Signals(("t",), ("s",)), "x": plant.state_signals, "y": plant.output_signals,
        "u": plant.input_signals, "saturated": plant.input_signals, "d": d_sig, "d_dot": dd,
        "w": parts.nominal.disturbance,
        "w_hat": obs.signals if obs is not None else Signals((), ()),
        "x_hat": obs.state_signals if obs is not None else Signals((), ()),
        "z": plant.controlled_signals, "y_ref": plant.controlled_signals,
        "event": Signals(("event",), ("1",)), "extra": plant.extra_signals(),
        **({"u_cmd": plant.input_signals} if parts.actuator is not None else {}),
        **recorded_signals(parts.controller),
    }
    if parts.live is not None:   # theta: the drifting true parameters
        sig.update(parts.live.signals())
    return sig


def recorded_signals(controller) -> dict[str, Signals]:
    """``plan`` and ``deviation`` of an event-based controller (its ``recorded_signals``,
    eqs. (19)-(20)); none for any other controller."""
    return dict(getattr(controller, "recorded_signals", None) or {})


def finish(res: Result, parts: Parts) -> Result:
    """Drop ``y`` when it is the true state itself (full state measured, no noise)."""
    if parts.plant.output_signals == parts.plant.state_signals and "y" in res.arrays \
            and np.array_equal(res.arrays["y"], res.arrays["x"]):
        res.alias("y", "x")
    return res


def check_noise(noise: np.ndarray, plant: Plant) -> None:
    p = len(plant.output_signals)
    if noise.size not in (0, 1, p):
        from .errors import ConfigError
        labels = ", ".join(plant.output_signals.labels)
        allowed = (f"0 or 1 standard deviation (for the one output {labels})" if p == 1
                   else f"0, 1 or {p} standard deviations (one for all outputs, or one per "
                        f"output {labels})")
        raise ConfigError(f"noise: expected {allowed}, got {noise.size}")


def check_state(x: np.ndarray, plant: Plant, t: float) -> None:
    """Stop a run whose state is not finite or beyond the plant's validity bound."""
    if not math.isfinite(float(x.sum())):
        raise PlantFailure(f"plant state is not finite at t = {t:.6g} s")
    bound = plant.state_bound
    if bound is not None and (np.abs(x) > bound).any():
        i = int(np.argmax(np.abs(x) / bound))
        sig = plant.state_signals
        raise PlantFailure(f"diverged: |{sig.labels[i]}| = {abs(x[i]):.4g} {sig.units[i]} "
                           f"exceeds the plant's validity bound {bound[i]:.4g} at t = {t:.6g} s")


def observe(obs: Observer | None, k: int, y, u, T: float, rho: int):
    if obs is None:
        return NoEstimate(np.zeros(rho))
    if k == 0:
        obs.reset(y, u)
    else:
        obs.update(y, u, T)
    return obs.estimate()
