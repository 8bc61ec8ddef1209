"""Worker processes for ``--jobs N``: spawned (a clean interpreter each, no inherited
threads), deaf to the terminal's Ctrl-C, which is the parent's to handle.

A terminal sends SIGINT to the whole process group. A worker that gets it prints a
KeyboardInterrupt traceback, and one that gets it while it is still starting (importing
``site``) dies with "Fatal Python error". So workers are started with SIGINT ignored: an
ignored signal stays ignored across ``exec``, and Python then installs no
KeyboardInterrupt handler of its own, so the worker is deaf from its first instruction.
The initializer keeps it so and turns SIGTERM (what the parent sends to stop a pool)
into SystemExit, so that a save in progress removes its temporary files.

:func:`pool` is the lifecycle the commands use: ``with pool(jobs) as p: p.imap(fn, items)``
runs in this process for one job, else in such workers, which are terminated at once when
the block is left by an exception (Ctrl-C, SIGTERM).
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator

from .errors import ConfigError
from .kernels.base import THREADS_ENV


def spawn_pool(jobs: int):
    """A ProcessPoolExecutor of ``jobs`` spawned workers set up as the module says, each
    with ``cores // jobs`` kernel threads (one per core in all: a kernel thread per core
    in every worker oversubscribed the cores, and --jobs 2 ran slower than --jobs 1)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from .kernels.base import cores
    return ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init,
                               initargs=(max(1, cores() // jobs),))


def auto_jobs(scenarios, sample: int = 16) -> int:
    """Processes for a sweep whose ``--jobs`` is not given: 1 when its runs take compiled
    kernels (that process runs a kernel thread per core over each chunk's members), else
    one per core (the generic loop is Python, one core a process).

    Measured (scripts/bench.py sweep, 64 20-s U-CAT runs on 2 cores): one process 27
    runs/s, two 9 runs/s, whose start (spawn, imports, kernel cache loads) outweighs the
    work. Up to ``sample`` runs, spread over the sweep, are built to see which loop takes
    them."""
    from .kernels.base import cores
    from .sim import build, kernel_for
    scenarios = list(scenarios)
    if not scenarios or cores() == 1:
        return 1
    step = max(1, len(scenarios) // sample)
    for sc in scenarios[::step][:sample]:
        parts = build(sc)
        try:
            if kernel_for(parts, sc) is None:
                return cores()
        finally:
            parts.plant.close()
    return 1


def spawn_map(pool, fn: Callable, *iterables: Iterable) -> Iterator:
    """``pool.map(fn, *iterables)`` with SIGINT ignored while it submits the tasks, which
    is when the executor starts its workers (one per task until ``jobs``), so that they
    begin with SIGINT ignored. A Ctrl-C in that instant (milliseconds) is lost; one after
    it reaches this process as usual."""
    with _sigint_ignored():
        return pool.map(fn, *iterables)


def worker_init(threads: int = 0) -> None:
    """SIGINT ignored, SIGTERM as SystemExit; ``threads`` (> 0) kernel threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_exit)
    if threads > 0:
        os.environ[THREADS_ENV] = str(threads)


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


def check_jobs(jobs: int | None) -> int:
    """``--jobs``: None is one per core; below 1 is a ConfigError."""
    if jobs is None:
        return max(1, os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {jobs}")
    return jobs


class InProcess:
    """The pool interface without processes (``--jobs 1``)."""

    def imap(self, fn, iterable):
        return map(fn, iterable)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class Processes:
    """Worker processes (spawn: a clean interpreter each, no inherited threads). Leaving
    the block normally waits for them; leaving it by an exception (Ctrl-C, SIGTERM)
    terminates them at once (SIGTERM, which each worker turns into SystemExit so that a
    save in progress removes its temporary files)."""

    def __init__(self, jobs: int):
        self.ex = spawn_pool(jobs)

    def imap(self, fn, iterable):
        return spawn_map(self.ex, fn, iterable)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            # the executor has no public way to stop running tasks (Python < 3.14): its
            # worker processes, which this object started, are terminated by handle
            for proc in list((getattr(self.ex, "_processes", None) or {}).values()):
                proc.terminate()
            self.ex.shutdown(wait=True, cancel_futures=True)
        else:
            self.ex.shutdown(wait=True)
        return False


def pool(jobs: int):
    """The pool of ``--jobs``: in this process for 1, else spawned workers."""
    return InProcess() if jobs == 1 else Processes(jobs)

