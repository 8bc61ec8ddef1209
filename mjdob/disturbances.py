"""Disturbance signals and where they enter.

A scenario lists disturbance *terms*; each term names the plant channel it enters through
(``w`` for HVAC eq. (21), ``force`` for the AMB rotor, ``wrench`` for U-CAT) and adds its
signal to that channel. Values are in the channel's units (see the plant's ``channels``);
a scalar is broadcast over the channel's components.

Kinds: ``constant``, ``step``, ``ramp``, ``sine``, ``chirp`` (linear frequency sweep),
``pulse`` (one rectangular pulse or a train of them), ``impulse`` (a short pulse of given
area), ``white`` (seeded, held over each physics step), ``ou`` (seeded
Ornstein-Uhlenbeck, exact discretization), ``daily`` (occupancy and solar gains by time of
day), ``runup`` (a spinning unbalance whose speed ramps, frequency sweeping) and the
state-dependent ``current`` (a water-current field: its force depends on where the plant
is and how it moves; evaluated by the loop at every physics step, see docs/DRIFT.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Union

import numpy as np

from .errors import ConfigError
from .plants.base import Channel
from .validation import check_choice, check_finite, tagged_from_dict


def _vec(field: str, value, n: int) -> np.ndarray:
    arr = check_finite(field, value).reshape(-1)
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        want = "1 value" if n == 1 else f"1 or {n} values"
        raise ConfigError(f"{field}: expected {want} for this channel, got {arr.size}")
    return arr


Num = Union[float, tuple[float, ...]]


@dataclass(frozen=True)
class Constant:
    channel: str
    value: Num = 0.0

    def validate(self, where):
        check_finite(f"{where}.value", self.value)


@dataclass(frozen=True)
class Step:
    """``value`` for t >= ``time`` (zero before)."""
    channel: str
    time: float = 0.0
    value: Num = 0.0

    def validate(self, where):
        check_finite(f"{where}.value", self.value)


@dataclass(frozen=True)
class Ramp:
    """Zero before ``start``, then ``slope`` per second, held after ``stop`` if given."""
    channel: str
    start: float = 0.0
    slope: Num = 0.0
    stop: float | None = None

    def validate(self, where):
        check_finite(f"{where}.slope", self.slope)
        if self.stop is not None and self.stop < self.start:
            raise ConfigError(f"{where}.stop: must be >= start ({self.start}), got {self.stop}")


@dataclass(frozen=True)
class Sine:
    """``amplitude * sin(2 pi frequency t + phase)``; frequency in Hz, phase in rad."""
    channel: str
    amplitude: Num = 0.0
    frequency: float = 1.0
    phase: Num = 0.0

    def validate(self, where):
        check_finite(f"{where}.amplitude", self.amplitude)
        if self.frequency < 0:
            raise ConfigError(f"{where}.frequency: must be >= 0 Hz, got {self.frequency}")


@dataclass(frozen=True)
class White:
    """Zero-mean Gaussian noise of standard deviation ``std``, held over each physics step."""
    channel: str
    std: Num = 0.0

    def validate(self, where):
        if np.any(check_finite(f"{where}.std", self.std) < 0):
            raise ConfigError(f"{where}.std: must be >= 0, got {self.std}")


@dataclass(frozen=True)
class OU:
    """Ornstein-Uhlenbeck noise: stationary std ``std``, correlation time ``tau`` s."""
    channel: str
    std: Num = 0.0
    tau: float = 1.0

    def validate(self, where):
        if np.any(check_finite(f"{where}.std", self.std) < 0):
            raise ConfigError(f"{where}.std: must be >= 0, got {self.std}")
        if not self.tau > 0:
            raise ConfigError(f"{where}.tau: must be > 0 s, got {self.tau}")


@dataclass(frozen=True)
class Chirp:
    """A linear chirp: zero before ``start``, then ``amplitude * sin(phi(tau) + phase)``,
    tau = t - start, with the frequency swept from ``f0`` to ``f1`` Hz over ``duration`` s
    and held at ``f1`` after (the phase stays continuous)::

        phi(tau) = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 duration))   for tau <= duration
    """
    channel: str
    amplitude: Num = 0.0
    f0: float = 0.1
    f1: float = 1.0
    duration: float = 10.0
    start: float = 0.0
    phase: Num = 0.0

    def validate(self, where):
        check_finite(f"{where}.amplitude", self.amplitude)
        check_finite(f"{where}.phase", self.phase)
        for name in ("f0", "f1"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{where}.{name}: must be >= 0 Hz, got {getattr(self, name)}")
        if not self.duration > 0:
            raise ConfigError(f"{where}.duration: must be > 0 s, got {self.duration}")

    def signal(self, n: int, where: str):
        amp = _vec(f"{where}.amplitude", self.amplitude, n)
        ph = _vec(f"{where}.phase", self.phase, n)
        f0, f1, D = self.f0, self.f1, self.duration

        def phi(tau):
            sweep = 2 * np.pi * (f0 * tau + (f1 - f0) * tau * tau / (2 * D))
            end = 2 * np.pi * (f0 + f1) * D / 2
            return np.where(tau <= D, sweep, end + 2 * np.pi * f1 * (tau - D))

        def rate(tau):
            return 2 * np.pi * np.where(tau <= D, f0 + (f1 - f0) * tau / D, f1)

        def val(t):
            tau = t - self.start
            on = (tau >= 0)[:, None]
            return np.where(on, amp * np.sin(phi(np.maximum(tau, 0))[:, None] + ph), 0.0 * amp)

        def der(t):
            tau = t - self.start
            on = (tau >= 0)[:, None]
            arg = phi(np.maximum(tau, 0))[:, None] + ph
            return np.where(on, amp * np.cos(arg) * rate(np.maximum(tau, 0))[:, None], 0.0 * amp)

        return val, der


@dataclass(frozen=True)
class Pulse:
    """Rectangular pulses of height ``value``, ``width`` s long, the first at ``start``;
    with ``period`` a train of them (``count`` pulses, or endless when omitted). The
    derivative is zero between the edges (the edges themselves are steps)."""
    channel: str
    start: float = 0.0
    width: float = 1.0
    value: Num = 0.0
    period: float | None = None
    count: int | None = None

    def validate(self, where):
        check_finite(f"{where}.value", self.value)
        if not self.width > 0:
            raise ConfigError(f"{where}.width: must be > 0 s, got {self.width}")
        if self.period is not None and not self.period > self.width:
            raise ConfigError(f"{where}.period: must be > width ({self.width} s), got "
                              f"{self.period}")
        if self.count is not None and self.count < 1:
            raise ConfigError(f"{where}.count: must be >= 1, got {self.count}")

    def signal(self, n: int, where: str):
        v = _vec(f"{where}.value", self.value, n)
        period, width = self.period, self.width
        last = np.inf if self.count is None else self.count

        def val(t):
            tau = t - self.start
            if period is None:
                on = (tau >= 0) & (tau < width)
            else:
                k = np.floor(tau / period)
                on = (tau >= 0) & (k < last) & (tau - k * period < width)
            return np.where(on[:, None], v, 0.0 * v)

        return val, _zeros(n)


@dataclass(frozen=True)
class Impulse:
    """An impulse of ``area`` (the channel's unit times s, e.g. N s) at ``time``, delivered
    as a pulse ``width`` s long (at least one physics step, so the plant sees all of it)."""
    channel: str
    time: float = 0.0
    area: Num = 0.0
    width: float = 0.01

    def validate(self, where):
        check_finite(f"{where}.area", self.area)
        if not self.width > 0:
            raise ConfigError(f"{where}.width: must be > 0 s, got {self.width}")

    def signal(self, n: int, where: str):
        height = _vec(f"{where}.area", self.area, n) / self.width
        return Pulse(self.channel, self.time, self.width, tuple(height)).signal(n, where)


HOUR = 3600.0


@dataclass(frozen=True)
class Daily:
    """A daily heat-gain schedule, repeating every 24 h: occupancy plus solar gain, in the
    channel's units (HVAC's ``w``: K/s, a heat flow Q in W enters as Q / C1)::

        h(t)     = (clock + t / 3600) mod 24                        hour of the day
        occ(t)   = occupancy   if occupied_from <= h < occupied_to  (overnight if from > to)
        solar(t) = solar * sin(pi (h - sunrise) / (sunset - sunrise))  for sunrise <= h <= sunset
        w(t)     = occ(t) + solar(t)                                 (0 outside)

    The derivative is the solar part's (the occupancy edges are steps). Magnitudes: see
    docs/DRIFT.md (ASHRAE sensible heat per person, clear-sky window gains)."""
    channel: str
    occupancy: Num = 0.0
    occupied_from: float = 8.0   # h of the day
    occupied_to: float = 18.0    # h of the day
    solar: Num = 0.0
    sunrise: float = 6.0         # h of the day
    sunset: float = 20.0         # h of the day
    clock: float = 0.0           # h of the day at t = 0

    def validate(self, where):
        check_finite(f"{where}.occupancy", self.occupancy)
        check_finite(f"{where}.solar", self.solar)
        for name in ("occupied_from", "occupied_to", "sunrise", "sunset", "clock"):
            if not 0 <= getattr(self, name) <= 24:
                raise ConfigError(f"{where}.{name}: expected an hour of the day in 0..24, "
                                  f"got {getattr(self, name)}")
        if not self.sunrise < self.sunset:
            raise ConfigError(f"{where}.sunset: must be after sunrise ({self.sunrise} h), "
                              f"got {self.sunset}")

    def signal(self, n: int, where: str):
        occ = _vec(f"{where}.occupancy", self.occupancy, n)
        sol = _vec(f"{where}.solar", self.solar, n)
        a, b, rise, day = self.occupied_from, self.occupied_to, self.sunrise, \
            self.sunset - self.sunrise

        def hour(t):
            return np.mod(self.clock + t / HOUR, 24.0)

        def occupied(h):
            return ((a <= h) & (h < b)) if a <= b else ((h >= a) | (h < b))

        def val(t):
            h = hour(t)
            light = (h >= rise) & (h <= rise + day)
            sun = np.where(light, np.sin(np.pi * (h - rise) / day), 0.0)
            return np.where(occupied(h)[:, None], occ, 0.0 * occ) + sun[:, None] * sol

        def der(t):
            h = hour(t)
            light = (h >= rise) & (h <= rise + day)
            rate = np.where(light, np.pi / (day * HOUR) * np.cos(np.pi * (h - rise) / day), 0.0)
            return rate[:, None] * sol

        return val, der


@dataclass(frozen=True)
class RunUp:
    """The force of a mass unbalance ``mass`` (kg) at ``radius`` (m) on a rotor spun up
    from ``omega0`` to ``omega1`` rad/s, linearly over ``duration`` s from ``start``, so
    that its frequency sweeps. With omega(t) that ramp (constant before and after) and
    the spin angle ``phi(t) = integral_0^t omega``::

        phi(t) = omega0 t                                           t <= start
               = omega0 t + (omega1 - omega0) (t - start)^2 / (2 duration)    ramp
               = omega0 t + (omega1 - omega0) (t - start - duration / 2)      after

    component i of the force on the bearing (the reaction to the point mass's
    acceleration, alpha = omega' = (omega1 - omega0) / duration on the ramp, else 0)::

        F_i = mass radius (omega^2 sin(phi + phase_i) - alpha cos(phi + phase_i))

    ``phase`` 0 on a one-component channel (the AMB's x axis) is the ``amb-unbalance``
    scenario's force ``m_u e Omega^2 sin(Omega t)``; ``phase = (pi/2, 0)`` on two axes
    gives ``m_u e omega^2 (cos phi, sin phi)`` plus the tangential part."""
    channel: str
    mass: float = 0.0       # kg
    radius: float = 0.0     # m
    omega0: float = 0.0     # rad/s
    omega1: float = 0.0     # rad/s
    start: float = 0.0      # s
    duration: float = 1.0   # s
    phase: Num = 0.0        # rad

    def validate(self, where):
        check_finite(f"{where}.phase", self.phase)
        for name in ("mass", "radius", "omega0", "omega1", "start"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{where}.{name}: must be >= 0, got {getattr(self, name)}")
        if not self.duration > 0:
            raise ConfigError(f"{where}.duration: must be > 0 s, got {self.duration}")

    def max_frequency(self) -> float:
        """Highest spin frequency, Hz."""
        return max(self.omega0, self.omega1) / (2 * np.pi)

    def speed(self, t):
        """omega(t), rad/s, and alpha(t) = omega'(t), rad/s^2 (arrays like ``t``)."""
        tau = np.clip(t - self.start, 0.0, self.duration)
        ramp = (t >= self.start) & (t < self.start + self.duration)
        slope = (self.omega1 - self.omega0) / self.duration
        return self.omega0 + slope * tau, np.where(ramp, slope, 0.0)

    def angle(self, t):
        """phi(t), rad (the closed form of the class docstring)."""
        tau = np.clip(t - self.start, 0.0, self.duration)
        after = np.maximum(t - self.start - self.duration, 0.0)
        dw = self.omega1 - self.omega0
        return self.omega0 * t + dw * tau * tau / (2 * self.duration) + dw * after

    def signal(self, n: int, where: str):
        ph = _vec(f"{where}.phase", self.phase, n)
        me = self.mass * self.radius

        def val(t):
            om, al = self.speed(t)
            arg = self.angle(t)[:, None] + ph
            return me * ((om * om)[:, None] * np.sin(arg) - al[:, None] * np.cos(arg))

        def der(t):   # d/dt with alpha constant on the ramp: 3 alpha omega sin + omega^3 cos
            om, al = self.speed(t)
            arg = self.angle(t)[:, None] + ph
            return me * ((3 * al * om)[:, None] * np.sin(arg) + (om ** 3)[:, None] * np.cos(arg))

        return val, der


@dataclass(frozen=True)
class Current:
    """A water-current field, world frame: a jet of peak speed ``speed`` (m/s) flowing
    along heading ``direction`` (rad), its axis through ``center`` (m), with a Gaussian
    profile of half width ``width`` (m) across it (None: a uniform current)::

        e = (cos direction, sin direction),  n = (-sin direction, cos direction)
        v_c(X, Y) = speed * exp(-(n . ((X, Y) - center))^2 / width^2) * e

    (divergence-free: it varies only across the flow). The force is the plant's own
    damping acting on the velocity relative to the water instead of on the velocity
    itself — for U-CAT's eq. (28), with ``(u_r, v_r) = (u, v) - R(psi)^T v_c``::

        F_body = (Xuu (u|u| - u_r|u_r|),  Yvv (v|v| - v_r|v_r|)),   Mz = 0

    rotated to the world frame (``wrench`` channel: Fx, Fy, Mz). Added-mass and Munk
    terms of the relative flow are left out (a slowly varying current: drag dominates).
    It depends on the true state, so the loop evaluates it at every physics step
    (:meth:`DisturbanceSignals.add_state`); its channel's ``d_dot`` is NaN."""
    channel: str
    speed: float = 0.0
    direction: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)
    width: float | None = None
    state_dependent: ClassVar[bool] = True

    def validate(self, where):
        if not self.speed >= 0:
            raise ConfigError(f"{where}.speed: must be >= 0 m/s, got {self.speed}")
        if self.width is not None and not self.width > 0:
            raise ConfigError(f"{where}.width: must be > 0 m (or omitted: uniform), "
                              f"got {self.width}")

    def velocity(self, X: float, Y: float) -> tuple[float, float]:
        """v_c at world position (X, Y): (vx, vy) in m/s."""
        from .plants.ucat_flow import current_velocity
        return current_velocity(self.speed, self.direction, self.center[0], self.center[1],
                                self.width or 0.0, X, Y)

    def state_value(self, plant, t: float) -> np.ndarray:
        """The wrench at the plant's current position and velocity."""
        X, Y = plant.position()
        return plant.flow_wrench(self.velocity(X, Y))


def _ou_recursion(white: np.ndarray, a: float, b: float) -> np.ndarray:
    """``out[0] = white[0]`` (the stationary start), ``out[k] = a out[k-1] + b white[k]``.

    Compiled (:mod:`mjdob.kernels.filters`); where numba cannot run, scipy's lfilter does
    the same recursion with the same two products and one sum per step (the same bits)."""
    from .kernels.jitcache import KernelUnavailable
    try:
        from .kernels.filters import first_order
        return first_order(white, a, b)
    except (ImportError, KernelUnavailable):
        pass
    from scipy.signal import lfilter  # scipy.signal is slow to import (0.9 s)
    out = np.empty_like(white)
    out[0] = white[0]
    if len(white) > 1:
        out[1:] = lfilter([b], [1.0, -a], white[1:], axis=0, zi=(a * white[0])[None, :])[0]
    return out


def _zeros(n: int):
    return lambda t: np.zeros((len(t), n))


KINDS = {"constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine, "chirp": Chirp,
         "pulse": Pulse, "impulse": Impulse, "white": White, "ou": OU, "daily": Daily,
         "runup": RunUp, "current": Current}
KIND_OF = {cls: name for name, cls in KINDS.items()}


def term_from_dict(data: dict, where: str):
    """One disturbance term from its table; ``kind`` selects the signal type."""
    return tagged_from_dict(data, where, "kind", KINDS)


def term_to_dict(term) -> dict:
    from .validation import to_plain
    return {"kind": KIND_OF[type(term)], **to_plain(term)}


class DisturbanceSignals:
    """All terms of a scenario, prepared for one run on the physics grid.

    ``value(n, t)`` gives each channel's value over physics step ``n`` (starting at ``t``);
    ``derivative(t)`` the analytic time derivative of the deterministic part (noise terms
    contribute nothing; the derivative is then not the true one and is flagged ``noisy``).
    State-dependent terms (``current``) are not in ``value`` / ``block``: the loop adds
    them at each physics step with :meth:`add_state` (``state_dependent`` says whether
    there are any), and the derivative of their channels is NaN (unknown at the tick).
    """

    def __init__(self, terms, channels: tuple[Channel, ...], horizon: float, dt: float,
                 rng: np.random.Generator):
        self.channels = {c.name: len(c.signals) for c in channels}
        self.dt = dt
        self.noisy = False
        self._det = []
        self._noise = {name: None for name in self.channels}
        self._state: list = []   # (where, first column, width, term) of state-dependent terms
        offsets = dict(zip(self.channels, np.cumsum([0, *self.channels.values()])))
        n_steps = int(round(horizon / dt)) + 2
        for i, term in enumerate(terms):
            where = f"disturbances[{i}]"
            ch = check_choice(f"{where}.channel", term.channel, self.channels)
            n = self.channels[ch]
            if isinstance(term, RunUp) and term.max_frequency() * dt >= 0.5:
                raise ConfigError(f"{where}.omega1: {term.max_frequency():.6g} Hz of spin is "
                                  f"at or above the physics step's Nyquist frequency "
                                  f"1 / (2 dt_physics) = {0.5 / dt:.6g} Hz; the force would alias")
            if getattr(term, "state_dependent", False):
                self._state.append((where, int(offsets[ch]), n, term))
            elif isinstance(term, (White, OU)):
                self.noisy = True
                samples = self._noise_samples(term, n, n_steps, dt, rng, where)
                prev = self._noise[ch]
                self._noise[ch] = samples if prev is None else prev + samples
            else:
                if isinstance(term, (Pulse, Impulse)) and term.width < dt * (1 - 1e-9):
                    raise ConfigError(f"{where}.width: a pulse shorter than the physics step "
                                      f"dt_physics = {dt} s could fall between two steps; "
                                      f"got {term.width} s")
                self._det.append((ch, self._compile(term, n, where)))
        self._values = {ch: [val for c, (val, _) in self._det if c == ch]
                        for ch in self.channels}
        self._unknown_rate = {term.channel for _, _, _, term in self._state}

    @property
    def state_dependent(self) -> bool:
        """Whether a term needs the plant's state (the loop then calls :meth:`add_state`)."""
        return bool(self._state)

    def check_plant(self, plant) -> None:
        """Refuse state-dependent terms the plant cannot evaluate (before the run)."""
        for where, _, _, term in self._state:
            want = getattr(plant, "flow_channel", None)
            if want is None or not callable(getattr(plant, "flow_wrench", None)):
                raise ConfigError(f"{where}.kind: a water current needs a plant that moves "
                                  f"in water (one with flow_wrench, e.g. ucat); the "
                                  f"{type(plant).__name__} has none")
            if term.channel != want:
                raise ConfigError(f"{where}.channel: a water current enters through "
                                  f"{want!r}, got {term.channel!r}")

    def state_terms(self) -> list[tuple[int, object]]:
        """The state-dependent terms as (first column in a disturbance row, term), in the
        order :meth:`add_state` adds them (for a compiled loop that adds them itself)."""
        return [(i, term) for _, i, _, term in self._state]

    def add_state(self, row: np.ndarray, plant, t: float) -> None:
        """Add every state-dependent term's value at the plant's current state to ``row``
        (one physics step's disturbance, channels concatenated), in place."""
        for _, i, n, term in self._state:
            row[i:i + n] += term.state_value(plant, t)

    @staticmethod
    def _noise_samples(term, n, n_steps, dt, rng, where):
        std = _vec(f"{where}.std", term.std, n)
        white = rng.standard_normal((n_steps, n))
        if isinstance(term, White):
            return white * std
        a = np.exp(-dt / term.tau)
        b = np.sqrt(1.0 - a * a)
        return _ou_recursion(white, a, b) * std

    @staticmethod
    def _compile(term, n, where):
        """(value(t), derivative(t)) of one deterministic term, for a time array ``t`` of
        shape (T,): each returns (T, n). The same expressions serve one time and a block
        of physics steps, so both give the same bits."""
        if hasattr(term, "signal"):
            return term.signal(n, where)
        if isinstance(term, Constant):
            v = _vec(f"{where}.value", term.value, n)
            return (lambda t: np.broadcast_to(v, (len(t), n))), _zeros(n)
        if isinstance(term, Step):
            v = _vec(f"{where}.value", term.value, n)
            return (lambda t: np.where((t >= term.time)[:, None], v, 0.0 * v)), _zeros(n)
        if isinstance(term, Ramp):
            s = _vec(f"{where}.slope", term.slope, n)
            stop = np.inf if term.stop is None else term.stop

            def val(t):
                return s * (np.minimum(np.maximum(t, term.start), stop) - term.start)[:, None]

            def der(t):
                return np.where(((term.start <= t) & (t < stop))[:, None], s, 0.0 * s)

            return val, der
        if isinstance(term, Sine):
            amp = _vec(f"{where}.amplitude", term.amplitude, n)
            ph = _vec(f"{where}.phase", term.phase, n)
            om = 2 * np.pi * term.frequency
            return ((lambda t: amp * np.sin((om * t)[:, None] + ph)),
                    (lambda t: amp * om * np.cos((om * t)[:, None] + ph)))
        raise ConfigError(f"{where}: unsupported disturbance term {term!r}")

    def block(self, n0: int, count: int) -> np.ndarray:
        """Disturbance over physics steps ``n0 .. n0 + count - 1`` (step n starts at
        ``t = n * dt``), channels concatenated in the plant's channel order: (count, nd)."""
        return self._eval(n0, np.arange(n0, n0 + count) * self.dt)

    def _eval(self, n0: int, t: np.ndarray) -> np.ndarray:
        # noise rows n0.. (zero beyond the prepared horizon, which no run reaches)
        count, cols = len(t), []
        for ch, k in self.channels.items():
            acc = np.zeros((count, k))
            noise = self._noise[ch]
            if noise is not None:
                part = noise[n0:n0 + count]
                acc[:len(part)] += part
            for val in self._values[ch]:
                acc += val(t)
            cols.append(acc)
        return np.concatenate(cols, axis=1) if cols else np.zeros((count, 0))

    def derivative_block(self, t: np.ndarray) -> np.ndarray:
        """Analytic time derivative of the deterministic terms at times ``t``: (T, nd)."""
        t = np.asarray(t, float).reshape(-1)
        out = {ch: np.zeros((len(t), k)) for ch, k in self.channels.items()}
        for ch, (_, der) in self._det:
            out[ch] = out[ch] + der(t)
        for ch in self._unknown_rate:
            out[ch] = np.full_like(out[ch], np.nan)
        return np.concatenate(list(out.values()), axis=1) if out else np.zeros((len(t), 0))

    def split(self, row: np.ndarray) -> dict[str, np.ndarray]:
        """One row of :meth:`block` as the ``{channel: value}`` mapping ``Plant.step`` takes."""
        out, i = {}, 0
        for ch, k in self.channels.items():
            out[ch] = row[i:i + k]
            i += k
        return out

    def value(self, n: int, t: float) -> dict[str, np.ndarray]:
        """Each channel's value over physics step ``n``, deterministic terms at ``t``."""
        return self.split(self._eval(n, np.array([float(t)]))[0])

    def derivative(self, t: float) -> dict[str, np.ndarray]:
        return self.split(self.derivative_block(np.array([t]))[0])
