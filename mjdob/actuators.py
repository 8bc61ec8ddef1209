"""Actuator imperfections per input channel: range limits, rate limits and input delay.

The scenario section ``actuator`` (TOML table ``[actuator]``, ``--set actuator.high=[...]``)
is an :class:`ActuatorSpec`. Each field is empty (off), one value (every input) or one
value per input of the plant (``plant.input_signals``; sizes checked when the run is built).

The chain from the controller to the plant, each input i::

    c_k   = clip(controller output, the plant's own limits)   the COMMAND of tick k
    a_k   = clip(c_k, [low_i, high_i])                       range (tightens the plant's)
    r_k   = r_{k-1} + clip(a_k - r_{k-1}, -rate_i T, rate_i T)   rate, T = dt_control
                                                             (k = 0: r_0 = a_0, the
                                                             actuator starts at the first
                                                             command; within the rate
                                                             r_k = a_k exactly)
    u(n)  = r at physics step n - delay_i / dt_physics       delay (physics-step
                                                             resolution; before t =
                                                             delay_i: r_0)

``u(n)`` is what the plant gets at physics step n and is recorded as ``u`` (the truth; the
row of tick k holds the input of its first physics step). ``|r_k - r_{k-1}| <= rate_i T``
holds at every tick, and ``low_i <= r_k <= high_i``.

The observer and the controller get what a real controller knows: the observer is updated
with the COMMAND ``c_{k-1}`` (recorded as ``u_cmd``), as on real hardware where the
applied thrust or voltage is not measured. That is the realistic choice: the observer
does not know the delay or the limits of the actuator, so their effect reaches its
disturbance estimate as an apparent disturbance. ``saturated`` is 1 where the applied
input is limited: at the plant's limits (as before), or where range or rate limiting made
``r_k`` differ from the command or ``r_k`` sits at ``low_i`` / ``high_i``.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from .errors import ConfigError
from . import sensors
from .sensors import delay_steps, per_channel
from .validation import check_finite, show


@dataclass(frozen=True)
class ActuatorSpec:
    """Actuator limits per input (empty: off; one value: every input; else one per input).

    low, high: range of the applied input, input units; tightens the plant's own limits.
    rate: largest |du/dt|, input units per s (> 0), enforced per controller tick as
    |u_k - u_{k-1}| <= rate dt_control.
    delay: s, a whole multiple of dt_physics; the input applied at physics step n is the
    one commanded for t_n - delay.
    """

    low: tuple[float, ...] = ()     # input units
    high: tuple[float, ...] = ()    # input units
    rate: tuple[float, ...] = ()    # input units / s
    delay: tuple[float, ...] = ()   # s

    def validate(self, where):
        check_finite(f"{where}.low", self.low)
        check_finite(f"{where}.high", self.high)
        check_finite(f"{where}.rate", self.rate)
        check_finite(f"{where}.delay", self.delay)
        for i, v in enumerate(self.rate):
            if v <= 0:
                raise ConfigError(f"{where}.rate[{i}]: must be > 0 (input units per s; "
                                  f"leave the list empty for no rate limit), got {show(v)}")
        for i, v in enumerate(self.delay):
            if v < 0:
                raise ConfigError(f"{where}.delay[{i}]: must be >= 0 s, got {show(v)}")
        lo, hi = self.low or (-np.inf,), self.high or (np.inf,)
        if len(lo) == len(hi) or 1 in (len(lo), len(hi)):   # else: sizes refused at build
            lo, hi = np.broadcast_arrays(np.asarray(lo, float), np.asarray(hi, float))
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                i = int(bad[0])
                raise ConfigError(f"{where}.low: must not exceed {where}.high, got low "
                                  f"{lo[i]:.6g} > high {hi[i]:.6g} (input {i})")

    @property
    def active(self) -> bool:
        """Whether any limit or delay is on (zero delays alone are the ideal actuator)."""
        return bool(self.low or self.high or self.rate or any(self.delay))


def checked(data, dt_physics: float, where: str = "actuator") -> ActuatorSpec:
    """The scenario's ``actuator`` section validated (types, ranges, delays on the physics
    grid)."""
    return sensors.checked(data, dt_physics, where, ActuatorSpec)


# ---- the actuator's tick, written once ------------------------------------------------
# A plain function over arrays in the subset of Python that numba compiles: the Actuator
# class below calls it as it is (the generic loop), the compiled kernels its jitted
# version, so both loops run the same operations in the same order.
class ActuatorArrays(NamedTuple):
    """An actuator's numbers and state as arrays (per member, stacked, in a kernel).

    low, high: (m,) the range, the plant's own limits included; step: (m,) rate x
    dt_control (inf: no rate limit); back: (substeps, m) int64, ticks back that substep
    j of input i reads; hist: (H, m) the last H rate-limited commands; r: (m,) this
    tick's; applied: (substeps, m) what the plant gets at each substep; saturated: (m,)
    bool; delayed: (1,) bool."""

    low: np.ndarray
    high: np.ndarray
    step: np.ndarray
    back: np.ndarray
    hist: np.ndarray
    r: np.ndarray
    applied: np.ndarray
    saturated: np.ndarray
    delayed: np.ndarray


def actuator_command(low, high, step, back, hist, r, applied, saturated, delayed, k, c):
    """Tick ``k``'s command ``c`` through range, rate (from the previous r; at k = 0 the
    actuator starts at the command) and delay, into ``r``, ``applied``, ``saturated``."""
    m = c.shape[0]
    for i in range(m):
        v = min(max(c[i], low[i]), high[i])
        if k > 0:   # the rate limit; within it the command passes as it is (r + (v - r)
            dv = v - r[i]   # would differ from v in the last bit and flag it saturated)
            if dv > step[i]:
                v = r[i] + step[i]
            elif dv < -step[i]:
                v = r[i] - step[i]
        saturated[i] = (v != c[i]) or (v <= low[i]) or (v >= high[i])
        r[i] = v
    H = hist.shape[0]
    for i in range(m):
        hist[k % H, i] = r[i]
    for j in range(applied.shape[0]):
        for i in range(m):
            # before t = delay (a tick before 0): the first command
            applied[j, i] = hist[max(k - back[j, i], 0) % H, i] if delayed[0] else r[i]


class Actuator:
    """The actuator of one run (see the module docstring). Built by :func:`build_actuator`.

    The loop calls ``actuator.command(k, c_k)`` once per tick with the command, then
    ``actuator.applied(j)`` for the input of substep j; ``actuator.saturated`` flags the
    inputs limited at this tick. The arithmetic is :func:`actuator_command`; its numbers
    and state are :attr:`arrays`.
    """

    def __init__(self, spec: ActuatorSpec, labels, plant_low, plant_high, dt_physics: float,
                 dt_control: float, substeps: int):
        f = "actuator."
        m = len(labels)
        inf = np.full(m, np.inf)
        low = per_channel(spec.low, labels, f + "low") if spec.low else -inf
        high = per_channel(spec.high, labels, f + "high") if spec.high else inf
        low, high = np.maximum(low, plant_low), np.minimum(high, plant_high)
        bad = np.flatnonzero(low > high)
        if bad.size:
            i = int(bad[0])
            raise ConfigError(f"{f}low: the range of input {labels[i]} is empty once the "
                              f"plant's own limits [{plant_low[i]:.6g}, {plant_high[i]:.6g}] "
                              f"apply (low {low[i]:.6g} > high {high[i]:.6g})")
        step = per_channel(spec.rate, labels, f + "rate") * dt_control if spec.rate else inf
        delays = per_channel(spec.delay, labels, f + "delay", "delays")
        steps = np.asarray(delay_steps(f + "delay", delays, dt_physics), dtype=np.int64)
        # ticks back that substep j of input i reads: n - m = k sub + j - m lies in tick
        # k + floor((j - m) / sub), a constant for each (j, i)
        back = -((np.arange(substeps)[:, None] - steps[None, :]) // substeps)
        self.arrays = ActuatorArrays(
            low, high, np.array(step, dtype=float), back.astype(np.int64),
            np.zeros((int(back.max()) + 1, m)), np.zeros(m), np.zeros((substeps, m)),
            np.zeros(m, dtype=bool), np.array([steps.any()]))
        self.low, self.high = low, high

    @property
    def saturated(self) -> np.ndarray:
        return self.arrays.saturated

    def command(self, k: int, c: np.ndarray) -> None:
        """Tick k's command ``c`` through range, rate and delay."""
        actuator_command(*self.arrays, k, np.asarray(c, dtype=float))

    def applied(self, j: int) -> np.ndarray:
        """The input the plant gets at substep j of this tick."""
        return self.arrays.applied[j]


def build_actuator(spec: ActuatorSpec, plant, dt_physics: float, dt_control: float,
                   substeps: int) -> Actuator | None:
    """The run's :class:`Actuator`, or None for the ideal actuator (the loop then runs
    exactly as before actuators existed)."""
    if not spec.active:
        return None
    return Actuator(spec, plant.input_signals.labels, np.asarray(plant.input_low, float),
                    np.asarray(plant.input_high, float), dt_physics, dt_control, substeps)
