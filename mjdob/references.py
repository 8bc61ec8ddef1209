"""Reference trajectories r(t) with their time derivatives, for eqs. (18)-(20).

A reference is a callable ``r.derivatives(t, order)`` returning an array of shape
``(order + 1, m)``: row i is the i-th time derivative of the m reference signals.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from math import factorial

import numpy as np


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
