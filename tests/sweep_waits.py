"""Waiting on a sweep that runs in another process (tests of interrupted and cluster sweeps)."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path


def parts(out: Path) -> list[Path]:
    """The finished chunk files of the sweep writing to ``out``."""
    return sorted((out / "parts").glob("runs_*.json")) if (out / "parts").is_dir() else []


def when(condition, timeout: float, what: str) -> None:
    """Wait (bounded) until ``condition()`` is true."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise TimeoutError(f"waited {timeout} s for {what}")
        time.sleep(0.02)


TESTS = str(Path(__file__).parent)


def child_env() -> dict:
    """The environment with this folder on PYTHONPATH (so a child imports cluster_faults)."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([TESTS,
                                                         os.environ.get("PYTHONPATH", "")])}


def start_held_sweep(args: list[str], chunk: int, run: int, marks: Path,
                     timeout: float) -> subprocess.Popen:
    """``mjdob ARGS`` in its own session, with chunks of ``chunk`` runs, the chunk of run
    ``run`` held (``cluster_faults.hold``: it leaves a ``held_`` file in ``marks`` and
    waits for ``marks/release``), so that a signal sent once that file and a finished
    chunk are there lands mid-sweep however slow the machine; stderr piped."""
    code = ("import functools, sys, cluster_faults; from mjdob import sweep; "
            f"sweep.CHUNK = {chunk}; "
            f"sweep._rows = functools.partial(cluster_faults.hold, run={run}, "
            f"marks={str(marks)!r}, timeout={timeout}); "
            "from mjdob.cli import main; sys.exit(main(sys.argv[1:]))")
    return subprocess.Popen([sys.executable, "-c", code, *args], env=child_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
