"""Observer conditioning's tick (:mod:`mjdob.controllers.conditioning`) for compiled loops,
written once: plain functions over one member's arrays, in the subset of Python that numba
compiles (the U-CAT and AMB kernels jit them). The numpy :class:`Conditioned` stays the
independent reference they are tested against (tests/test_conditioning_tick.py)::

    c_k = clip(u_k, -u_max, u_max)
    c_k = c_{k-1} + clip(c_k - c_{k-1}, -du_max T_k, du_max T_k)     (k > 0, ``rate``)

``rate``: whether any du_max is finite; then every channel takes the second line (an
infinite limit gives c_{k-1} + (c_k - c_{k-1}), as numpy computes it). The clip is written
as comparisons so that a NaN passes through, as in ``np.clip``.
"""
from __future__ import annotations


def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


def condition_command(u, u_max, du_max, rate, first, c_prev, dt):
    """``u`` (m,) replaced in place by the conditioned command c_k; ``c_prev`` the last
    one, ``dt`` = t_k - t_{k-1} (s); ``first``: the first tick (no rate limit)."""
    for a in range(u.shape[0]):
        u[a] = _clip(u[a], -u_max[a], u_max[a])
    if rate and not first:
        for a in range(u.shape[0]):
            step = du_max[a] * dt
            u[a] = c_prev[a] + _clip(u[a] - c_prev[a], -step, step)
