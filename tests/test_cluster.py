"""mjdob sweep on Dask distributed (mjdob/cluster.py), on loopback only: the same runs.csv
as a serial sweep from a LocalCluster and from the `dask scheduler` / `dask worker`
commands; a worker killed mid-chunk; a poison run that kills its worker every time; the
scheduler lost and the sweep resumed on another one; Ctrl-C. Every test is bounded in time
(SIGALRM) and stops the processes it started; one LocalCluster of two workers serves the
module. Workers run the test-only task functions of tests/cluster_faults.py."""
import contextlib
import functools
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import distributed
import numpy as np
import psutil
import pytest

import cluster_faults as faults
from sweep_waits import child_env, parts, start_held_sweep, when
from mjdob import cluster, sweep
from mjdob.cli import main
from mjdob.errors import ConfigError
from mjdob.results import Result

#: every test of this module stops (TimeoutError) after this many seconds; it only bounds
#: a hang (the tests wait for events, and a loaded machine may take minutes), as does
#: every other wait below
LIMIT = 300
#: 12 runs, 6 chunks of 2 (runs 6-11 diverge: failed rows with their failure text)
SPEC = {"base": "hvac-paper", "replicates": 6, "set": {"horizon": 3600.0},
        "grid": {"disturbances.0.value": [0.01, 50.0]},
        "random": {"mismatch.C2": {"dist": "uniform", "low": -0.2, "high": 0.2}}}
CHUNK = 2
N_RUNS = 12


@pytest.fixture(autouse=True)
def bounded():
    """Fail a test that runs past LIMIT seconds (the sweep's own cleanup still runs)."""
    with faults.alarm(LIMIT):
        yield


