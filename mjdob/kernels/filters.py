"""Compiled recursions for the numpy side of the package.

The OU disturbance's first-order filter runs here rather than in ``scipy.signal.lfilter``:
importing ``scipy.signal`` (it imports ``scipy.stats``) took 0.9 s of a fresh process's
1.5-s budget to its first U-CAT run, and the same recursion compiled is as fast.
"""
from __future__ import annotations

import numpy as np

from .jitcache import compiled, jit


def _first_order(out, white, a, b):
    """``out[k] = b white[k] + a out[k-1]`` for k >= 1 (``out[0]`` given), per column:
    lfilter's direct form II transposed for ``[b], [1, -a]`` does the same two products
    and one sum in this order, so the bits are lfilter's."""
    for k in range(1, out.shape[0]):
        for c in range(out.shape[1]):
            out[k, c] = b * white[k, c] + a * out[k - 1, c]


first_order_jit = jit(_first_order)


def first_order(white: np.ndarray, a: float, b: float) -> np.ndarray:
    """The stationary OU recursion over the rows of ``white`` (n, channels):
    ``out[0] = white[0]``, then :func:`_first_order`."""
    white = np.ascontiguousarray(white, dtype=float)
    out = np.empty_like(white)
    out[:1] = white[:1]
    args = (out, white, float(a), float(b))
    compiled(first_order_jit, args, "filters")
    first_order_jit(*args)
    return out
