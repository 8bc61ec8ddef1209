"""Reference trajectories r(t) with their time derivatives, for eqs. (18)-(20).

A reference is a callable ``r.derivatives(t, order)`` returning an array of shape
``(order + 1, m)``: row i is the i-th time derivative of the m reference signals.
References are built from their parameters alone (``build(params) -> Reference``); the
plant modules register which ones a plant can track.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from math import factorial

import numpy as np

from .errors import ConfigError


class Reference(ABC):
    @abstractmethod
    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Rows r, r', ..., r^(order) at time ``t``; shape (order + 1, m)."""

    def __call__(self, t: float) -> np.ndarray:
        return self.derivatives(t, 0)[0]


def quintic_coefficients(y0: float, y1: float, duration: float) -> np.ndarray:
    """Coefficients c0..c5 of the rest-to-rest quintic from y0 to y1 in ``duration`` s."""
    d = y1 - y0
    T = duration
    return np.array([y0, 0.0, 0.0, 10 * d / T**3, -15 * d / T**4, 6 * d / T**5])


def derivative_coefficients(coeffs, order: int) -> list[list[float]]:
    """Coefficients (lowest power first) of p, p', ..., p^(order) for p = sum c_j s^j."""
    n = len(coeffs)
    return [[float(coeffs[j]) * factorial(j) / factorial(j - i) for j in range(i, n)]
            for i in range(order + 1)]


def _horner(c: list[float], s: float) -> float:
    acc = 0.0
    for cj in reversed(c):
        acc = acc * s + cj
    return acc


def polynomial_derivatives(coeffs, s: float, order: int) -> np.ndarray:
    """Values of p, p', ..., p^(order) of sum c_j s^j at ``s``."""
    return np.array([_horner(c, s) for c in derivative_coefficients(coeffs, order)])


@dataclass(frozen=True)
class Quintic(Reference):
    """Rest-to-rest quintic from ``start`` to ``end`` over [0, duration], then constant."""

    start: float
    end: float
    duration: float

    def __post_init__(self):
        c = quintic_coefficients(self.start, self.end, self.duration)
        object.__setattr__(self, "_dc", derivative_coefficients(c, 5))

    def derivatives(self, t: float, order: int) -> np.ndarray:
        out = np.zeros((order + 1, 1))
        if t >= self.duration:
            out[0, 0] = self.end
            return out
        s = max(t, 0.0)
        for i in range(min(order, 5) + 1):
            out[i, 0] = _horner(self._dc[i], s)
        return out


@dataclass(frozen=True)
class Constant(Reference):
    value: tuple[float, ...]

    def derivatives(self, t: float, order: int) -> np.ndarray:
        out = np.zeros((order + 1, len(self.value)))
        out[0] = self.value
        return out


@dataclass(frozen=True)
class Stack(Reference):
    """Several references side by side (columns concatenated)."""

    parts: tuple[Reference, ...]

    def derivatives(self, t: float, order: int) -> np.ndarray:
        return np.hstack([p.derivatives(t, order) for p in self.parts])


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
    with analytic derivatives (rows r, r', ..)."""

    def __init__(self, p: CircleParams):
        self.p = p
        self.psi = Quintic(p.psi_start, p.psi_end, p.psi_duration)

    def derivatives(self, t: float, order: int) -> np.ndarray:
        p = self.p
        out = np.empty((order + 1, 3))
        th = p.phase + p.omega * t
        for k in range(order + 1):
            # d^k/dt^k cos(th) = omega^k cos(th + k pi/2)
            a = p.radius * p.omega**k
            out[k, 0] = a * math.cos(th + k * math.pi / 2)
            out[k, 1] = a * math.sin(th + k * math.pi / 2)
        out[0, 0] += p.center[0]
        out[0, 1] += p.center[1]
        out[:, 2] = self.psi.derivatives(t, order)[:, 0]
        return out
