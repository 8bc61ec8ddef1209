"""A local `mjdob sweep` stopped by a real SIGINT (as Ctrl-C sends it) keeps its finished
chunks, exits 130, and `--resume` then writes the same runs.csv, byte for byte, as a sweep
that was never interrupted (issue 9, section 7). The cluster backend has its own test of the
same case in test_cluster.py; this one covers the serial and --jobs paths."""
from __future__ import annotations

import os
import signal

import pytest

from mjdob import sweep
import cluster_faults as faults
from sweep_waits import parts, start_held_sweep, when

SPEC = ('base = "hvac-paper"\nreplicates = 4\n[set]\nhorizon = 3600.0\n[grid]\n'
        '"disturbances.0.value" = [0.01, 50.0]\n')
CHUNK, N_RUNS = 2, 8
#: only bounds a hang (the test waits for events)
HANG = 300


@pytest.mark.parametrize("jobs", [1, 2])
def test_sigint_keeps_finished_chunks_and_resume_gives_the_uninterrupted_file(tmp_path, jobs,
                                                                              monkeypatch):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    monkeypatch.setattr(sweep, "CHUNK", CHUNK)
    reference = sweep.run_sweep(sweep.load_spec(spec_path), tmp_path / "ref").read_bytes()
    out = tmp_path / "o"
    # --jobs explicit: without it a sweep takes one process per core (not the serial path)
    args = ["sweep", str(spec_path), "--out", str(out), "--jobs", str(jobs)]
    marks = tmp_path / "marks"
    # the last chunk (runs 6-7) is held until SIGINT has been sent: it lands mid-sweep
    proc = start_held_sweep(args, CHUNK, 6, marks, HANG)
    try:
        when(lambda: (faults.held(marks) and parts(out)) or proc.poll() is not None, HANG,
             "a held chunk and a finished one")
        os.killpg(proc.pid, signal.SIGINT)  # the whole group, as a terminal sends it
        # the worker processes ignore SIGINT and the pool lets a running chunk finish
        # (its rows are dropped) before mjdob exits: release the held one now
        (marks / "release").touch()
        _, err = proc.communicate(timeout=HANG)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    kept = {p.name: p.read_bytes() for p in parts(out)}
    assert 1 <= len(kept) < N_RUNS // CHUNK   # stopped mid-sweep, finished chunks kept
    assert not (out / "runs.csv").exists()
    resumed = sweep.run_sweep(sweep.load_spec(spec_path), out, resume=True)
    assert resumed.read_bytes() == reference
    assert all((out / "parts" / n).read_bytes() == b for n, b in kept.items())
