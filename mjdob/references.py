"""Reference trajectories r(t) with their time derivatives, for eqs. (18)-(20).

A reference is a callable ``r.derivatives(t, order)`` returning an array of shape
``(order + 1, m)``: row i is the i-th time derivative of the m reference signals.
References are built from their parameters alone (``build(params) -> Reference``); the
plant modules register which ones a plant can track.

Batches: ``type(r).stack(refs)`` makes one reference of ``B`` members whose parameters
differ (arrays with a leading ``B`` axis); its ``derivatives(t, order)`` gives
``(B, order + 1, m)`` at the shared time ``t``, member b equal to what member b alone
gives.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from math import factorial
from typing import Sequence

import numpy as np

from .errors import ConfigError
from .signals import StackError, _same_type, stack_params, take_params


class Reference(ABC):
    """Base class: ``derivatives(t, order)`` and ``r(t)``; ``stack`` / ``take`` for
    batches."""

    @abstractmethod
    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Rows r, r', ..., r^(order) at time ``t``.

        Parameters
        ----------
        t : float
            Time, s (shared by every member of a batch).
        order : int
            Highest derivative.

        Returns
        -------
        (..., order + 1, m) array
            ``(order + 1, m)`` for one reference, ``(B, order + 1, m)`` for a stacked one.
        """

    def __call__(self, t: float) -> np.ndarray:
        """r(t), (..., m)."""
        return self.derivatives(t, 0)[..., 0, :]

    @classmethod
    def stack(cls, refs: Sequence["Reference"]) -> "Reference":
        """One reference of ``B`` members (see the module docstring)."""
        raise StackError(f"{cls.__name__}: no stacking")

    def take(self, idx) -> "Reference":
        """Members ``idx`` of a stacked reference (an int gives a single one)."""
        raise StackError(f"{type(self).__name__}: no stacking")


def quintic_coefficients(y0, y1, duration) -> np.ndarray:
    """Coefficients c0..c5 of the rest-to-rest quintic from y0 to y1 in ``duration`` s:
    (6,), or (..., 6) for array arguments."""
    d = y1 - y0
    T = duration
    vals = (y0, 0.0, 0.0, 10 * d / T**3, -15 * d / T**4, 6 * d / T**5)
    if np.ndim(d) == 0:
        return np.array(vals)
    return np.stack(np.broadcast_arrays(*vals), axis=-1)


def derivative_coefficients(coeffs, order: int) -> list[list]:
    """Coefficients (lowest power first) of p, p', ..., p^(order) for p = sum c_j s^j.

    ``coeffs`` is (n,) (the lists hold floats) or (..., n) (they hold (...,) arrays)."""
    c = np.asarray(coeffs, float)
    n = c.shape[-1]
    if c.ndim == 1:
        return [[float(c[j]) * factorial(j) / factorial(j - i) for j in range(i, n)]
                for i in range(order + 1)]
    return [[c[..., j] * factorial(j) / factorial(j - i) for j in range(i, n)]
            for i in range(order + 1)]


def _horner(c: list, s):
    acc = 0.0
    for cj in reversed(c):
        acc = acc * s + cj
    return acc


def polynomial_derivatives(coeffs, s, order: int) -> np.ndarray:
    """Values of p, p', ..., p^(order) of sum c_j s^j at ``s``: (order + 1,), or
    (..., order + 1) for (..., n) coefficients."""
    vals = [_horner(c, s) for c in derivative_coefficients(coeffs, order)]
    if np.ndim(coeffs) <= 1 and np.ndim(s) == 0:
        return np.array(vals)
    return np.stack(np.broadcast_arrays(*vals), axis=-1)


@dataclass(frozen=True)
class Quintic(Reference):
    """Rest-to-rest quintic from ``start`` to ``end`` over [0, duration], then constant.

    Parameters
    ----------
    start, end : float or (B,) array
        Values at t = 0 and t >= duration (the controlled signal's unit).
    duration : float or (B,) array
        Length of the move, s.
    """

    start: float
    end: float
    duration: float

    def __post_init__(self):
        c = quintic_coefficients(self.start, self.end, self.duration)
        object.__setattr__(self, "_dc", derivative_coefficients(c, 5))
        object.__setattr__(self, "_batch", np.ndim(self.start) > 0)

    def derivatives(self, t: float, order: int) -> np.ndarray:
        if self._batch:
            return self._derivatives_batch(t, order)
        out = np.zeros((order + 1, 1))
        if t >= self.duration:
            out[0, 0] = self.end
            return out
        s = max(t, 0.0)
        for i in range(min(order, 5) + 1):
            out[i, 0] = _horner(self._dc[i], s)
        return out

    def _derivatives_batch(self, t: float, order: int) -> np.ndarray:
        dur = np.asarray(self.duration)
        out = np.zeros(dur.shape + (order + 1, 1))
        past = t >= dur
        # members past the end are evaluated at their end (then replaced): no overflow
        s = np.minimum(max(t, 0.0), dur)
        for i in range(min(order, 5) + 1):
            out[..., i, 0] = np.where(past, 0.0, _horner(self._dc[i], s))
        out[..., 0, 0] = np.where(past, self.end, out[..., 0, 0])
        return out

    @classmethod
    def stack(cls, refs):
        refs = _same_type(cls, refs)
        return cls(*(np.array([getattr(r, f) for r in refs], float)
                     for f in ("start", "end", "duration")))

    def take(self, idx):
        return type(self)(*(np.asarray(getattr(self, f))[idx]
                            for f in ("start", "end", "duration")))


