"""Extended state observer, eqs. (7), (22)-(23), for extended systems in observer form.

The nominal model supplies ``extended_system(order)``: ``x_bar' = A x_bar + g(y, u)``,
``y = C x_bar``, with ``x_bar = (x, w, w', ..., w^(order-1))``. The observer is the
Luenberger observer (23): ``x_hat' = A x_hat + g(y, u) + L (y - C x_hat)`` with ``L`` placing
the poles of ``A - L C``. An unobservable extended system is refused (rank named).

Discrete form: between ticks the observer is linear in ``x_hat`` with ``u`` held and ``y``
taken at the midpoint of the last two samples, so it is advanced exactly
(``x_hat <- Phi x_hat + Gamma (g(y_m, u) + L y_m)``, ``Phi = exp((A - LC) T)``).
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..signals import ExtendedSystem, NominalModel, Signals  # ExtendedSystem: re-exported
from .base import Estimate, Observer

__all__ = ["ESO", "ExtendedSystem", "build_eso"]
from .gains import place_observer


class ESO(Observer):
    def __init__(self, system: ExtendedSystem, poles, x0=None):
        self.sys = system
        self.L = place_observer(system.A, system.C, poles)
        self.ALC = system.A - self.L @ system.C
        N = system.A.shape[0]
        self.x0 = np.zeros(N) if x0 is None else np.asarray(x0, float)
        if self.x0.size != N:
            raise ConfigError(f"observer.x0: expected {N} values ({', '.join(system.signals.labels)}),"
                              f" got {self.x0.size}")
        self._T = None
        n, rho, k = system.n, system.rho, system.order
        labels, units = system.signals.labels, system.signals.units
        self.signals = Signals(tuple(labels[n:n + rho * k]), tuple(units[n:n + rho * k]))
        self.state_signals = Signals(tuple(labels[:n]), tuple(units[:n]))

    def _discretize(self, T: float) -> None:
        # imported here, not at the top: scipy.linalg costs ~0.5 s, too much for `import mjdob`
        import scipy.linalg
        N = self.ALC.shape[0]
        M = np.zeros((2 * N, 2 * N))
        M[:N, :N] = self.ALC * T
        M[:N, N:] = np.eye(N) * T
        E = scipy.linalg.expm(M)
        self.Phi, self.Gamma, self._T = E[:N, :N], E[:N, N:], T

    def reset(self, y0, u0):
        self.x_hat = self.x0.copy()
        self.y_prev = np.asarray(y0, float)

    def update(self, y, u, dt):
        if dt != self._T:
            self._discretize(dt)
        y = np.asarray(y, float)
        y_mid = 0.5 * (self.y_prev + y)
        self.x_hat = self.Phi @ self.x_hat + self.Gamma @ (self.sys.g(y_mid, u) + self.L @ y_mid)
        self.y_prev = y

    def estimate(self) -> Estimate:
        s = self.sys
        xh = self.x_hat
        w = xh[s.n:s.n + s.rho]
        ders = tuple(xh[s.n + i * s.rho:s.n + (i + 1) * s.rho] for i in range(1, s.order))
        return Estimate(w=w.copy(), derivatives=tuple(d.copy() for d in ders), x=xh[:s.n].copy())


def build_eso(spec, nominal: NominalModel) -> ESO:
    """The ESO an :class:`~mjdob.observers.spec.ObserverSpec` asks for, on the nominal
    model's ``extended_system(order)``."""
    make = getattr(nominal, "extended_system", None)
    if make is None:
        raise ConfigError(f"observer.type: 'eso' needs a nominal model in observer form; "
                          f"{type(nominal).__name__} provides no extended_system()")
    return ESO(make(spec.order), spec.poles, spec.x0)
