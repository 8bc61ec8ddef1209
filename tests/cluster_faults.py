"""Test-only task functions for tests/test_cluster.py: they stand in for
``mjdob.sweep._rows`` (a test swaps them in with monkeypatch, bound with functools.partial)
and make a Dask worker process die or dawdle on purpose. Workers import this module by
name, so the folder holding it must be on their sys.path (LocalCluster's spawned workers
inherit the test's; the ``dask worker`` command gets it through PYTHONPATH).

Nothing in the package refers to this module: the production task is ``sweep._rows``.
"""
from __future__ import annotations

import os
import signal
import time
from contextlib import contextmanager
from pathlib import Path

from mjdob.sweep import _rows as real_rows


@contextmanager
def alarm(limit: int):
    """Fail what runs inside past ``limit`` seconds with a TimeoutError (SIGALRM; the
    sweep's own cleanup still runs). It bounds a hang, never a speed."""
    def expire(signum, frame):
        raise TimeoutError(f"test ran past {limit} s")
    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(limit)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _die(marks: str | None = None) -> None:
    """SIGKILL this very process (the worker), as the kernel's OOM killer would; leave a
    file in ``marks`` first, so the test can count the deaths."""
    if marks is not None:
        Path(marks).mkdir(parents=True, exist_ok=True)
        (Path(marks) / f"death_{os.getpid()}_{time.monotonic_ns()}").touch()
    os.kill(os.getpid(), signal.SIGKILL)


def kill_once(specs, plans, keep=None, *, run: int, marks: str):
    """The first task holding run ``run`` kills its worker; every later one is normal."""
    if any(p.index == run for p in plans) and not any(Path(marks).glob("death_*")):
        _die(marks)
    return real_rows(specs, plans, keep)


def poison(specs, plans, keep=None, *, run: int, marks: str, delay: float = 0.0):
    """Every task holding run ``run`` kills its worker (a run that crashes the process)."""
    if any(p.index == run for p in plans):
        _die(marks)
    time.sleep(delay)
    return real_rows(specs, plans, keep)


def hold(specs, plans, keep=None, *, run: int, marks: str, timeout: float):
    """A task holding run ``run`` leaves ``marks/held_<pid>_<ns>`` and waits until the
    file ``marks/release`` is there (at most ``timeout`` s, then TimeoutError), then gives
    the real rows; every other task is normal. So a test acts while that chunk is surely
    running (it waits for the ``held_`` file, not for a time), and decides when it ends.
    A held task of a Dask worker that starts closing (its cluster shut down) gives up
    (RuntimeError, which nobody receives), so that it does not hold the shutdown."""
    if any(p.index == run for p in plans):
        Path(marks).mkdir(parents=True, exist_ok=True)
        (Path(marks) / f"held_{os.getpid()}_{time.monotonic_ns()}").touch()
        end = time.monotonic() + timeout
        while not (Path(marks) / "release").exists():
            if time.monotonic() > end:
                raise TimeoutError(f"run {run} was held {timeout} s and never released")
            if _worker_closing():
                raise RuntimeError(f"run {run} was held when its worker closed")
            time.sleep(0.02)
    return real_rows(specs, plans, keep)


def _starts(marks: str, who: str) -> int:
    return len(list(Path(marks).glob(f"{who}_*")))


def _mark(marks: str, who: str) -> None:
    Path(marks).mkdir(parents=True, exist_ok=True)
    (Path(marks) / f"{who}_{os.getpid()}_{time.monotonic_ns()}").touch()


def shared_worker(specs, plans, keep=None, *, innocent: int, poison: int, marks: str,
                  rounds: int = 2, deadline: float = 60.0):
    """Two runs on one worker of two threads. For the first ``rounds`` starts of each,
    the innocent run marks that it started in this process and waits there, and the
    poison run waits for that mark in its own process, then kills the worker: the two
    share every death (no timing: each waits for the other's file). Afterwards the
    poison run kills its worker at once and the innocent run is normal."""
    idx = {p.index for p in plans}
    if innocent in idx:
        first = _starts(marks, "innocent") < rounds
        _mark(marks, "innocent")
        if first:
            end = time.monotonic() + deadline
            while time.monotonic() < end:   # the poison run kills this process
                time.sleep(0.01)
    if poison in idx:
        if _starts(marks, "poison") < rounds:
            _mark(marks, "poison")
            end = time.monotonic() + deadline
            while time.monotonic() < end and not list(
                    Path(marks).glob(f"innocent_{os.getpid()}_*")):
                time.sleep(0.01)
        else:
            _mark(marks, "poison")
        _die(marks)
    return real_rows(specs, plans, keep)


def _worker_closing() -> bool:
    """This runs in a Dask worker's task and that worker is no longer running."""
    try:
        from distributed import get_worker
        return get_worker().status.name not in ("running", "paused")
    except (ImportError, ValueError):  # not a Dask worker's task
        return False


def held(marks) -> list[int]:
    """The pids of the worker processes that started holding, in order."""
    files = sorted(Path(marks).glob("held_*"), key=lambda f: int(f.name.split("_")[2]))
    return [int(f.name.split("_")[1]) for f in files]