@dataclass(frozen=True)
class Constant(Reference):
    """Constant references ``value`` (m,), or (B, m) when stacked."""

    value: tuple[float, ...]

    def derivatives(self, t: float, order: int) -> np.ndarray:
        v = np.asarray(self.value, float)
        out = np.zeros(v.shape[:-1] + (order + 1, v.shape[-1]))
        out[..., 0, :] = v
        return out

    @classmethod
    def stack(cls, refs):
        refs = _same_type(cls, refs)
        try:
            return cls(np.array([np.asarray(r.value, float) for r in refs]))
        except ValueError:
            raise StackError("Constant: members differ in the number of signals") from None

    def take(self, idx):
        return type(self)(np.asarray(self.value, float)[idx])


@dataclass(frozen=True)
class Stack(Reference):
    """Several references side by side (columns concatenated)."""

    parts: tuple[Reference, ...]

    def derivatives(self, t: float, order: int) -> np.ndarray:
        return np.concatenate([p.derivatives(t, order) for p in self.parts], axis=-1)

    @classmethod
    def stack(cls, refs):
        refs = _same_type(cls, refs)
        if any(len(r.parts) != len(refs[0].parts) for r in refs):
            raise StackError("Stack: members differ in their number of parts")
        return cls(tuple(type(ps[0]).stack(list(ps))
                         for ps in zip(*(r.parts for r in refs))))

    def take(self, idx):
        return type(self)(tuple(p.take(idx) for p in self.parts))


def circle_rows(out, radius, omega, center, th, order: int) -> None:
    """Rows 0..order of a circle's (X, Y) at angle ``th`` into ``out[:, :2]``:
    d^k/dt^k cos(th) = omega^k cos(th + k pi/2), the centre added to row 0."""
    for k in range(order + 1):
        a = radius * omega**k
        out[k, 0] = a * math.cos(th + k * math.pi / 2)
        out[k, 1] = a * math.sin(th + k * math.pi / 2)
    out[0, 0] += center[0]
    out[0, 1] += center[1]


@dataclass(frozen=True)
class CircleParams:
    """(X, Y) on a circle of ``radius`` m about ``center`` at ``omega`` rad/s, starting at
    angle ``phase`` rad; psi a rest-to-rest quintic from ``psi_start`` to ``psi_end`` rad
    over ``psi_duration`` s, then held."""

    radius: float = 2.0
    omega: float = 0.2
    phase: float = 3 * math.pi / 4
    center: tuple[float, float] = (0.0, 0.0)
    psi_start: float = 0.0
    psi_end: float = math.pi / 2
    psi_duration: float = 10.0

    def validate(self, where):
        if self.radius < 0:
            raise ConfigError(f"{where}.radius: must be >= 0 m, got {self.radius}")
        if self.psi_duration <= 0:
            raise ConfigError(f"{where}.psi_duration: must be > 0 s, got {self.psi_duration}")
        if len(self.center) != 2:
            raise ConfigError(f"{where}.center: expected 2 values (X, Y), got {len(self.center)}")


class Circle(Reference):
    """Reference for a planar pose (X, Y, psi): a circle for (X, Y) and a quintic for psi,
    with analytic derivatives (rows r, r', ..).

    Parameters
    ----------
    p : CircleParams
        Or stacked parameters (:func:`~mjdob.signals.stack_params`): ``(B,)`` fields and
        ``center`` (B, 2).
    """

    def __init__(self, p: CircleParams):
        self.p = p
        self.psi = Quintic(p.psi_start, p.psi_end, p.psi_duration)
        self._batch = np.ndim(p.radius) > 0
        self._scale: dict[int, np.ndarray] = {}

    def _amplitude(self, k: int) -> np.ndarray:
        """radius * omega**k per member, with each member's own scalar power (as the
        single reference computes it)."""
        a = self._scale.get(k)
        if a is None:
            a = np.array([r * o**k for r, o in zip(np.asarray(self.p.radius).tolist(),
                                                    np.asarray(self.p.omega).tolist())])
            self._scale[k] = a
        return a

    def derivatives(self, t: float, order: int) -> np.ndarray:
        p = self.p
        if self._batch:
            out = np.empty(np.shape(p.radius) + (order + 1, 3))
            th = p.phase + p.omega * t
            for k in range(order + 1):
                a = self._amplitude(k)
                out[..., k, 0] = a * np.cos(th + k * math.pi / 2)
                out[..., k, 1] = a * np.sin(th + k * math.pi / 2)
            center = np.asarray(p.center)
            out[..., 0, 0] += center[..., 0]
            out[..., 0, 1] += center[..., 1]
            out[..., :, 2] = self.psi.derivatives(t, order)[..., 0]
            return out
        out = np.empty((order + 1, 3))
        circle_rows(out, p.radius, p.omega, p.center, p.phase + p.omega * t, order)
        out[:, 2] = self.psi.derivatives(t, order)[:, 0]
        return out

    @classmethod
    def stack(cls, refs):
        refs = _same_type(cls, refs)
        return cls(stack_params([r.p for r in refs]))

    def take(self, idx):
        return type(self)(take_params(self.p, idx))


