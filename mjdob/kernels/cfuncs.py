"""Component ticks as C functions that a compiled loop calls through their addresses.

The composed loop (:mod:`.composed`) calls a plant's step, its nominal model's maps and
the reference through ``call5(fn, a, b, c, d, e)``: ``fn`` a number in the members'
arrays, ``a..e`` float64 arrays. Compiled, ``call5`` is one indirect call of the C
function ``void fn(double*, double*, double*, double*, double*)`` (a numba ``cfunc``
made here, :func:`address`); so the loop's own machine code is the same for every plant
and stays in numba's disk cache, and only the small wrappers compile in each process
(measured last session: passing jitted functions as arguments recompiles the loop in
every process, the function's type being part of its signature). The wrappers are cached
on disk too, keyed on the tick, the sizes and a stamp of the tick's source
(:func:`stamp`): a tick's helpers must be in its own module (or themselves jitted or
registered) for an edit of them to reach the cache.

With ``NUMBA_DISABLE_JIT=1`` nothing is compiled: ``call5`` looks the number up in
:data:`_PY` and calls the same adapter over the plain Python tick, so the whole loop runs
as plain Python (how coverage and mutation testing reach it).

Each role's adapter maps the five arrays onto the tick's own signature
(:mod:`mjdob.plants.compiled`); the ones a role does not use are one-element scratch.
"""
from __future__ import annotations

import functools
import itertools
import os
from typing import Callable

from numba.extending import overload

from . import base, jitcache

#: function number -> the plain-Python adapter (every wrapper made in this process)
_PY: dict[int, Callable] = {}
_KEYS = itertools.count(1)   # numbers when jit is off (0: no function)


def call5(fn, a, b, c, d, e):
    """Call function number ``fn`` with five float64 arrays (plain Python: the adapter)."""
    _PY[int(fn)](a, b, c, d, e)


@overload(call5, jit_options={"nogil": True})
def _call5_compiled(fn, a, b, c, d, e):
    """Compiled ``call5``: the C function at address ``fn`` with the arrays' data."""
    call = base.call_ptrs(5)

    def impl(fn, a, b, c, d, e):
        call(fn, a.ctypes.data, b.ctypes.data, c.ctypes.data, d.ctypes.data, e.ctypes.data)
    return impl


def call10(fn, a, b, c, d, e, f, g, h, i, j):
    """Call function number ``fn`` with ten float64 arrays (plain Python: the adapter)."""
    _PY[int(fn)](a, b, c, d, e, f, g, h, i, j)


@overload(call10, jit_options={"nogil": True})
def _call10_compiled(fn, a, b, c, d, e, f, g, h, i, j):
    """Compiled ``call10``: the C function at address ``fn`` with the arrays' data."""
    call = base.call_ptrs(10)

    def impl(fn, a, b, c, d, e, f, g, h, i, j):
        call(fn, a.ctypes.data, b.ctypes.data, c.ctypes.data, d.ctypes.data, e.ctypes.data,
             f.ctypes.data, g.ctypes.data, h.ctypes.data, i.ctypes.data, j.ctypes.data)
    return impl


# ---- the roles: five arrays onto each tick's own signature ---------------------------
def _truth_step(f):
    def adapter(tp, x, c, w, fail):    # c = (h, u_1, ..., u_m)
        f(tp, x, c[1:], w, c[0], fail)
    return adapter


def _first2(f):
    def adapter(a, b, c, d, e):
        f(a, b)
    return adapter


def _first3(f):
    def adapter(a, b, c, d, e):
        f(a, b, c)
    return adapter


def _first4(f):
    def adapter(a, b, c, d, e):
        f(a, b, c, d)
    return adapter


def _all5(f):
    def adapter(a, b, c, d, e):
        f(a, b, c, d, e)
    return adapter


def _first7(f):   # ten pointers (call10)
    def adapter(a, b, c, d, e, g, h, i, j, k):
        f(a, b, c, d, e, g, h)
    return adapter


def _observer_step(f):   # ten pointers (call10); c = (T, u_1, ..., u_m)
    def adapter(p, s, c, yp, y, f0, fm, f1, w, xh):
        f(p, s, c[0], c[1:], yp, y, f0, fm, f1, w, xh)
    return adapter


#: role -> adapter maker; the tick signatures of mjdob/plants/compiled.py,
#: mjdob/reference_ticks.py, controllers/compiled.py and observers/compiled.py
ROLES = {"step": _truth_step, "outputs": _first4, "applied": _first3, "drift": _first4,
         "state_from": _all5, "flat_outputs": _first4, "flat_input": _all5,
         "reference": _first3, "ctrl_start": _first4, "ctrl_step": _first7,
         "ext_drift": _first4, "obs_start": _all5, "obs_step": _observer_step}


