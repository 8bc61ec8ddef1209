"""``run_batch``: many scenarios at once, grouped so that members of a group run in
lockstep through one compiled kernel (or, where none applies, the generic loop).

Where no kernel applies (``engine="numpy"``, numba missing, or a component without
one), a group of at least ``MIN_NUMPY_BATCH`` members whose components stack runs through
the numpy lockstep loop (:mod:`mjdob.batch_loop`: the belief side stepped once per tick
for the whole group), smaller or other groups member by member (:func:`sim.run_loop`).

A group shares the plant kind, the periods, the horizon, the recording period and the
component types (observer type and order, controller, reference, and what the plant's
kernel needs to agree on, e.g. the AMB engine). Parameters, mismatch, gains, poles,
seeds, noise and disturbance values may differ within a group. Events, saturation and
failures are per member: a member that diverges is recorded as failed at its tick while
the others run on. Results come back in the order of the input.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Iterable

import numpy as np

from .errors import ConfigError
from .results import Result
from .scenario import Scenario

#: record arrays of one kernel call, all members together: larger groups are split
MAX_RECORD_BYTES = 2 * 2**30
#: the same with ``metrics_only``, whose calls keep nothing of their records: smaller
#: calls bound the peak (B = 1024 U-CAT members of 15 s: 1.5 GiB in one call)
MAX_METRICS_RECORD_BYTES = 256 * 2**20
#: below this many members the numpy lockstep loop costs more than member-by-member runs
MIN_NUMPY_BATCH = 8

Progress = Callable[[int, int], None]


def group_key(sc: Scenario) -> tuple:
    """Scenarios with equal keys can run in lockstep."""
    from .drift import runs_in_loop
    from .kernels.select import module_for
    base = (sc.plant, sc.dt_control, sc.dt_physics, sc.horizon, sc.record_every,
            sc.observer.type, sc.observer.order, sc.observer.form, sc.observer.hold,
            sc.observer.lumped,
            sc.controller_type, sc.reference_type, sc.sensor.active, sc.actuator.active,
            runs_in_loop(sc),
            tuple(dict.fromkeys(t.param for t in sc.drift)))   # the recorded theta columns
    module = module_for(sc.plant)
    extra = module.group_key(sc) if module is not None else ()
    return base + tuple(extra)


def run_batch(scenarios: Iterable[Scenario], *, engine: str = "auto",
              record_every: int | None = None, metrics_only: bool = False,
              progress: Progress | None = None, max_memory=None) -> list[Result]:
    """Run every scenario; one :class:`Result` per scenario, in order.

    Parameters
    ----------
    scenarios : iterable of Scenario
    engine : {"auto", "numpy"}
        ``auto``: compiled kernels wherever they implement a group's components;
        ``numpy``: the generic loop for every member (the reference).
    record_every : int, optional
        Keep every k-th controller tick (and the last) instead of what each scenario's
        ``record_period`` says.
    metrics_only : bool
        Return only status, failure and metrics (computed from the kept rows); the
        arrays are dropped (zero rows) to keep sweeps small.
    progress : callable(done, total), optional
        Called as members finish, with counts of member-ticks.
    max_memory : int or str, optional
        Refuse a member estimated above this size (see :mod:`mjdob.preflight`).

    Returns
    -------
    list of Result
    """
    from .sim import ENGINES
    from .validation import check_choice
    check_choice("engine", engine, ENGINES)
    scs = _prepared(scenarios, record_every)
    groups: dict[tuple, list[int]] = {}
    for i, sc in enumerate(scs):
        groups.setdefault(group_key(sc), []).append(i)
    out: list[Result | None] = [None] * len(scs)
    total = sum(sc.n_ticks + 1 for sc in scs)
    done = [0]
    from . import progress as bar  # a command's current bar counts runs, in fractions
    per_run, counted = total / max(1, len(scs)), [0.0]

    def tick(n: int) -> None:
        done[0] += n
        if progress is not None:
            progress(done[0], total)
        if bar.active():
            step = min(n / per_run, len(scs) - counted[0])
            counted[0] += step
            bar.runs_done(step)

    for members in groups.values():
        for chunk in _split(members, scs, MAX_METRICS_RECORD_BYTES if metrics_only
                            else MAX_RECORD_BYTES):
            for i, res in zip(chunk, _run_group([scs[i] for i in chunk], engine, tick,
                                                max_memory)):
                out[i] = _strip(res) if metrics_only else res
    bar.runs_done(len(scs) - counted[0])   # members that ended early: whole runs
    return out  # type: ignore[return-value]


def _prepared(scenarios, record_every) -> list[Scenario]:
    if isinstance(scenarios, (Scenario, str, bytes)) or not hasattr(scenarios, "__iter__"):
        raise ConfigError(f"run_batch: expected a list of Scenarios, got a "
                          f"{type(scenarios).__name__} (one scenario: run_batch([scenario]) "
                          "or mjdob.run)")
    scs = list(scenarios)
    for i, sc in enumerate(scs):
        if not isinstance(sc, Scenario):
            raise ConfigError(f"run_batch: item {i} is a {type(sc).__name__}, expected a "
                              "Scenario (use mjdob.get_scenario or mjdob.from_spec)")
    if record_every is not None:
        if isinstance(record_every, bool) or not isinstance(record_every, int) \
                or record_every < 1:
            raise ConfigError(f"record_every: expected a whole number >= 1, got "
                              f"{record_every!r}")
        scs = [dataclasses.replace(sc, record_period=record_every * sc.dt_control)
               for sc in scs]
    return scs


def _split(members: list[int], scs: list[Scenario], limit: int) -> list[list[int]]:
    """Members of one group in calls whose record arrays stay under ``limit`` bytes."""
    sc = scs[members[0]]
    rows = (sc.n_ticks + 1) // sc.record_every + 2
    per_member = rows * 8 * 64  # generous column count
    n = max(1, int(limit // per_member))
    return [members[i:i + n] for i in range(0, len(members), n)]


def _run_group(scs: list[Scenario], engine: str, tick, max_memory=None) -> list[Result]:
    from .sim import build, finish, kernel_for, run_kernel, run_loop
    parts = []

    def build_all():   # into ``parts`` as they come, so the finally closes what was built
        for sc in scs:
            parts.append(build(sc, max_memory))
    try:
        build_all()
        modules = {kernel_for(p, sc) if engine == "auto" else None
                   for p, sc in zip(parts, scs)}
        module = modules.pop() if len(modules) == 1 else None
        seen = [0]

        def kernel_ticks(k: int, n: int) -> None:   # k ticks so far, of every member
            tick(len(scs) * (k - seen[0]))
            seen[0] = k
        results = None if module is None else run_kernel(module, parts, scs, kernel_ticks)
        if module is not None and results is None:   # not compiled: fresh parts, numpy
            kernel_ticks(0, 0)                        # (its ticks so far are undone)
            for p in parts:
                p.plant.close()
            parts.clear()
            build_all()
        if results is not None:
            tick(sum(sc.n_ticks + 1 for sc in scs) - len(scs) * seen[0])
        elif len(scs) >= MIN_NUMPY_BATCH and _numpy_batchable(parts):
            from .batch_loop import run_loop_batch
            results = run_loop_batch(scs, parts)
            tick(sum(sc.n_ticks + 1 for sc in scs))
        else:
            results = []
            for p, sc in zip(parts, scs):
                results.append(run_loop(sc, p))
                tick(sc.n_ticks + 1)
        return [finish(r, p) for r, p in zip(results, parts)]
    finally:
        for p in parts:
            p.plant.close()


def _numpy_batchable(parts) -> bool:
    from .batch_loop import supports_batch
    return supports_batch(parts)


def _strip(res: Result) -> Result:
    # new empty arrays, not views: a view would keep the whole group's record alive
    res.arrays = {k: np.empty((0, *v.shape[1:]), v.dtype) for k, v in res.arrays.items()}
    res.aliases = {}
    return res