def hermite_quintic(start, end, duration) -> np.ndarray:
    """Coefficients c0..c5 (lowest power first) of the quintic with value, slope and
    curvature ``start = (p, p', p'')`` at s = 0 and ``end`` at s = ``duration``."""
    a0, a1, a2 = (float(v) for v in start)
    T = float(duration)
    M = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4],
                  [6 * T, 12 * T**2, 20 * T**3]])
    rhs = np.asarray(end, float) - np.array([a0 + a1 * T + a2 * T**2 / 2, a1 + a2 * T, a2])
    return np.concatenate([[a0, a1, a2 / 2], np.linalg.solve(M, rhs)])


@dataclass(frozen=True)
class TransferParams:
    """A planned transfer onto a circle (:class:`Transfer`). ``start``: (X, Y, psi) at
    rest at t = 0 (m, m, rad). The circle: ``radius`` m about ``center``, ``omega`` rad/s
    (> 0 counter-clockwise), at angle ``join_angle`` rad when it is joined at
    t = ``duration`` s, the heading on it the radius' angle plus ``heading_offset`` rad
    (pi/2 with omega > 0: nose forward along the path). The heading turns from the start
    to the join heading over [0, ``turn_duration``]; the position moves over
    [``move_start``, ``duration``]. :func:`mjdob.plans.plan_transfer` picks them with the
    nominal model's flat map so that the nominal input stays within a fraction of the
    nominal limits."""

    start: tuple[float, float, float] = (-4.0, 4.0, 0.0)
    radius: float = 2.0
    center: tuple[float, float] = (0.0, 0.0)
    omega: float = 0.05
    join_angle: float = 3 * math.pi / 4
    heading_offset: float = math.pi / 2
    turn_duration: float = 8.0
    move_start: float = 0.0
    duration: float = 30.0

    def validate(self, where):
        if len(self.start) != 3:
            raise ConfigError(f"{where}.start: expected 3 values (X, Y, psi), got "
                              f"{len(self.start)}")
        if len(self.center) != 2:
            raise ConfigError(f"{where}.center: expected 2 values (X, Y), got {len(self.center)}")
        if not self.radius > 0:
            raise ConfigError(f"{where}.radius: must be > 0 m, got {self.radius}")
        for name in ("omega", "join_angle", "heading_offset"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"{where}.{name}: must be finite, got {getattr(self, name)}")
        if not 0 < self.turn_duration < self.duration:
            raise ConfigError(f"{where}.turn_duration: must be in (0, duration = "
                              f"{self.duration}) s, got {self.turn_duration}")
        if not 0 <= self.move_start < self.duration:
            raise ConfigError(f"{where}.move_start: must be in [0, duration = "
                              f"{self.duration}) s, got {self.move_start}")


