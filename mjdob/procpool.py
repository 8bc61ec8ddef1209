"""Worker processes for ``--jobs N``: spawned (a clean interpreter each, no inherited
threads), deaf to the terminal's Ctrl-C, which is the parent's to handle.

A terminal sends SIGINT to the whole process group. A worker that gets it prints a
KeyboardInterrupt traceback, and one that gets it while it is still starting (importing
``site``) dies with "Fatal Python error". So workers are started with SIGINT ignored: an
ignored signal stays ignored across ``exec``, and Python then installs no
KeyboardInterrupt handler of its own, so the worker is deaf from its first instruction.
The initializer keeps it so and turns SIGTERM (what the parent sends to stop a pool)
into SystemExit, so that a save in progress removes its temporary files.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable, Iterable, Iterator


def spawn_pool(jobs: int):
    """A ProcessPoolExecutor of ``jobs`` spawned workers set up as the module says."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    return ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init)


def spawn_map(pool, fn: Callable, *iterables: Iterable) -> Iterator:
    """``pool.map(fn, *iterables)`` with SIGINT ignored while it submits the tasks, which
    is when the executor starts its workers (one per task until ``jobs``), so that they
    begin with SIGINT ignored. A Ctrl-C in that instant (milliseconds) is lost; one after
    it reaches this process as usual."""
    with _sigint_ignored():
        return pool.map(fn, *iterables)


def worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_exit)


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():
        yield                                  # signal handlers belong to the main thread
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
