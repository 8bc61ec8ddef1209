"""What every kernel module shares: the call of MuJoCo's ``mj_step`` from compiled code,
recorded-row bookkeeping, member threads and failure codes.

A kernel module provides::

    supports(parts, scenario) -> bool     # every component is one the kernel implements
    group_key(scenario) -> tuple          # extra fields that must agree within a group
    class Group:
        __init__(self, parts: list[Parts], scenarios: list[Scenario])
        run(self, k0, k1, D, N, rec)      # ticks k0 <= k < k1 of every running member
        failure_text(self, b) -> str      # why member b failed (status[b] != 0)
        status: (B,) int64                # 0 running / ok; else a failure code below
        ticks: (B,) int64                 # ticks recorded so far (rows of a full record)
        close(self)

``D`` is the disturbance over the chunk's physics steps, (B, (k1 - k0) * substeps, nd);
``N`` the sensor noise already scaled by its std, (B, k1 - k0, p) (zeros: none). ``rec``
is a :class:`Recording`: the kernel writes tick k's row ``rec.row_of[k]`` (skip when -1)
of the arrays it records: t, x, y, u, saturated, w, w_hat, x_hat, z, y_ref, extra (and
plan, deviation where the controller is event-based); an
event at tick k adds 1 to ``event[b, rec.next_row[k]]``. The driver fills d and d_dot.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import bindings, libmujoco

# failure codes a kernel stores in Group.status (failure_text turns them into words)
OK, NOT_FINITE_STATE, STATE_BOUND, NOT_FINITE_INPUT, PLANT_FAILURE = 0, 1, 2, 3, 4


#: events per recorded row (a count when only every k-th tick is kept)
EVENT_DTYPE = np.uint32


def kernels_enabled() -> bool:
    """Kernels are used unless ``MJDOB_KERNELS=0`` (the user's choice: no notice)."""
    return os.environ.get("MJDOB_KERNELS", "1") != "0"


def record_rows(n_ticks: int, every: int) -> np.ndarray:
    """The ticks that are recorded: every ``every``-th one and always the last."""
    ticks = np.arange(0, n_ticks, every)
    if ticks[-1] != n_ticks - 1:
        ticks = np.append(ticks, n_ticks - 1)
    return ticks


class Recording:
    """Preallocated record arrays of a group, (B, R, cols), and the row of each tick.

    ``row_of[k]`` is the row of tick k, or -1 for a tick that is not kept. ``event`` of a
    row counts the events of the ticks it stands for (those after the previous kept row,
    up to its own): an event at tick k adds one to row ``next_row[k]``, so no event is
    lost when only every k-th tick is kept."""

    def __init__(self, B: int, n_ticks: int, every: int, sizes: dict[str, int]):
        self.ticks = record_rows(n_ticks, every)
        self.row_of = np.full(n_ticks, -1, dtype=np.int64)
        self.row_of[self.ticks] = np.arange(len(self.ticks))
        self.next_row = np.searchsorted(self.ticks, np.arange(n_ticks)).astype(np.int64)
        R = len(self.ticks)
        self.arrays = {k: np.full((B, R, s), np.nan) if k != "saturated"
                       else np.zeros((B, R, s), dtype=np.uint8) for k, s in sizes.items()}
        self.arrays["t"] = np.full((B, R), np.nan)
        self.arrays["event"] = np.zeros((B, R), dtype=EVENT_DTYPE)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]


def mj_step_address() -> int:
    """Address of ``mj_step`` in the libmujoco that the ``mujoco`` bindings loaded
    (:func:`.libmujoco.mj_step_address`), after checking once per process that the
    kernels' use of the bindings holds for this release (:func:`.bindings.check`)."""
    address = libmujoco.mj_step_address()
    bindings.check(address)
    return address


_TIMER_LOCK = threading.Lock()
_TIMER_USERS = 0
_TIMER_SAVED = None


@contextlib.contextmanager
def timer_off():
    """MuJoCo's stage timer off while compiled kernels step, restored afterwards.

    ``import mujoco`` sets the C global ``mjcb_time`` (the bindings' clock), so every
    ``mj_step`` reads the clock around each of its stages for ``MjData.timer``; nothing in
    mjdob reads those timers. ``mujoco.get_mjcb_time()`` reports None and
    ``set_mjcb_time(None)`` leaves the C global set (mujoco 4.2), so the global is cleared
    through ctypes. Measured on U-CAT (scripts/bench.py): C ``mj_step`` 2.3 us with the
    timer, 1.2 us without. Nested and concurrent uses (member threads, a threaded Dask
    worker) share one count: the first clears, the last restores."""
    global _TIMER_USERS, _TIMER_SAVED
    from .jitcache import KernelUnavailable
    try:
        mj_step_address()
    except KernelUnavailable:   # no MuJoCo library to call: nothing steps it from here
        yield
        return
    cb = ctypes.c_void_p.in_dll(libmujoco.library(), "mjcb_time")
    with _TIMER_LOCK:
        if _TIMER_USERS == 0:
            _TIMER_SAVED, cb.value = cb.value, None
        _TIMER_USERS += 1
    try:
        yield
    finally:
        with _TIMER_LOCK:
            _TIMER_USERS -= 1
            if _TIMER_USERS == 0:
                cb.value = _TIMER_SAVED


