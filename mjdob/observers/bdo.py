"""Generalized basic disturbance observer, eq. (4) (k = 1 is eq. (2)), for constant ``g2``.

Observer states z_0..z_{k-1} (rho each); estimates ``hat(w^(i)) = z_i + p_i(x)`` with
``p_i(x) = L_i x`` and constant ``L_i = dp_i/dx`` (eq. (5)) chosen from desired poles of the
error system (6) (:func:`~mjdob.observers.gains.bdo_gains`).

Needs the full state measured (``y = x``) and the input, as the paper says.

Discrete form used at each controller tick (u held over the period T)::

    z_i <- z_i + T * ( -L_i [F + g2 w0_hat] + w_{i+1}_hat )      (last chain: no w_{i+1})
    F    = (f(x_{k-1}) + g1 u + f(x_k) + g1 u) / 2                  trapezoid on the drift

so that ``w0_hat`` moves by ``L_0 (x_k - x_{k-1} - T (F + g2 w0_hat))`` — the part of the
measured state increment the nominal model does not explain.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..signals import NominalModel, Signals
from .base import Estimate, Observer
from .gains import bdo_error_matrix, bdo_gains


class BDO(Observer):
    def __init__(self, nominal: NominalModel, poles, order: int, x0=None):
        if nominal.g2 is None:
            raise ConfigError("observer.type: 'bdo' needs a nominal model with constant g2 "
                              f"(disturbance entering linearly); {type(nominal).__name__} has none")
        if len(poles) != order:
            raise ConfigError(f"observer.poles: order {order} needs {order} poles, "
                              f"got {len(poles)} ({list(poles)})")
        self.nominal = nominal
        self.g2 = np.asarray(nominal.g2, float)
        self.n, self.rho = self.g2.shape
        self.k = order
        self.L = bdo_gains(self.g2, poles)
        self.error_matrix = bdo_error_matrix(self.L, self.g2)
        self.x0 = np.zeros(self.rho * order) if x0 is None else np.asarray(x0, float)
        if self.x0.size != self.rho * order:
            raise ConfigError(f"observer.x0: expected {self.rho * order} initial estimates "
                              f"(w, w', ... per channel), got {self.x0.size}")
        labels, units = [], []
        d = nominal.disturbance
        for i in range(order):
            suffix = "" if i == 0 else "'" * i
            labels += [f"{lab}_hat{suffix}" for lab in d.labels]
            units += [u if i == 0 else f"{u}/s^{i}" if i > 1 else f"{u}/s" for u in d.units]
        self.signals = Signals(tuple(labels), tuple(units))

    def _drift(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.nominal.dynamics(x, u, np.zeros(self.rho))

    def reset(self, y0, u0):
        y0 = np.asarray(y0, float)
        if y0.size != self.n:
            raise ConfigError(f"observer.type: 'bdo' needs the full state measured ({self.n} "
                              f"values), but the plant measures {y0.size}")
        w0 = self.x0.reshape(self.k, self.rho)
        # hat(w^(i)) = z_i + L_i x  =>  z_i = hat(w^(i)) - L_i x
        self.z = np.array([w0[i] - self.L[i] @ y0 for i in range(self.k)])
        self.x_prev = y0.copy()
        self.w_hat = w0.copy()

    def update(self, y, u, dt):
        x = np.asarray(y, float)
        F = 0.5 * (self._drift(self.x_prev, u) + self._drift(x, u))
        innov = F + self.g2 @ self.w_hat[0]
        z = self.z.copy()
        for i in range(self.k):
            dz = -self.L[i] @ innov
            if i + 1 < self.k:
                dz = dz + self.w_hat[i + 1]
            z[i] = self.z[i] + dt * dz
        self.z = z
        self.w_hat = np.array([z[i] + self.L[i] @ x for i in range(self.k)])
        self.x_prev = x

    def estimate(self) -> Estimate:
        return Estimate(w=self.w_hat[0].copy(), derivatives=tuple(self.w_hat[1:].copy()))


def build_bdo(spec, nominal: NominalModel) -> BDO:
    """The BDO an :class:`~mjdob.observers.spec.ObserverSpec` asks for."""
    return BDO(nominal, spec.poles, spec.order, spec.x0)
