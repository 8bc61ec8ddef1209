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

All k chains are advanced as one block-matrix step: with ``z = (z_0, ..., z_{k-1})`` and
``w_hat = (w0_hat, ..., w_{k-1}_hat)`` flattened to ``k*rho``, the gains stacked into
``L_stack = [L_0; ...; L_{k-1}]`` (k*rho, n) and ``S`` the shift matrix (identity blocks
above the diagonal, ``(S w_hat)_i = w_{i+1}_hat``, zero for the last chain)::

    z     <- z + T (-L_stack (F + g2 w0_hat) + S w_hat)
    w_hat  = z + L_stack x

Forms (``observer.form``): the above is ``predictive`` (the default; ``hold = "foh"`` is the
trapezoid drift, ``"zoh"`` takes ``f(x_{k-1})`` alone). ``current`` is designed in discrete
time: the disturbance of each channel is the chain ``w, w', ..., w^(k-1)`` sampled exactly,
``omega_k = Phi omega_{k-1}`` with ``Phi = e^{S T}``, and the measured increment gives the
mean of w over the last period, ``m_k = g2^+ (x_k - x_{k-1} - T F) / T = H omega_{k-1}``
with ``H = [I, T/2 I, T^2/6 I, ...]`` (exact for a polynomial w of degree < k and an exact
drift). The current estimator::

    omega_hat <- Phi omega_hat + Lc (m_k - H omega_hat)

(the prediction ``Phi omega_hat_{k-1}`` corrected with the increment just measured) has
error matrix ``Phi - Lc H``, whose eigenvalues are placed at ``poles_z`` (or
``exp(poles T)``); the discrete observability of (Phi, H) is checked. For a constant w
(k = 1) this is ``w_hat <- w_hat + l (m_k - w_hat)``, deadbeat at ``z = 0``.

A leading batch axis broadcasts through every step: ``BDO.stack(observers)`` gives one
observer of B members whose gains (B, k*rho, n), ``g2`` (B, n, rho) and initial estimates
differ; it is then reset and updated with (B, n) measurements.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..signals import Batchable, NominalModel, Signals, matvec
from .base import Estimate, Observer
from .gains import (bdo_channel_gains, bdo_error_matrix, bdo_gains, check_poles, check_poles_z, discrete_poles,
                    place_observer_z, pole_list)


def shift_matrix(k: int, rho: int) -> np.ndarray:
    """S (k*rho, k*rho): ``(S v)_i = v_{i+1}`` for chains i < k-1, zero for the last."""
    return np.eye(k * rho, k=rho)


