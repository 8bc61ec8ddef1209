"""Disturbance signals and where they enter.

A scenario lists disturbance *terms*; each term names the plant channel it enters through
(``w`` for HVAC eq. (21), ``force`` for the AMB rotor, ``wrench`` for U-CAT) and adds its
signal to that channel. Values are in the channel's units (see the plant's ``channels``);
a scalar is broadcast over the channel's components.

Kinds: ``constant``, ``step``, ``ramp``, ``sine``, ``white`` (seeded, held over each
physics step), ``ou`` (seeded Ornstein-Uhlenbeck, exact discretization).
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


KINDS = {"constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine, "white": White,
         "ou": OU}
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