class Transfer(Reference):
    """(X, Y, psi) from rest at ``start`` onto a circle, then along it.

    psi: a rest-to-rest quintic from the start heading to the join heading over
    [0, turn_duration], then the quintic with value, rate and curvature matched to the
    circle's at ``duration`` (rate ``omega``). X, Y: held until ``move_start``, then the
    quintic from rest to the circle's position, velocity and acceleration at
    ``duration``. Every piece matches value, first and second derivative at its ends, so
    the flat outputs' second derivatives, hence the nominal input (14), are continuous.
    After ``duration``: the circle, heading ``theta + heading_offset``.

    Parameters
    ----------
    p : TransferParams
    """

    def __init__(self, p: TransferParams):
        self.p = p
        end = self._circle(p.duration, 2)
        # the join heading's branch nearest the start heading: no extra turn
        self._wrap = -2 * math.pi * round((end[0, 2] - p.start[2]) / (2 * math.pi))
        end[0, 2] += self._wrap
        psi_j = end[0, 2]
        tb = p.duration - p.move_start
        self._pieces = [  # (t0, t1, output, coefficients)
            (0.0, p.turn_duration, 2, hermite_quintic((p.start[2], 0, 0), (psi_j, 0, 0),
                                                      p.turn_duration)),
            (p.turn_duration, p.duration, 2, hermite_quintic(
                (psi_j, 0, 0), end[:, 2], p.duration - p.turn_duration)),
            (p.move_start, p.duration, 0, hermite_quintic((p.start[0], 0, 0), end[:, 0], tb)),
            (p.move_start, p.duration, 1, hermite_quintic((p.start[1], 0, 0), end[:, 1], tb))]
        self._pieces = [(a, b, i, derivative_coefficients(c, 5)) for a, b, i, c in self._pieces]

    @property
    def wrap(self) -> float:
        """The multiple of 2 pi added to the circle's heading after the join (rad)."""
        return self._wrap

    @property
    def pieces(self) -> list:
        """The quintic pieces before the join: (t0, t1, output, derivative coefficients)."""
        return list(self._pieces)

    def _circle(self, t: float, order: int) -> np.ndarray:
        p = self.p
        th = p.join_angle + p.omega * (t - p.duration)
        out = np.zeros((order + 1, 3))
        circle_rows(out, p.radius, p.omega, p.center, th, order)
        out[0, 2] = th + p.heading_offset
        if order >= 1:
            out[1, 2] = p.omega
        return out

    def derivatives(self, t: float, order: int) -> np.ndarray:
        p = self.p
        if t >= p.duration:
            out = self._circle(t, order)
            out[0, 2] += self._wrap
            return out
        out = np.zeros((order + 1, 3))
        out[0] = p.start   # held before a piece starts
        for t0, t1, i, dc in self._pieces:
            if t0 <= t < t1:
                for k in range(min(order, 5) + 1):
                    out[k, i] = _horner(dc[k], t - t0)
            elif t >= t1 and i == 2:   # the turn done: the join heading, at rest
                out[0, i] = _horner(dc[0], t1 - t0)
        return out


# ---- planning a flyable transfer (belief side: the nominal model's flat map) ----------
def nominal_input_ratio(ref: Reference, nominal, limits, t_end: float,
                        dt: float = 0.05) -> np.ndarray:
    """max over t in [0, t_end] of |u_i(t)| / limits_i, u the nominal input along ``ref``
    through the nominal model's flat map (phi_x and phi_u, eqs. (13)-(14)) with w = 0:
    (m,)."""
    from .signals import Estimate
    ts = np.arange(0.0, t_end + dt / 2, dt)
    D = np.array([ref.derivatives(float(t), 2) for t in ts])          # (n, 3, outputs)
    zero = Estimate(w=np.zeros(len(nominal.disturbance)), derivatives=())
    x = nominal.flat_state([D[:, :2, i] for i in range(D.shape[2])], zero)
    u = nominal.flat_input(x, D[:, 2, :], zero)
    return np.max(np.abs(u) / np.asarray(limits, float), axis=0)


def tangent_angle(start, center, radius: float, omega: float) -> float:
    """The circle's angle at the point where its tangent passes through ``start`` and the
    motion (counter-clockwise for omega > 0) leads away from it: a straight approach
    joins the circle there without a turn."""
    dx, dy = start[0] - center[0], start[1] - center[1]
    d = math.hypot(dx, dy)
    if d <= radius:
        raise ConfigError(f"reference.start: inside the circle (distance {d:.3g} m <= "
                          f"radius {radius} m); no tangent point")
    return math.atan2(dy, dx) + math.copysign(math.acos(radius / d), omega)


def plan_transfer(nominal, limits, fraction: float, start, radius: float, center,
                  omegas, durations, turn_durations, t_check: float = 60.0) -> TransferParams:
    """The fastest circle speed in ``omegas``, then the earliest join in ``durations`` and
    the first turn time in ``turn_durations``, whose nominal input stays within
    ``fraction`` of ``limits`` up to ``duration + t_check`` (:func:`nominal_input_ratio`).
    The join is the tangent point seen from the start, nose forward. Raises ConfigError
    if none does."""
    for om in sorted(omegas, key=abs, reverse=True):
        th = tangent_angle(start, center, radius, om)
        for T in sorted(durations):
            for Ta in sorted(turn_durations):
                if not Ta < T:
                    continue
                p = TransferParams(tuple(start), radius, tuple(center), om, th,
                                   math.copysign(math.pi / 2, om), Ta, 0.0, T)
                if np.all(nominal_input_ratio(Transfer(p), nominal, limits, T + t_check)
                          <= fraction):
                    return p
    raise ConfigError(f"reference: no transfer among the speeds {list(omegas)} and joins "
                      f"{list(durations)} s keeps the nominal input within {fraction:.0%} "
                      "of the limits")
