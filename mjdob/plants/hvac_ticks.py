"""The one-zone HVAC's ticks for the composed loop (mjdob/kernels/composed.py): eq. (21)
by RK4 on the truth side, the extended system (22) and the flatness maps of (18) on the
belief side (signatures in :mod:`mjdob.plants.compiled`).

The plant kind keeps its own kernel (mjdob/kernels/hvac.py); its runs take the composed
loop instead only with ``MJDOB_COMPOSED=hvac`` (kernels/select.py), so that the two
compiled loops can be compared. Records, both sides in this order::

    (cp, C1, C2, R, Ro, Ts, To)      true parameters (truth) / nominal ones (belief)
"""
from __future__ import annotations

import numpy as np

from .compiled import BeliefTicks, CompiledPlant, TruthTicks

FIELDS = ("cp", "C1", "C2", "R", "Ro", "Ts", "To")


def hvac_step(tp, x, u, w, h, fail):
    """One classical RK4 step of eq. (21) over h with u and w held (HVACPlant.step with
    integrate.rk4_step and hvac.rhs, the same operations in the same order)."""
    cp, C1, C2, R, Ro, Ts, To = tp[0], tp[1], tp[2], tp[3], tp[4], tp[5], tp[6]
    a, C1R, C1Ro, C2R = cp / C1, C1 * R, C1 * Ro, C2 * R

    def f1(x1, x2):
        return a * (Ts - x1) * u[0] + (x2 - x1) / C1R + (To - x1) / C1Ro + w[0]

    def f2(x1, x2):
        return (x1 - x2) / C2R
    x1, x2 = x[0], x[1]
    a1, a2 = f1(x1, x2), f2(x1, x2)
    b1, b2 = f1(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2), f2(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2)
    c1, c2 = f1(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2), f2(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2)
    d1, d2 = f1(x1 + h * c1, x2 + h * c2), f2(x1 + h * c1, x2 + h * c2)
    x[0] = x1 + h / 6 * (a1 + 2 * b1 + 2 * c1 + d1)
    x[1] = x2 + h / 6 * (a2 + 2 * b2 + 2 * c2 + d2)


def hvac_outputs(tp, x, y, z):
    """Room air x1 measured, wall x2 controlled."""
    y[0] = x[0]
    z[0] = x[1]


def hvac_applied(tp, d, w):
    w[0] = d[0]


def hvac_drift(np_, x, u, f):
    """Eq. (21)'s f(x, u, 0) on the nominal parameters."""
    cp, C1, C2, R, Ro, Ts, To = np_[0], np_[1], np_[2], np_[3], np_[4], np_[5], np_[6]
    f[0] = cp / C1 * (Ts - x[0]) * u[0] + (x[1] - x[0]) / (C1 * R) + (To - x[0]) / (C1 * Ro)
    f[1] = (x[0] - x[1]) / (C2 * R)


def hvac_ext_drift(np_, y, u, g):
    """g(y, u) of the extended system (22) (HVACModel.extended_system): the known part
    of x1' from the measured x1; zero below."""
    cp, C1, Ro, Ts, To = np_[0], np_[1], np_[4], np_[5], np_[6]
    g[0] = cp / C1 * (Ts - y[0]) * u[0] + To / (C1 * Ro)
    for i in range(1, g.shape[0]):
        g[i] = 0.0


def hvac_state_from(np_, y, w, xh, x):
    """Room air measured, walls from the ESO's estimate (hvac._state_from)."""
    x[0] = y[0]
    x[1] = xh[1]


def hvac_flat_outputs(np_, x, w, Y):
    """(y, y') with y = x2 (HVACModel.flat_outputs)."""
    Y[0] = x[1]
    Y[1] = (x[0] - x[1]) / (np_[2] * np_[3])


def hvac_flat_input(np_, x, v, w, u):
    """HVACModel.flat_input: x1' for y'' = v, then (21) solved for u, its divisor kept
    from crossing zero."""
    cp, C1, C2, R, Ro, Ts, To = np_[0], np_[1], np_[2], np_[3], np_[4], np_[5], np_[6]
    dy = (x[0] - x[1]) / (C2 * R)
    dx1 = C2 * R * v[0] + dy
    rest = (x[1] - x[0]) / (C1 * R) + (To - x[0]) / (C1 * Ro) + w[0]
    gain = cp / C1 * (Ts - x[0])
    if abs(gain) < 1e-9:
        gain = -1e-9
    u[0] = (dx1 - rest) / gain


def _record(p) -> np.ndarray:
    return np.array([float(getattr(p, f)) for f in FIELDS])


def _truth_record(plant):
    return _record(plant.p), np.array(plant.p.x0, float)


def _failure_text(tp, x, t):   # HVACPlant.step raises nothing of its own
    return f"plant failure at t = {t:.6g} s"


HVAC_TICKS = CompiledPlant(
    TruthTicks(hvac_step, hvac_outputs, hvac_applied, _truth_record, _failure_text,
               fields=FIELDS),
    BeliefTicks(hvac_drift, hvac_state_from, hvac_flat_outputs, hvac_flat_input,
                lambda nominal: _record(nominal.p), ext_drift=hvac_ext_drift),
    controllers=("flatness",))
