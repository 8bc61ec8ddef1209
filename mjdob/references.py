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


def polynomial_derivatives(coeffs: np.ndarray, s: float, order: int) -> np.ndarray:
    """Values of p, p', ..., p^(order) of sum c_j s^j at ``s``."""
    out = np.zeros(order + 1)
    n = len(coeffs)
    for i in range(order + 1):
        acc = 0.0
        for j in range(i, n):
            acc += coeffs[j] * factorial(j) / factorial(j - i) * s ** (j - i)
        out[i] = acc
    return out


@dataclass(frozen=True)
class Quintic(Reference):
    """Rest-to-rest quintic from ``start`` to ``end`` over [0, duration], then constant."""

    start: float
    end: float
    duration: float

    def derivatives(self, t: float, order: int) -> np.ndarray:
        out = np.zeros((order + 1, 1))
        if t >= self.duration:
            out[0, 0] = self.end
            return out
        s = max(t, 0.0)
        c = quintic_coefficients(self.start, self.end, self.duration)
        out[:, 0] = polynomial_derivatives(c, s, order)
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
