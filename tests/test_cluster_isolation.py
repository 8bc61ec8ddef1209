"""The fault-isolation branch of mjdob/cluster.py that one-thread workers never reach
(issue 23, item 8, class 7): a worker with two threads runs an innocent single-run chunk
beside a poison run; both die with the worker every time (KilledWorker for both), and
the innocent chunk of one must be tried once more *alone* ("a run that merely shared a
dying worker is never taken for the culprit") instead of becoming a failed row. Without
that branch (``len(runs) == 1 and not piece.alone``) the innocent run is a dead row.

No timing assumptions: the two task functions wait for each other's files
(tests/cluster_faults.py: shared_worker); the whole test is bounded by SIGALRM."""
import functools

import dask
import distributed
import pytest

import cluster_faults as faults
from mjdob import cluster, sweep

#: bounds a hang only (a loaded machine took 88 s for the cluster tests)
LIMIT = 300
SPEC = {"base": "hvac-paper", "replicates": 2, "set": {"horizon": 600.0}}


@pytest.fixture(autouse=True)
def bounded():
    """Fail a test that runs past LIMIT seconds (the sweep's own cleanup still runs)."""
    with faults.alarm(LIMIT):
        yield


def test_an_innocent_run_sharing_a_dying_two_thread_worker_is_retried_alone(
        tmp_path, monkeypatch):
    import logging
    spec = sweep.spec_from_dict(SPEC)
    monkeypatch.setattr(sweep, "CHUNK", 1)
    want = sweep.read_runs(sweep.run_sweep(spec, tmp_path / "serial"))
    assert [r["status"] for r in want] == ["ok", "ok"]
    marks, notes = tmp_path / "marks", []
    monkeypatch.setattr(sweep, "_rows", functools.partial(
        faults.shared_worker, innocent=0, poison=1, marks=str(marks)))
    with dask.config.set({"distributed.scheduler.allowed-failures":
                          cluster.LOCAL_ALLOWED_FAILURES,
                          "distributed.scheduler.worker-saturation": 1.0}):
        lc = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                      host="127.0.0.1", scheduler_port=0,
                                      dashboard_address=None,
                                      silence_logs=logging.CRITICAL)
    try:
        rows = sweep.read_runs(sweep.run_sweep(spec, tmp_path / "o",
                                               cluster=lc.scheduler_address,
                                               log=notes.append))
    finally:
        lc.close(timeout=20)
    same = {k: repr(v) for k, v in rows[0].items()} == {k: repr(v) for k, v in want[0].items()}
    assert same and rows[0]["status"] == "ok"      # the innocent run: its serial row
    assert rows[1]["status"] == "failed" and "worker process died" in rows[1]["failure"]
    # 2 shared deaths, then alone (the scheduler may place the lone retry beside the
    # poison's once more, which costs the innocent run one more start: not a count to pin)
    assert len(list(marks.glob("innocent_*"))) >= 3
    assert len(list(marks.glob("death_*"))) >= 4        # 2 shared, then the poison alone
    assert any("run 1 killed its worker every time" in n for n in notes)
    assert not any("run 0 killed" in n for n in notes)
