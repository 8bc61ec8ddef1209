"""Extended state observer, eqs. (7), (22)-(23), for extended systems in observer form.

The nominal model supplies ``extended_system(order)``: ``x_bar' = A x_bar + g(y, u)``,
``y = C x_bar``, with ``x_bar = (x, w, w', ..., w^(order-1))``. The observer is the
Luenberger observer (23): ``x_hat' = A x_hat + g(y, u) + L (y - C x_hat)`` with ``L`` placing
the poles of ``A - L C``. An unobservable extended system is refused (rank named).

Discrete form: between ticks the observer is linear in ``x_hat`` with ``u`` held and ``y``
taken at the midpoint of the last two samples, so it is advanced exactly
(``x_hat <- Phi x_hat + Gamma (g(y_m, u) + L y_m)``, ``Phi = exp((A - LC) T)``).

Forms (``observer.form``, see ``docs/SAMPLING.md``):

- ``predictive`` (default, the numbers above): the continuous design ``L`` stepped exactly
  over the period with ``y`` held at the midpoint (``hold = "midpoint"``), or held by a
  zero-order (``"zoh"``: ``y_{k-1}``) or first-order hold (``"foh"``: the observer's input
  ``v = g(y, u) + L y`` linear from its value at ``y_{k-1}`` to its value at ``y_k``, which
  removes the midpoint's ``-L T^2/12 y''`` bias; for a ``g`` linear in ``y`` that is ``y``
  itself held linearly, otherwise ``g`` is interpolated, not evaluated along the line);
- ``current``: the current estimator of the sampled extended system, designed in discrete
  time. With ``Ad = e^{AT}`` and the hold matrices ``B0``, ``B1``
  (:func:`~mjdob.observers.gains.hold_matrices`)::

      x_pred = Ad x_hat + B0 g(y_{k-1}, u) [+ B1 (g(y_k, u) - g(y_{k-1}, u))  for "foh"]
      x_hat  = x_pred + Lc (y_k - C x_pred)

  the estimate at tick k uses the sample just taken. ``Lc`` places the eigenvalues of
  ``(I - Lc C) Ad`` at ``poles_z`` (or at ``exp(poles T)``); an unobservable sampled pair
  (Ad, C) is refused with a ConfigError naming T. ``hold`` is ``"zoh"`` (default) or
  ``"foh"``.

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
from .gains import (check_observable, check_poles, check_poles_z, discrete_poles,
                    hold_matrices, place_observer, place_observer_z)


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

    _batched = ("sys", "L", "ALC", "x0", "Phi", "Gamma", "B1", "Lc", "design_poles",
                "x_hat", "y_prev")
    #: attributes made by ``_discretize`` (per period)
    _discrete = ("Phi", "Gamma", "B1", "Lc")
    FORMS = {"predictive": ("midpoint", "zoh", "foh"), "current": ("zoh", "foh")}

    def __init__(self, system: ExtendedSystem, poles, x0=None, form: str = "predictive",
                 hold: str | None = None, poles_z=None):
        self.sys = system
        self.form, self.hold = _check_form(self.FORMS, form, hold)
        N = system.A.shape[-1]
        if form == "current":
            # the discrete gains are placed at the first period (T is not known here);
            # the continuous poles are only mapped, so they need not be placeable in s
            #: poles_z given (True) or continuous poles mapped by z = exp(s T) (False)
            self.design_in_z = poles_z is not None and len(poles_z) > 0
            self.design_poles = (check_poles_z("observer.poles_z", poles_z, N)
                                 if self.design_in_z else check_poles("observer.poles", poles, N))
            check_observable(system.A, system.C)   # built unstacked (stack() copies)
            self.L = np.zeros(system.A.shape[:-1] + system.C.shape[-2:-1])
        else:
            if poles_z is not None and len(poles_z):
                raise ConfigError("observer.poles_z: only the 'current' form is designed in "
                                  "discrete time; the 'predictive' form takes observer.poles")
            self.L = place_observer(system.A, system.C, poles)
        self.ALC = system.A - self.L @ system.C
        self.x0 = np.zeros(N) if x0 is None else np.asarray(x0, float)
        if self.x0.size != N:
            raise ConfigError(f"observer.x0: expected {N} values "
                              f"({', '.join(system.signals.labels)}), got {self.x0.size}")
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
        for name in self._discrete:
            vars(new).pop(name, None)
        new._T = None
        return new

    def discretize(self, T: float) -> None:
        """The matrices of its form for period T (what :meth:`update` computes on its
        first step of that period; a compiled loop asks for them before the run)."""
        if T != self._T:
            self._discretize(T)

    def _discretize(self, T: float) -> None:
        # imported here, not at the top: scipy.linalg costs ~0.5 s, too much for `import mjdob`
        import scipy.linalg
        if self.form == "current" or self.hold == "foh":
            return self._discretize_hold(T)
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

    def _discretize_hold(self, T: float) -> None:
        """Ad, B0, B1 of ``A`` (current form, then also ``Lc``) or of ``A - L C``
        (predictive with a first-order hold), per member."""
        N = self.ALC.shape[-1]
        base = self.sys.A if self.form == "current" else self.ALC
        mats = base.reshape(-1, N, N)
        Cs = np.broadcast_to(self.sys.C, base.shape[:-2] + self.sys.C.shape[-2:]).reshape(
            (-1,) + self.sys.C.shape[-2:])
        Phi, B0, B1 = (np.empty_like(mats) for _ in range(3))
        Lc = np.zeros((mats.shape[0], N, Cs.shape[-2]))
        if self.form == "current":
            dp = np.broadcast_to(self.design_poles, (mats.shape[0], N)) \
                if self.design_poles.ndim == 1 else self.design_poles
        for b in range(mats.shape[0]):
            Phi[b], B0[b], B1[b] = hold_matrices(mats[b], T)
            if self.form == "current":
                z = dp[b] if self.design_in_z else discrete_poles(dp[b], None, T, N)
                Lc[b] = place_observer_z(Phi[b], Cs[b], z, T)
        shape = base.shape
        self.Phi, self.Gamma, self.B1 = (m.reshape(shape) for m in (Phi, B0, B1))
        if self.form == "current":
            self.Lc = Lc.reshape(shape[:-1] + (Cs.shape[-2],))
        self._T = T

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
        if self.form == "current":
            g0 = self.sys.g(self.y_prev, u)
            xp = matvec(self.Phi, self.x_hat) + matvec(self.Gamma, g0)
            if self.hold == "foh":
                xp = xp + matvec(self.B1, self.sys.g(y, u) - g0)
            x_hat = xp + matvec(self.Lc, y - matvec(self.sys.C, xp))
        elif self.hold == "midpoint":
            y_mid = 0.5 * (self.y_prev + y)
            x_hat = matvec(self.Phi, self.x_hat) + matvec(
                self.Gamma, self.sys.g(y_mid, u) + matvec(self.L, y_mid))
        else:
            v0 = self.sys.g(self.y_prev, u) + matvec(self.L, self.y_prev)
            x_hat = matvec(self.Phi, self.x_hat) + matvec(self.Gamma, v0)
            if self.hold == "foh":
                x_hat = x_hat + matvec(self.B1, self.sys.g(y, u) + matvec(self.L, y) - v0)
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
    return ESO(make(spec.order), spec.poles, spec.x0, form=spec.form, hold=spec.hold,
               poles_z=spec.poles_z)


def _check_form(forms: dict, form: str, hold: str | None) -> tuple[str, str]:
    """(form, hold) checked against ``forms`` (form -> allowed holds, the first the
    default); ConfigError names the field and the allowed values."""
    if form not in forms:
        raise ConfigError(f"observer.form: unknown value {form!r}; allowed: "
                          f"{', '.join(sorted(forms))}")
    allowed = forms[form]
    if hold is None or hold == "":
        return form, allowed[0]
    if hold not in allowed:
        raise ConfigError(f"observer.hold: {hold!r} is not available with form {form!r}; "
                          f"allowed: {', '.join(allowed)}")
    return form, hold