def jit_disabled() -> bool:
    """Whether numba runs everything as plain Python (``NUMBA_DISABLE_JIT=1``)."""
    from numba.core import config
    return bool(config.DISABLE_JIT)


def _plain(fn):
    return getattr(fn, "py_func", fn)


def stamp(fn: Callable) -> int:
    """A number that changes when the tick's code or its module's file changes: part of
    the wrapper's closure, so numba's disk cache (keyed on the closure's values) never
    hands back a wrapper compiled from older source."""
    import hashlib
    import inspect
    code = fn.__code__
    parts = [code.co_code, repr(code.co_consts).encode(), fn.__qualname__.encode()]
    try:
        st = os.stat(inspect.getsourcefile(fn) or "")
        parts.append(f"{st.st_mtime_ns}:{st.st_size}".encode())
    except (OSError, TypeError):
        pass
    return int(hashlib.sha256(b"\0".join(parts)).hexdigest()[:15], 16) + 1


def _wrapper(role: str, fn: Callable, sizes: tuple[int, ...], tag: int):
    """The cfunc of ``fn`` in ``role``: each role's pointers onto the tick's arguments.

    ``fn`` is registered jitable and is a closure value (pickled by reference, as are the
    sizes and ``tag``), so the wrapper's cache entry is found again in the next process."""
    import numba
    from numba import carray, types
    from numba.extending import register_jitable
    register_jitable(fn)
    s0, s1, s2, s3, s4 = sizes[:5]
    ptr = types.CPointer(types.float64)
    sig = types.void(ptr, ptr, ptr, ptr, ptr)
    cache, folder = jitcache.cache_choice()
    with jitcache._cache_dir(folder):
        if role == "ctrl_step":   # a user controller's step: seven arrays of ten
            s5, s6 = sizes[5:7]

            @numba.cfunc(types.void(*[ptr] * 10), nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4, p5, p6, p7, p8, p9):
                if tag == 0:
                    return
                fn(carray(p0, s0), carray(p1, s1), carray(p2, s2), carray(p3, s3),
                   carray(p4, s4), carray(p5, s5), carray(p6, s6))
        elif role == "obs_step":   # a user observer's step: c = (T, u), then seven
            s5, s6, s7, s8, s9 = sizes[5:10]

            @numba.cfunc(types.void(*[ptr] * 10), nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4, p5, p6, p7, p8, p9):
                if tag == 0:
                    return
                c = carray(p2, s2)
                fn(carray(p0, s0), carray(p1, s1), c[0], c[1:], carray(p3, s3),
                   carray(p4, s4), carray(p5, s5), carray(p6, s6), carray(p7, s7),
                   carray(p8, s8), carray(p9, s9))
        elif role == "step":
            @numba.cfunc(sig, nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4):
                if tag == 0:
                    return
                c = carray(p2, s2)
                fn(carray(p0, s0), carray(p1, s1), c[1:], carray(p3, s3), c[0],
                   carray(p4, s4))
        elif ROLES[role] is _first3:
            @numba.cfunc(sig, nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4):
                if tag == 0:
                    return
                fn(carray(p0, s0), carray(p1, s1), carray(p2, s2))
        elif ROLES[role] is _first4:
            @numba.cfunc(sig, nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4):
                if tag == 0:
                    return
                fn(carray(p0, s0), carray(p1, s1), carray(p2, s2), carray(p3, s3))
        else:
            @numba.cfunc(sig, nogil=True, cache=cache)
            def wrapper(p0, p1, p2, p3, p4):
                if tag == 0:
                    return
                fn(carray(p0, s0), carray(p1, s1), carray(p2, s2), carray(p3, s3),
                   carray(p4, s4))
    return wrapper


def address(role: str, fn: Callable, sizes: tuple[int, ...]):
    """(number, keep-alive) of tick ``fn`` in ``role`` for arrays of ``sizes``: a cfunc's
    address, or (jit off) a key of :data:`_PY`. Made once per process and jit setting (a
    plain-Python key handed to a compiled loop would be a jump to a bogus address); the
    cfunc itself is loaded from numba's disk cache after the first process (a few ms,
    against about 0.2 s to compile one)."""
    return _address(role, fn, sizes, jit_disabled())


@functools.lru_cache(maxsize=256)
def _address(role: str, fn: Callable, sizes: tuple[int, ...], plain_python: bool):
    fn = _plain(fn)
    plain = ROLES[role](fn)
    if plain_python:
        key = next(_KEYS)
        _PY[key] = plain
        return key, plain
    wrapper = _wrapper(role, fn, sizes, stamp(fn))
    _PY[wrapper.address] = plain
    return wrapper.address, wrapper
