"""Disturbance signals and where they enter.

A scenario lists disturbance *terms*; each term names the plant channel it enters through
(``w`` for HVAC eq. (21), ``force`` for the AMB rotor, ``wrench`` for U-CAT) and adds its
signal to that channel. Values are in the channel's units (see the plant's ``channels``);
a scalar is broadcast over the channel's components.

Kinds: ``constant``, ``step``, ``ramp``, ``sine``, ``chirp`` (linear frequency sweep),
``pulse`` (one rectangular pulse or a train of them), ``impulse`` (a short pulse of given
area), ``white`` (seeded, held over each physics step), ``ou`` (seeded
Ornstein-Uhlenbeck, exact discretization).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Union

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


def _ou_recursion(white: np.ndarray, a: float, b: float) -> np.ndarray:
    """``out[0] = white[0]`` (the stationary start), ``out[k] = a out[k-1] + b white[k]``.

    scipy's lfilter runs the same recursion in C with the same two products and one sum
    per step (the same bits as the Python loop, 300x faster for a 30,000-step run)."""
    from scipy.signal import lfilter  # only when an OU term exists: scipy.signal is slow
    out = np.empty_like(white)
    out[0] = white[0]
    if len(white) > 1:
        out[1:] = lfilter([b], [1.0, -a], white[1:], axis=0, zi=(a * white[0])[None, :])[0]
    return out


def _zeros(n: int):
    return lambda t: np.zeros((len(t), n))


KINDS = {"constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine, "chirp": Chirp,
         "pulse": Pulse, "impulse": Impulse, "white": White, "ou": OU}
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
    """

    def __init__(self, terms, channels: tuple[Channel, ...], horizon: float, dt: float,
                 rng: np.random.Generator):
        self.channels = {c.name: len(c.signals) for c in channels}
        self.dt = dt
        self.noisy = False
        self._det = []
        self._noise = {name: None for name in self.channels}
        n_steps = int(round(horizon / dt)) + 2
        for i, term in enumerate(terms):
            where = f"disturbances[{i}]"
            ch = check_choice(f"{where}.channel", term.channel, self.channels)
            n = self.channels[ch]
            if isinstance(term, (White, OU)):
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
