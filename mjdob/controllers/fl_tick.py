"""Feedback linearization's tick (eq. (18)) for compiled loops, written once.

A plain function in the subset of Python numba compiles: the composed loop
(:mod:`mjdob.kernels.composed`) jits it (not a copy). The numpy
:class:`~mjdob.controllers.flatness.FeedbackLinearization` is the independent reference
it is tested against.
"""
from __future__ import annotations


def fl_virtual(q, orders, Y, R, v):
    """v_i = y_i^(r_i)_ref - sum_j q_ij (y_i^(j) - y_i^(j)_ref), eq. (18), per flat output.

    ``q`` (n_out, r_max) the error-polynomial gains, ``orders`` (n_out,) r_i; ``Y``
    (n_out * r_max,) the flat outputs' derivatives row by row (``Y[i r_max + j]``);
    ``R`` ((r_max + 1) * n_out,) the reference's derivatives (``R[j n_out + i]``: the
    j-th derivative of output i, as ``Reference.derivatives`` lays them out)."""
    n_out, r_max = q.shape
    for i in range(n_out):
        r = orders[i]
        acc = 0.0
        for j in range(r):
            acc += q[i, j] * (Y[i * r_max + j] - R[j * n_out + i])
        v[i] = R[r * n_out + i] - acc
