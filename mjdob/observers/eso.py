"""Extended state observer, eqs. (7), (22)-(23), for extended systems in observer form.

The nominal model supplies ``extended_system(order)``: ``x_bar' = A x_bar + g(y, u)``,
``y = C x_bar``, with ``x_bar = (x, w, w', ..., w^(order-1))``. The observer is the
Luenberger observer (23): ``x_hat' = A x_hat + g(y, u) + L (y - C x_hat)`` with ``L`` placing
the poles of ``A - L C``. An unobservable extended system is refused (rank named).

Discrete form: between ticks the observer is linear in ``x_hat`` with ``u`` held and ``y``
taken at the midpoint of the last two samples, so it is advanced exactly
(``x_hat <- Phi x_hat + Gamma (g(y_m, u) + L y_m)``, ``Phi = exp((A - LC) T)``).

A leading batch axis broadcasts through the step: ``ESO.stack(observers)`` gives one
observer of B members (gains ``L`` (B, N, p), ``Phi``/``Gamma`` (B, N, N), the stacked
nominal model's ``g``), reset and updated with (B, p) measurements.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..signals import Batchable, ExtendedSystem, NominalModel, Signals, matvec  # noqa: F401
from .base import Estimate, Observer

__all__ = ["ESO", "ExtendedSystem", "build_eso"]
from .gains import place_observer


class ESO(Batchable, Observer):
    """Luenberger observer (23) of an extended system (22).

    Parameters
    ----------
    system : ExtendedSystem
        ``A`` (N, N), ``C`` (p, N), ``g``; N = n + rho * order.
    poles : sequence of N complex
        Poles of ``A - L C``, 1/s.
    x0 : (N,) array, optional
        Initial extended state estimate; zeros when omitted.

    Attributes
    ----------
    L : (N, p) array
        Observer gain (``(B, N, p)`` when stacked).
    x_hat : (..., N) array
        Extended state estimate after ``reset``.
    """

    _batched = ("sys", "L", "ALC", "x0", "Phi", "Gamma", "x_hat", "y_prev")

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

    @classmethod
    def stack(cls, objs):
        """One ESO of ``B`` members (see :class:`~mjdob.signals.Batchable`); members
        discretized for different periods (or not at all) are discretized again."""
        objs = list(objs)
        if len({o._T for o in objs}) > 1 or any("Phi" not in vars(o) for o in objs):
            objs = [o._undiscretized() for o in objs]
        return super().stack(objs)

    def _undiscretized(self) -> "ESO":
        import copy
        new = copy.copy(self)
        for name in ("Phi", "Gamma"):
            vars(new).pop(name, None)
        new._T = None
        return new

    def _discretize(self, T: float) -> None:
        # imported here, not at the top: scipy.linalg costs ~0.5 s, too much for `import mjdob`
        import scipy.linalg
        N = self.ALC.shape[-1]
        ALC = self.ALC.reshape(-1, N, N)
        Phi, Gamma = np.empty_like(ALC), np.empty_like(ALC)
        for b in range(ALC.shape[0]):  # once per member and period, not per tick
            M = np.zeros((2 * N, 2 * N))
            M[:N, :N] = ALC[b] * T
            M[:N, N:] = np.eye(N) * T
            E = scipy.linalg.expm(M)
            Phi[b], Gamma[b] = E[:N, :N], E[:N, N:]
        shape = self.ALC.shape
        self.Phi, self.Gamma, self._T = Phi.reshape(shape), Gamma.reshape(shape), T

    def reset(self, y0, u0):
        """Start at ``x0`` with the first measurement ``y0`` (..., p)."""
        y0 = np.asarray(y0, float)
        self.x_hat = np.broadcast_to(self.x0, np.broadcast_shapes(
            self.x0.shape, y0.shape[:-1] + self.x0.shape[-1:])).copy()
        self.y_prev = y0

    def update(self, y, u, dt):
        """``x_hat <- Phi x_hat + Gamma (g(y_m, u) + L y_m)`` with ``y`` (..., p) measured
        at the end of the ``dt`` s and ``u`` (..., m) held."""
        if dt != self._T:
            self._discretize(dt)
        y = np.asarray(y, float)
        y_mid = 0.5 * (self.y_prev + y)
        x_hat = matvec(self.Phi, self.x_hat) + matvec(
            self.Gamma, self.sys.g(y_mid, u) + matvec(self.L, y_mid))
        self.x_hat, self.y_prev = x_hat, y  # assigned last: a raising step changes nothing

    def estimate(self) -> Estimate:
        """``Estimate(w (..., rho), derivatives (..., rho) each, x (..., n))``."""
        s = self.sys
        xh = self.x_hat
        w = xh[..., s.n:s.n + s.rho]
        ders = tuple(xh[..., s.n + i * s.rho:s.n + (i + 1) * s.rho] for i in range(1, s.order))
        return Estimate(w=w.copy(), derivatives=tuple(d.copy() for d in ders),
                        x=xh[..., :s.n].copy())


def build_eso(spec, nominal: NominalModel) -> ESO:
    """The ESO an :class:`~mjdob.observers.spec.ObserverSpec` asks for, on the nominal
    model's ``extended_system(order)``."""
    make = getattr(nominal, "extended_system", None)
    if make is None:
        raise ConfigError(f"observer.type: 'eso' needs a nominal model in observer form; "
                          f"{type(nominal).__name__} provides no extended_system()")
    return ESO(make(spec.order), spec.poles, spec.x0)