@pytest.fixture(scope="module")
def local():
    """mjdob's own LocalCluster (as --cluster local:2 makes it): two workers on 127.0.0.1."""
    lc = cluster.local_cluster(2)
    yield lc
    lc.close(timeout=LIMIT)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """runs.csv of the serial sweep (one process, chunks of CHUNK runs)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep, "CHUNK", CHUNK)
        return sweep.run_sweep(spec(), tmp_path_factory.mktemp("serial")).read_bytes()


@pytest.fixture
def chunked(monkeypatch):
    monkeypatch.setattr(sweep, "CHUNK", CHUNK)


def spec():
    return sweep.spec_from_dict(SPEC)


def spec_file(folder: Path) -> Path:
    text = ('base = "hvac-paper"\nreplicates = 6\n[set]\nhorizon = 3600.0\n[grid]\n'
            '"disturbances.0.value" = [0.01, 50.0]\n[random]\n'
            '"mismatch.C2" = { dist = "uniform", low = -0.2, high = 0.2 }\n')
    path = folder / "spec.toml"
    path.write_text(text)
    assert sweep.load_spec(path) == spec()
    return path


def stop(procs) -> None:
    """Stop processes this test started and everything they started: SIGTERM, then
    SIGKILL for whatever is still there after 10 s."""
    family = []
    for p in procs:
        with contextlib.suppress(psutil.Error):
            family += psutil.Process(p.pid).children(recursive=True)
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)
    _, alive = psutil.wait_procs(family, timeout=10)
    for p in alive:
        with contextlib.suppress(psutil.Error):
            p.kill()


# ---- arguments -----------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["local:0", "local:two", "scheduler", "tcp://host:port", " ",
                                 "foo://127.0.0.1:8786", "tcp://127.0.0.1:99999"])
def test_a_bad_cluster_argument_is_one_line_before_any_work(bad, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", str(spec_file(tmp_path)), "--out", str(out), "--cluster", bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mjdob: error: --cluster") and err.count("\n") == 1
    assert not out.exists()


def test_without_dask_cluster_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    out = tmp_path / "o"
    assert main(["sweep", str(spec_file(tmp_path)), "--out", str(out), "--cluster",
                 "local:2"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'mjdob[cluster]'" in err and err.count("\n") == 1
    assert not out.exists()


def test_no_scheduler_at_the_address_and_jobs_with_cluster_are_refused(tmp_path, capsys,
                                                                        monkeypatch):
    import socket
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    with socket.socket() as s:  # a loopback port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["sweep", str(spec_file(tmp_path)), "--out", str(tmp_path / "o"), "--quiet"]
    assert main([*args, "--cluster", f"tcp://127.0.0.1:{port}"]) == 2
    assert "no Dask scheduler answered" in capsys.readouterr().err
    assert main([*args, "--cluster", "local:2", "--jobs", "2"]) == 2
    assert "--jobs: not with --cluster" in capsys.readouterr().err


# ---- determinism ---------------------------------------------------------------------
def test_serial_processes_and_local_cluster_write_the_same_runs_csv(tmp_path, reference,
                                                                    chunked):
    by_jobs = sweep.run_sweep(spec(), tmp_path / "jobs", jobs=2).read_bytes()
    notes = []
    by_cluster = sweep.run_sweep(spec(), tmp_path / "cluster", cluster="local:2",
                                 log=notes.append).read_bytes()
    assert by_jobs == reference and by_cluster == reference
    assert b"failed" in reference and b",ok," in reference  # both kinds of rows compared
    assert "scheduler tcp://127.0.0.1:" in notes[0] and "2 worker(s)" in notes[0]
    assert "dashboard http://127.0.0.1:" in notes[0]


def test_the_local_cluster_listens_on_loopback_only(local):
    with distributed.Client(local.scheduler_address, timeout=LIMIT, set_as_default=False) as c:
        pids = {os.getpid(), *c.run(os.getpid).values()}  # scheduler here, two workers
    listening = [k for k in psutil.net_connections("inet")
                 if k.status == psutil.CONN_LISTEN and k.pid in pids]
    assert {k.pid for k in listening} == pids
    assert all(k.laddr.ip.startswith("127.") for k in listening), listening


def test_keep_results_are_written_by_the_workers_and_match_the_rows(tmp_path, local,
                                                                    reference, chunked):
    out, here = tmp_path / "kept", tmp_path / "kept-serial"
    path = sweep.run_sweep(spec(), out, cluster=local.scheduler_address, keep_results=True)
    assert path.read_bytes() == reference
    sweep.run_sweep(spec(), here, keep_results=True)  # the same folders from one process
    for r in sweep.read_runs(path):
        res = Result.load(out / "results" / f"run_{r['run']:07d}")
        assert res.status == r["status"]
        assert res.arrays["t"].shape[0] > (1 if r["status"] == "ok" else 0)
        assert res.spec["seed"] == r["seed"]
        for k, v in sweep.metric_columns(res).items():  # the same numbers, not just close
            assert v == r[k] or (v != v and r[k] != r[k]), k
        mine = Result.load(here / "results" / f"run_{r['run']:07d}")
        for k, a in res.arrays.items():
            np.testing.assert_array_equal(mine.arrays[k], a, err_msg=k)


def test_a_worker_with_another_environment_is_refused_in_one_line(tmp_path, local,
                                                                   monkeypatch, chunked):
    real = cluster.environment()
    monkeypatch.setattr(cluster, "environment", lambda: {**real, "numpy": "0.0"})
    with pytest.raises(ConfigError, match=r"numpy \S+ \(not 0.0\); install the same") as err:
        sweep.run_sweep(spec(), tmp_path / "o", cluster=local.scheduler_address)
    assert "\n" not in str(err.value)


# ---- faults --------------------------------------------------------------------------
def test_a_worker_killed_mid_chunk_loses_nothing(tmp_path, local, reference, monkeypatch,
                                                 chunked):
    marks = tmp_path / "marks"
    monkeypatch.setattr(sweep, "_rows", functools.partial(faults.kill_once, run=5,
                                                          marks=str(marks)))
    path = sweep.run_sweep(spec(), tmp_path / "o", cluster=local.scheduler_address)
    assert len(list(marks.glob("death_*"))) == 1  # the worker did die, once
    assert path.read_bytes() == reference


def test_a_poison_run_becomes_a_failed_row_and_no_other_run_is_lost(tmp_path, local,
                                                                    reference, monkeypatch,
                                                                    chunked):
    marks, notes = tmp_path / "marks", []
    monkeypatch.setattr(sweep, "_rows", functools.partial(faults.poison, run=3,
                                                          marks=str(marks)))
    path = sweep.run_sweep(spec(), tmp_path / "o", cluster=local.scheduler_address,
                           log=notes.append)
    got, want = path.read_text().splitlines(), reference.decode().splitlines()
    assert len(got) == len(want) == N_RUNS + 1
    rows = sweep.read_runs(path)
    assert rows[3]["status"] == "failed" and "worker process died" in rows[3]["failure"]
    assert [g for i, g in enumerate(got) if i != 4] == [w for i, w in enumerate(want) if i != 4]
    # chunk [2, 3] tried twice, split; run 3 alone tried twice: a failed row
    deaths = len(list(marks.glob("death_*")))
    assert deaths == cluster.max_deaths(cluster.LOCAL_ALLOWED_FAILURES, CHUNK) == 4
    assert any("runs 2-3" in n and "split" in n for n in notes)


def _when_held(marks: Path, act) -> tuple[threading.Thread, list]:
    """A thread: once a task holds its run (``faults.hold``), ``act(pid)`` with the pid of
    the worker holding it, then release the run. Returns the thread and the list where it
    puts what went wrong (the sweep in the main thread would only hang or pass)."""
    errors: list = []

    def run():
        try:
            when(lambda: faults.held(marks), LIMIT, "a task holding its run")
            act(faults.held(marks)[0])
        except BaseException as err:  # noqa: BLE001  (reported by the test)
            errors.append(err)
        finally:
            (marks / "release").touch()
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, errors


def test_dask_commands_worker_killed_scheduler_lost_and_resumed(tmp_path, local, reference,
                                                                monkeypatch, chunked):
    """The `dask scheduler` / `dask worker` pair as a user starts them, on 127.0.0.1 with
    free ports: a worker SIGKILLed while it runs a chunk (the chunk runs again elsewhere),
    then the scheduler killed while a chunk runs, the sweep resumed on another scheduler
    (the module's LocalCluster). No step depends on how fast the machine is: the chunk
    acted on is held (``faults.hold``) until the test has acted."""
    env = child_env()
    bindir = Path(sys.executable).parent
    file = tmp_path / "scheduler.json"
    sched = subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1",
                              "--port", "0", "--dashboard-address", "127.0.0.1:0",
                              "--scheduler-file", str(file)], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [sched]
    try:
        when(lambda: file.is_file() and file.stat().st_size > 0, LIMIT, "the scheduler file")
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [str(bindir / "dask"), "worker", address, "--nworkers", "2", "--nthreads", "1",
             "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", str(LIMIT)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout=LIMIT, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=LIMIT)

        # a worker SIGKILLed from outside while it runs the chunk of run 5: nothing lost,
        # the chunk ran again on another worker process
        out, marks = tmp_path / "killed", tmp_path / "marks-killed"
        monkeypatch.setattr(sweep, "_rows", functools.partial(
            faults.hold, run=5, marks=str(marks), timeout=LIMIT))
        victims = []

        def kill(pid):
            victims.append(pid)
            os.kill(pid, signal.SIGKILL)
        watcher, errors = _when_held(marks, kill)
        assert sweep.run_sweep(spec(), out, cluster=address).read_bytes() == reference
        watcher.join(LIMIT)
        assert not errors, errors
        holders = faults.held(marks)
        assert len(holders) == 2 and holders[0] == victims[0] != holders[1], holders
        assert not psutil.pid_exists(victims[0]) or \
            psutil.Process(victims[0]).status() == psutil.STATUS_ZOMBIE

        # the scheduler killed while the chunk of run 10 (the last one) runs: the sweep
        # stops with SchedulerLost, keeping the chunks finished before
        out, marks = tmp_path / "lost", tmp_path / "marks-lost"
        monkeypatch.setattr(sweep, "_rows", functools.partial(
            faults.hold, run=10, marks=str(marks), timeout=LIMIT))

        def lose(_pid):
            sched.kill()
            sched.wait(LIMIT)  # gone before the held chunk is released
        watcher, errors = _when_held(marks, lose)
        with pytest.raises(cluster.SchedulerLost, match="--resume"):
            sweep.run_sweep(spec(), out, cluster=address)
        watcher.join(LIMIT)
        assert not errors, errors
        kept = parts(out)
        assert 1 <= len(kept) < N_RUNS // CHUNK
        before = {p.name: p.read_bytes() for p in kept}
        path = sweep.run_sweep(spec(), out, resume=True, cluster=local.scheduler_address)
        assert path.read_bytes() == reference
        assert all((out / "parts" / n).read_bytes() == b for n, b in before.items())
    finally:
        stop(procs[::-1])


def test_ctrl_c_keeps_finished_rows_and_stops_the_local_cluster(tmp_path, reference,
                                                                chunked):
    """`mjdob sweep --cluster local:2` in its own session, Ctrl-C from the terminal (SIGINT
    to the whole process group) while the chunk of run 10 is held (never released):
    exit 130, finished chunks kept, every process gone."""
    out, marks = tmp_path / "o", tmp_path / "marks"
    proc = start_held_sweep(["sweep", str(spec_file(tmp_path)), "--out", str(out),
                             "--cluster", "local:2"], CHUNK, 10, marks, LIMIT)
    family = []
    try:
        when(lambda: (faults.held(marks) and parts(out)) or proc.poll() is not None, LIMIT,
             "a held chunk and a finished one")
        family = psutil.Process(proc.pid).children(recursive=True)
        assert len(family) >= 2  # the two workers (and whatever else Dask spawned)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=LIMIT)
        _, alive = psutil.wait_procs(family, timeout=LIMIT)
    finally:
        stop([proc])
        for p in family:  # whatever is left of what this test started
            with contextlib.suppress(psutil.Error):
                p.kill()
    assert proc.returncode == 130, err
    assert "mjdob: interrupted" in err and "Traceback" not in err, err
    assert not alive
    assert 1 <= len(parts(out)) < N_RUNS // CHUNK
    assert sweep.run_sweep(spec(), out, resume=True).read_bytes() == reference
