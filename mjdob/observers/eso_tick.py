"""The ESO's tick (eqs. (22)-(23)) in its discrete forms, for compiled loops, written once.

Plain functions over one member's arrays in the subset of Python that numba compiles;
:mod:`mjdob.kernels.observe` jits them and the HVAC kernel runs them for the forms other
than its default (the predictive form with ``y`` at the midpoint, which it keeps written
out for speed at N = 3). The numpy :class:`~mjdob.observers.eso.ESO` is the independent
reference; its module docstring has the forms. The kernel hands in the extended system's
``g(y, u)`` at ``y_prev``, at ``y`` and at their midpoint (the plant's own function).

Shapes: ``Phi``, ``Gamma``, ``B1`` (N, N) (``Gamma`` is ``B0`` in the current form),
``L``, ``Lc`` (N, p), ``C`` (p, N), ``x_hat`` (N,), ``y_prev``, ``y`` (p,); ``g0``, ``g1``,
``gm`` (N,); scratch ``v``, ``xp`` (N,), ``e`` (p,); the new estimate goes to ``out``.
"""
from __future__ import annotations

#: the forms (``kind``): predictive with y at the midpoint, held (zoh) or linear (foh);
#: the current estimator with a zero- or first-order hold
MIDPOINT, ZOH, FOH, CURRENT_ZOH, CURRENT_FOH = range(5)
KINDS = {("predictive", "midpoint"): MIDPOINT, ("predictive", "zoh"): ZOH,
         ("predictive", "foh"): FOH, ("current", "zoh"): CURRENT_ZOH,
         ("current", "foh"): CURRENT_FOH}


def _mat_vec_add(M, a, out, add):
    """out = M a (+ out when ``add``), sums in j order."""
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * a[j]
        out[i] = out[i] + acc if add else acc


def eso_step(kind, Phi, Gamma, B1, L, Lc, C, x_hat, g0, g1, gm, y_prev, y, v, xp, e, out):
    """One ESO.update in form ``kind`` (module docstring) into ``out``."""
    N, p = L.shape
    if kind == CURRENT_ZOH or kind == CURRENT_FOH:
        _mat_vec_add(Phi, x_hat, xp, False)          # x_pred = Ad x + B0 g0 [+ B1 (g1 - g0)]
        _mat_vec_add(Gamma, g0, v, False)
        for i in range(N):
            xp[i] = xp[i] + v[i]
        if kind == CURRENT_FOH:
            for i in range(N):
                v[i] = g1[i] - g0[i]
            _mat_vec_add(B1, v, xp, True)
        _mat_vec_add(C, xp, e, False)                # x = x_pred + Lc (y - C x_pred)
        for a in range(p):
            e[a] = y[a] - e[a]
        _mat_vec_add(Lc, e, v, False)
        for i in range(N):
            out[i] = xp[i] + v[i]
        return
    if kind == MIDPOINT:                             # v = g(y_m) + L y_m
        for a in range(p):
            e[a] = 0.5 * (y_prev[a] + y[a])
        _mat_vec_add(L, e, v, False)
        for i in range(N):
            v[i] = gm[i] + v[i]
    else:                                            # v0 = g(y_prev) + L y_prev
        _mat_vec_add(L, y_prev, v, False)
        for i in range(N):
            v[i] = g0[i] + v[i]
    _mat_vec_add(Phi, x_hat, out, False)             # x = Phi x + Gamma v
    _mat_vec_add(Gamma, v, xp, False)
    for i in range(N):
        out[i] = out[i] + xp[i]
    if kind == FOH:                                  # + B1 (g(y) + L y - v0)
        _mat_vec_add(L, y, xp, False)
        for i in range(N):
            xp[i] = g1[i] + xp[i] - v[i]
        _mat_vec_add(B1, xp, out, True)