def mjcb_time() -> int | None:
    """The C global ``mjcb_time`` as an address (None when unset): what tests check."""
    mj_step_address()
    return ctypes.c_void_p.in_dll(libmujoco.library(), "mjcb_time").value


def _make_call2():
    """``call2(fn, a, b)``: call the C function ``void fn(void*, void*)`` at address ``fn``.

    The address is an argument (not a global), so the kernels that use it can be cached
    on disk by numba."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def call2(typingctx, fn, a, b):
        sig = types.void(types.uintp, types.uintp, types.uintp)

        def codegen(context, builder, signature, args):
            ptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
            return context.get_dummy_value()

        return sig, codegen

    return call2


def _make_as_ptr():
    """``as_ptr(addr)``: the float64 pointer at integer address ``addr``; with
    ``numba.carray(as_ptr(addr), n)`` a kernel views an MjData buffer of any member (pass
    ``data.qpos.ctypes.data`` etc. in an int64 array, one per member)."""
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def as_ptr(typingctx, addr):
        sig = types.CPointer(types.float64)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return as_ptr


def _make_call_ptrs(arity: int):
    """``call(fn, a_1, ..., a_arity)``: call the C function ``void fn(void*, ...)`` at
    address ``fn`` with ``arity`` addresses (a user component's cfunc, :mod:`.user`)."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr] * arity)
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(a, ptr) for a in args[1:]])
        return context.get_dummy_value()

    sig = types.void(*([types.uintp] * (arity + 1)))
    if arity == 5:
        @intrinsic
        def call(typingctx, fn, a1, a2, a3, a4, a5):
            return sig, codegen
    elif arity == 10:
        @intrinsic
        def call(typingctx, fn, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10):
            return sig, codegen
    else:
        raise ValueError(f"no intrinsic for {arity} pointers")
    return call


_CALL2 = None
_AS_PTR = None
_CALLS: dict[int, object] = {}


def call_ptrs(arity: int):
    """The compiled ``call`` intrinsic for ``arity`` pointers (5 or 10; see
    :func:`_make_call_ptrs`)."""
    if arity not in _CALLS:
        _CALLS[arity] = _make_call_ptrs(arity)
    return _CALLS[arity]


def as_ptr():
    """The compiled ``as_ptr`` intrinsic (see :func:`_make_as_ptr`)."""
    global _AS_PTR
    if _AS_PTR is None:
        _AS_PTR = _make_as_ptr()
    return _AS_PTR


def call2():
    """The compiled ``call2`` intrinsic (see :func:`_make_call2`); import numba lazily."""
    global _CALL2
    if _CALL2 is None:
        _CALL2 = _make_call2()
    return _CALL2


#: kernel threads of this process (set in each ``--jobs`` worker: cores // jobs)
THREADS_ENV = "MJDOB_KERNEL_THREADS"


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads() -> int:
    """Threads for member-parallel kernels: ``MJDOB_KERNEL_THREADS`` if set (a whole
    number >= 1), else one per core."""
    from ..validation import env_whole_number
    n = env_whole_number(THREADS_ENV)
    return cores() if n is None else n


_POOL: ThreadPoolExecutor | None = None


def _forget_pool() -> None:
    """In a child made by ``fork``: the pool's threads were not copied, so a task sent to
    the inherited pool would never run (the child hangs); the child makes its own pool."""
    global _POOL
    _POOL = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def parallel_members(fn, B: int, *args, min_per_thread: int = 8) -> None:
    """Run ``fn(lo, hi, *args)`` over member ranges on one thread per core; ``fn`` must be
    a :func:`~.jitcache.jit` function (nogil) so the threads run at once."""
    global _POOL
    from .jitcache import compiled
    # compiled (or loaded from the cache) here, before any member runs: a compiler failure
    # is then KernelUnavailable, and the caller runs the numpy loop instead
    compiled(fn, (0, B, *args), getattr(fn, "py_func", fn).__module__.rpartition(".")[2])
    n = min(threads(), max(1, B // min_per_thread))
    if n == 1:
        fn(0, B, *args)
        return
    if _POOL is None:
        _POOL = ThreadPoolExecutor(threads(), thread_name_prefix="mjdob-kernel")
    edges = np.linspace(0, B, n + 1).astype(int)
    futures = [_POOL.submit(fn, int(lo), int(hi), *args) for lo, hi in zip(edges[:-1], edges[1:])]
    for f in futures:
        f.result()
