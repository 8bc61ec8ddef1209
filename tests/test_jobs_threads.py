"""--jobs and kernel threads (issue 24): N worker processes run cores // N kernel threads
each, and a sweep without --jobs picks one process for compiled runs, one per core for
generic-loop runs."""
from __future__ import annotations

import pytest

import mjdob
from mjdob import procpool
from mjdob.errors import ConfigError
from mjdob.kernels import base


def _threads_in_worker(_: int) -> int:
    from mjdob.kernels import base
    return base.threads()


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_each_worker_runs_cores_over_jobs_kernel_threads(jobs):
    with procpool.spawn_pool(jobs) as pool:
        got = set(pool.map(_threads_in_worker, range(2 * jobs)))
    assert got == {max(1, base.cores() // jobs)}


def test_the_thread_count_is_read_from_the_environment_and_checked(monkeypatch):
    monkeypatch.setenv(base.THREADS_ENV, "3")
    assert base.threads() == 3
    for bad in ("0", "-1", "two", "1.5"):
        monkeypatch.setenv(base.THREADS_ENV, bad)
        with pytest.raises(ConfigError, match=f"{base.THREADS_ENV}: expected a whole number"):
            base.threads()
    monkeypatch.delenv(base.THREADS_ENV)
    assert base.threads() == base.cores()


def _scenarios(*sets, name="ucat-paper", horizon=0.5):
    sc = mjdob.apply_overrides(mjdob.get_scenario(name), [f"horizon={horizon}", *sets])
    return [mjdob.apply_overrides(sc, [f"seed={i}"]) for i in range(5)]


def test_auto_jobs_one_process_for_kernel_runs_one_per_core_for_the_generic_loop(monkeypatch):
    monkeypatch.setattr(base, "cores", lambda: 4)
    assert procpool.auto_jobs(_scenarios()) == 1
    # the AMB's unbalance drift where stat.meaninertia is not found: the generic loop
    from mjdob.kernels import mjconst
    monkeypatch.setattr(mjconst, "available", lambda: False)
    unbalance = dict(name="amb-unbalance", horizon=0.01)
    drift = ("drift.0.param=unbalance_mass", "drift.0.amount=0.2", "drift.0.start=0.001")
    assert procpool.auto_jobs(_scenarios(*drift, **unbalance)) == 4
    mixed = _scenarios() + _scenarios(*drift, **unbalance)
    assert procpool.auto_jobs(mixed, sample=16) == 4
    assert procpool.auto_jobs([]) == 1
    monkeypatch.setenv("MJDOB_KERNELS", "0")          # kernels off: the generic loop
    assert procpool.auto_jobs(_scenarios()) == 4
    monkeypatch.setattr(base, "cores", lambda: 1)
    assert procpool.auto_jobs(_scenarios(*drift, **unbalance)) == 1
