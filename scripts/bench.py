"""Benchmarks: costs as ratios measured in one run (never timed tests).

    python scripts/bench.py            # every section
    python scripts/bench.py hvac       # one section

Each section prints figures and ratios; absolute times depend on the machine.
"""
from __future__ import annotations

import sys
import time

import numpy as np


def timeit(fn, repeat: int = 5) -> float:
    """Best wall time of ``repeat`` calls, s."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_hvac() -> None:
    """Cost of one controller tick of hvac-paper; the 24-h run next to solve_ivp."""
    raise NotImplementedError("written with the HVAC issue")


SECTIONS = {"hvac": bench_hvac}


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    for name in names:
        if name not in SECTIONS:
            print(f"unknown section {name!r}; known: {', '.join(SECTIONS)}")
            return 2
        print(f"== {name} ==")
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