class BDO(Batchable, Observer):
    """Generalized BDO (4) of order k with constant gains.

    Parameters
    ----------
    nominal : NominalModel
        Needs a constant ``g2`` (n, rho) of full column rank.
    poles : sequence of k complex
        Error poles of eq. (6), 1/s (the same for every channel).
    order : int
        k: estimates w, w', ..., w^(k-1).
    x0 : (k*rho,) array, optional
        Initial estimates (w, w', ... per channel); zeros when omitted.

    Attributes
    ----------
    L_stack : (k*rho, n) array
        ``[L_0; ...; L_{k-1}]``; ``(B, k*rho, n)`` when stacked.
    L : (k, rho, n) array
        The same gains per chain (a view).
    S : (k*rho, k*rho) array
        Shift matrix of the chain of derivative estimates (shared by a batch).
    z, w_hat : (..., k, rho) arrays
        Observer state and estimates after ``reset``.
    """

    _batched = ("nominal", "g2", "L_stack", "error_matrix", "x0", "z", "w_hat", "x_prev",
                "g2_pinv", "design_poles", "Lc")
    _discrete = ("Phi", "H", "Lc")
    FORMS = {"predictive": ("foh", "zoh"), "current": ("foh", "zoh")}

    def __init__(self, nominal: NominalModel, poles, order: int, x0=None,
                 form: str = "predictive", hold: str | None = None, poles_z=None,
                 channel_poles=None):
        if nominal.g2 is None:
            raise ConfigError("observer.type: 'bdo' needs a nominal model with constant g2 "
                              f"(disturbance entering linearly); {type(nominal).__name__} has none")
        if len(poles) != order and not (form == "current" and poles_z is not None
                                        and len(poles_z)):
            raise ConfigError(f"observer.poles: order {order} needs {order} poles, "
                              f"got {len(poles)} ({pole_list(poles)})")
        from .eso import _check_form
        self.form, self.hold = _check_form(self.FORMS, form, hold)
        self.nominal = nominal
        self.g2 = np.asarray(nominal.g2, float)
        self.n, self.rho = self.g2.shape[-2:]
        self.k = order
        self._T = None
        if form == "current":
            self.design_in_z = poles_z is not None and len(poles_z) > 0
            if self.design_in_z:
                self.design_poles = check_poles_z("observer.poles_z", poles_z, order)
                poles = [-1.0] * order  # only for the (unused) continuous gains below
            else:
                self.design_poles = check_poles("observer.poles", poles, order)
            self.g2_pinv = np.linalg.pinv(self.g2)
        elif poles_z is not None and len(poles_z):
            raise ConfigError("observer.poles_z: only the 'current' form is designed in "
                              "discrete time; the 'predictive' form takes observer.poles")
        if channel_poles is None:
            gains = bdo_gains(self.g2, poles)
        else:   # a design per channel (observer.lumped_poles); the predictive form only
            if form != "predictive" or len(channel_poles) != self.rho:
                raise ConfigError("observer.lumped_poles: poles per channel need the "
                                  f"predictive form and {self.rho} channels")
            for ps in channel_poles:
                if len(ps) != order:
                    raise ConfigError(f"observer.lumped_poles: order {order} needs {order} "
                                      f"poles, got {len(ps)} ({pole_list(ps)})")
            gains = bdo_channel_gains(self.g2, channel_poles)
        self.L_stack = np.concatenate(gains, axis=0)
        self.S = shift_matrix(order, self.rho)
        self.error_matrix = bdo_error_matrix(gains, self.g2)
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
        self._zero_w = np.zeros(self.rho)

    @property
    def L(self) -> np.ndarray:
        """Gains per chain, (k, rho, n) (``(B, k, rho, n)`` when stacked)."""
        return self.L_stack.reshape(self.L_stack.shape[:-2] + (self.k, self.rho, self.n))

    def _drift(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.nominal.dynamics(x, u, self._zero_w)

    def _chains(self, flat: np.ndarray) -> np.ndarray:
        return flat.reshape(flat.shape[:-1] + (self.k, self.rho))

    def reset(self, y0, u0):
        """Start from the first measurement ``y0`` (..., n): ``z = w_hat(0) - L_stack y0``."""
        y0 = np.asarray(y0, float)
        if y0.shape[-1:] != (self.n,):
            raise ConfigError(f"observer.type: 'bdo' needs the full state measured ({self.n} "
                              f"values), but the plant measures {y0.shape[-1] if y0.ndim else 1}")
        w0 = np.broadcast_to(self.x0, np.broadcast_shapes(self.x0.shape,
                                                          y0.shape[:-1] + (self.k * self.rho,)))
        # hat(w^(i)) = z_i + L_i x  =>  z_i = hat(w^(i)) - L_i x
        self.z = self._chains(w0 - matvec(self.L_stack, y0))
        self.x_prev = y0.copy()
        self.w_hat = self._chains(w0.copy())

    def discretize(self, T: float) -> None:
        """The current form's ``Phi``, ``H`` and ``Lc`` for period T (module docstring)."""
        import math
        k, rho = self.k, self.rho
        S1 = np.eye(k, k=1)
        Phi1 = sum(np.linalg.matrix_power(S1, j) * T ** j / math.factorial(j) for j in range(k))
        h1 = np.array([[T ** j / math.factorial(j + 1) for j in range(k)]])
        dp = self.design_poles
        members = [dp] if dp.ndim == 1 else list(dp)
        Lc = []
        for p in members:
            z = p if self.design_in_z else discrete_poles(p, None, T, k)
            l1 = place_observer_z(Phi1, h1 @ np.linalg.inv(Phi1), z, T,
                                  what="disturbance chain (w, w', ...) of the BDO")
            Lc.append(np.kron(l1, np.eye(rho)))
        self.Phi, self.H = np.kron(Phi1, np.eye(rho)), np.kron(h1, np.eye(rho))
        self.Lc = Lc[0] if dp.ndim == 1 else np.stack(Lc)
        self._T = T

    def update(self, y, u, dt):
        """One tick of the block step (module docstring): ``y`` (..., n) measured at the
        end, ``u`` (..., m) held over the ``dt`` s since the last tick."""
        x = np.asarray(y, float)
        if self.hold == "foh":
            F = 0.5 * (self._drift(self.x_prev, u) + self._drift(x, u))
        else:
            F = self._drift(self.x_prev, u)
        if self.form == "current":
            if dt != self._T:
                self.discretize(dt)
            m = matvec(self.g2_pinv, x - self.x_prev - dt * F) / dt
            om = self.w_hat.reshape(self.w_hat.shape[:-2] + (self.k * self.rho,))
            om = matvec(self.Phi, om) + matvec(self.Lc, m - matvec(self.H, om))
            self.z = self._chains(om - matvec(self.L_stack, x))
            self.w_hat, self.x_prev = self._chains(om), x
            return
        w_hat = self.w_hat.reshape(self.w_hat.shape[:-2] + (self.k * self.rho,))
        innov = F + matvec(self.g2, w_hat[..., :self.rho])
        z = self.z.reshape(w_hat.shape)
        z = z + dt * (-matvec(self.L_stack, innov) + matvec(self.S, w_hat))
        w_new = z + matvec(self.L_stack, x)
        # assigned last: a step that raises leaves the observer as it was
        self.z, self.w_hat, self.x_prev = self._chains(z), self._chains(w_new), x

    def estimate(self) -> Estimate:
        """``Estimate(w (..., rho), derivatives (w', ...) each (..., rho))``."""
        w = self.w_hat
        return Estimate(w=w[..., 0, :].copy(),
                        derivatives=tuple(w[..., i, :].copy() for i in range(1, self.k)))


def build_bdo(spec, nominal: NominalModel) -> BDO:
    """The BDO an :class:`~mjdob.observers.spec.ObserverSpec` asks for; with
    ``spec.lumped`` on the nominal model's lumped form (more disturbance channels, the same
    gain design per channel)."""
    if spec.lumped:
        lumped = getattr(nominal, "lumped", None)
        if lumped is None:
            raise ConfigError(f"observer.lumped: {type(nominal).__name__} offers no lumped "
                              f"channels (got {spec.lumped!r}); leave it empty")
        own = len(nominal.disturbance)
        nominal = lumped(spec.lumped)
        if spec.lumped_poles:
            extra = len(nominal.disturbance) - own
            return BDO(nominal, spec.poles, spec.order, spec.x0, form=spec.form,
                       hold=spec.hold, poles_z=spec.poles_z,
                       channel_poles=[spec.poles] * own + [spec.lumped_poles] * extra)
    elif spec.lumped_poles:
        raise ConfigError("observer.lumped_poles: poles of the lumped channels need "
                          "observer.lumped")
    return BDO(nominal, spec.poles, spec.order, spec.x0, form=spec.form, hold=spec.hold,
               poles_z=spec.poles_z)
