"""User components in the compiled loop: a :class:`~mjdob.observers.compiled.CompiledObserver`'s
``start`` and ``step`` wrapped as C functions (numba ``cfunc``) that a kernel calls through
their addresses.

The addresses are numbers in the members' arrays, not globals or function-typed
arguments, so the kernel's own compiled code is the same for every observer and stays in
numba's disk cache; only the two small wrappers are compiled in each process (once per
observer and sizes). C signatures, every argument a ``double*``::

    start(params, state, y, w, xh)
    step(params, state, c, y_prev, y, f0, fm, f1, w, xh)     c = (T, u_1, ..., u_m)
"""
from __future__ import annotations

import functools

import numpy as np

from ..observers.compiled import CompiledObserver, _plain


@functools.lru_cache(maxsize=64)
def _wrappers(start, step, sizes: tuple[int, ...]):
    """(start cfunc, step cfunc) for the functions and (p, s, n, m, w, xh) sizes."""
    import numba
    from numba import types
    n_p, n_s, n, m, n_w, n_x = sizes
    js, jt = numba.njit(_plain(start)), numba.njit(_plain(step))
    ptr = types.CPointer(types.float64)

    @numba.cfunc(types.void(*[ptr] * 5))
    def c_start(p, s, y, w, xh):
        js(numba.carray(p, n_p), numba.carray(s, n_s), numba.carray(y, n),
           numba.carray(w, n_w), numba.carray(xh, n_x))

    @numba.cfunc(types.void(*[ptr] * 10))
    def c_step(p, s, c, yp, y, f0, fm, f1, w, xh):
        cc = numba.carray(c, 1 + m)
        jt(numba.carray(p, n_p), numba.carray(s, n_s), cc[0], cc[1:], numba.carray(yp, n),
           numba.carray(y, n), numba.carray(f0, n), numba.carray(fm, n),
           numba.carray(f1, n), numba.carray(w, n_w), numba.carray(xh, n_x))

    return c_start, c_step


class UserObservers:
    """The members' compiled observers, stacked: ``P`` params, ``S`` states, ``X`` state
    estimates (rows padded to the longest; at least one column), ``addr`` (B, 2) the
    start and step addresses (0: a member without one). ``keep`` holds the wrappers."""

    def __init__(self, observers, T: float):
        B = len(observers)
        mine = [o if isinstance(o, CompiledObserver) else None for o in observers]
        width = [max([0] + [len(o.params) if k == 0 else o.state_size if k == 1 else o.x_size
                            for o in mine if o is not None]) for k in range(3)]
        self.P, self.S, self.X = (np.zeros((B, max(1, w))) for w in width)
        self.addr = np.zeros((B, 2), dtype=np.uint64)
        self.keep = []
        for b, o in enumerate(mine):
            if o is None:
                continue
            p = o.params_for(T)
            self.P[b, :len(p)] = p
            sizes = (len(p), o.state_size, o.n, o.m, o.k * o.rho, o.x_size)
            c_start, c_step = _wrappers(o.start, o.step, sizes)
            self.keep += [c_start, c_step]
            self.addr[b] = (c_start.address, c_step.address)
        self.any = bool(self.addr.any())
