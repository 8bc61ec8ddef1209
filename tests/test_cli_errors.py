"""Issue 12 on the command line: for each failure class, the exit code (2 bad input, 1 a
failed run or an unwritable file, 130 Ctrl-C), no traceback and a one-line message.

Most cases run in-process through mjdob.cli.main; the signals and the closed pipe run a
real process.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import mjdob
from mjdob import cli
from mjdob.cli import main
from mjdob.results import Result


def call(capsys, *argv):
    """(exit code, stdout, stderr) of ``mjdob argv``."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line(err: str, code: int, want: int, *fragments: str) -> None:
    assert code == want, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("mjdob: "), err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if any simulation starts (the checks must come first)."""
    def refuse(*a, **k):
        raise AssertionError("a run started before the check")
    monkeypatch.setattr("mjdob.sim.run", refuse)
    monkeypatch.setattr("mjdob.identify.identify", refuse)


# ---- the wrong type is taken silently --------------------------------------------------------
@pytest.mark.parametrize("setting, fragment", [
    ("horizon=true", "horizon: expected a number, got True"),
    ("mismatch.C2=true", "mismatch.C2: expected a number, got True"),
    ('horizon="100"', "horizon: expected a number, got '100'"),
    ("noise=[true]", "noise[0]: expected a number, got True"),
    ("seed=2.0", "seed: expected a whole number, got 2.0"),
    ("observer.poles=[true, -1, -2]", "observer.poles[0]: expected a number"),
    ("horizon=1\nseed=3", "expected one TOML value"),
])
def test_wrong_types_are_refused(capsys, no_run, setting, fragment):
    code, _, err = call(capsys, "run", "hvac-paper", "--set", setting)
    assert_one_line(err, code, 2, fragment)


def test_wrong_type_in_a_toml_file(capsys, no_run, tmp_path):
    call(capsys, "show", "hvac-paper")
    code, out, _ = call(capsys, "show", "hvac-paper")
    path = tmp_path / "s.toml"
    path.write_text(out.replace("horizon = 86400.0", 'horizon = "100"'))
    code, _, err = call(capsys, "run", str(path))
    assert_one_line(err, code, 2, "horizon: expected a number, got '100'")
    path.write_bytes(b'name = "\xff"\n')
    code, _, err = call(capsys, "run", str(path))
    assert_one_line(err, code, 2, "not UTF-8 text")
    code, _, err = call(capsys, "run", str(tmp_path / "absent.toml"))
    assert_one_line(err, code, 2, "cannot read")


# ---- work first, check later -----------------------------------------------------------------
def test_out_is_an_existing_file(capsys, no_run, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    code, _, err = call(capsys, "run", "hvac-paper", "--out", str(afile))
    assert_one_line(err, code, 2, "--out:", "is not a folder")
    code, _, err = call(capsys, "run", "hvac-paper", "--out", str(afile / "sub"))
    assert_one_line(err, code, 2, "--out:", "is a file, not a folder")


def test_out_cannot_be_written(capsys, no_run):
    code, _, err = call(capsys, "run", "hvac-paper", "--out", "/proc/mjdob-test/out")
    assert_one_line(err, code, 2, "--out:", "cannot be written")


def test_output_files_are_checked_before_the_work(capsys, no_run, tmp_path):
    code, _, err = call(capsys, "identify", "--json", str(tmp_path))
    assert_one_line(err, code, 2, "--json:", "is a folder")
    code, _, err = call(capsys, "view", "hvac-paper", "--html", str(tmp_path))
    assert_one_line(err, code, 2, "--html:", "is a folder")
    (tmp_path / "f").write_text("x")
    code, _, err = call(capsys, "reproduce", "--out", str(tmp_path / "f"))
    assert_one_line(err, code, 2, "--out:", "is not a folder")


# ---- memory ----------------------------------------------------------------------------------
def test_memory_is_refused_before_the_run(capsys):
    code, _, err = call(capsys, "run", "hvac-paper", "--set", "horizon=1e9")
    assert_one_line(err, code, 2, "horizon:", "GiB of memory", "--max-memory")
    code, _, err = call(capsys, "show", "hvac-paper", "--set", "horizon=1e9")
    assert_one_line(err, code, 2, "GiB of memory")     # show checks as much as run
    code, _, err = call(capsys, "run", "hvac-paper", "--set", "horizon=10",
                        "--max-memory", "1K", "--quiet")
    assert_one_line(err, code, 2, "limit of 1 KiB")
    code, _, err = call(capsys, "run", "hvac-paper", "--max-memory", "lots")
    assert_one_line(err, code, 2, "--max-memory")


# ---- a path escapes through a name -----------------------------------------------------------
@pytest.mark.parametrize("name", ["/abs/path", "../../x"])
def test_names_are_not_paths(capsys, no_run, tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    code, _, err = call(capsys, "run", "hvac-paper", "--set", f"name={json.dumps(name)}")
    assert_one_line(err, code, 2, "name:", "not a valid name")
    assert list(tmp_path.iterdir()) == []


# ---- nonsense results ------------------------------------------------------------------------
def test_nonsense_is_refused(capsys):
    code, _, err = call(capsys, "identify", "--duration", "0.001")
    assert_one_line(err, code, 2, "duration:", "0 samples")
    code, _, err = call(capsys, "reproduce", "--only", "zzz")
    assert_one_line(err, code, 2, "--only: no paper scenario starts with zzz")
    code, _, err = call(capsys, "reproduce", "--only", "")
    assert_one_line(err, code, 2, "--only")
    code, _, err = call(capsys, "run", "amb-paper", "--set", "observer.order=20")
    assert_one_line(err, code, 2, "observer.order: must be 1..")
    code, _, err = call(capsys, "list", "--tag", "zzz")
    assert_one_line(err, code, 2, "--tag: no scenario has the tag 'zzz'; tags:")
    for opt in ("nan", "inf", "-1", "x"):
        code, _, err = call(capsys, "identify", "--duration", opt)
        assert_one_line(err, code, 2, "--duration")


# ---- damaged or foreign results --------------------------------------------------------------
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli") / "amb"
    mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("amb-paper"),
                                    ["horizon=0.003"])).save(folder)
    return folder


@pytest.mark.parametrize("damage, fragment", [
    ("truncated_npz", "damaged, truncated or not a numpy archive"),
    ("truncated_json", "damaged or truncated"),
    ("no_t", "has no t"),
    ("rows", "rows but summary.json records"),
    ("missing", "no such result folder"),
])
def test_view_of_a_damaged_result(capsys, saved, tmp_path, damage, fragment):
    import shutil
    folder = tmp_path / "r"
    shutil.copytree(saved, folder)
    npz, js = folder / "result.npz", folder / "summary.json"
    with np.load(npz) as d:
        arrays = {k: d[k] for k in d.files}
    if damage == "truncated_npz":
        npz.write_bytes(npz.read_bytes()[:300])
    elif damage == "truncated_json":
        js.write_text(js.read_text()[:300])
    elif damage == "no_t":
        np.savez(npz, **{k: v for k, v in arrays.items() if k != "t"})
    elif damage == "rows":
        np.savez(npz, **{k: np.concatenate([v, v[:1]]) if v.ndim else v
                         for k, v in arrays.items()})
    elif damage == "missing":
        shutil.rmtree(folder)
    code, _, err = call(capsys, "view", "--result", str(folder), "--html",
                        str(tmp_path / "v.html"))
    assert_one_line(err, code, 2, fragment)


def test_view_of_a_folder_whose_columns_are_not_its_plants(capsys, saved, tmp_path):
    import shutil
    folder = tmp_path / "r"
    shutil.copytree(saved, folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["columns"]["x"]["labels"] = ["q1", "q2", "q3", "q4"]
    (folder / "summary.json").write_text(json.dumps(summary))
    code, _, err = call(capsys, "view", "--result", str(folder), "--html",
                        str(tmp_path / "v.html"))
    assert_one_line(err, code, 2, "cannot be shown: its columns are not those of a 'amb' run")


# ---- viewing a failed run --------------------------------------------------------------------
def test_view_of_a_failed_run_with_no_row(capsys, saved, tmp_path):
    res = Result.load(saved)
    Result(arrays={k: v[:0] for k, v in res.arrays.items() if k not in res.aliases},
           signals=res.signals, spec=res.spec, status="failed", failure="diverged at once",
           aliases=dict(res.aliases)).save(tmp_path / "r")
    code, _, err = call(capsys, "view", "--result", str(tmp_path / "r"), "--html",
                        str(tmp_path / "v.html"))
    assert_one_line(err, code, 1, "failed before recording a row", "diverged at once")


def test_view_of_a_short_failed_run_shows_what_was_recorded(capsys, saved, tmp_path):
    res = Result.load(saved)
    Result(arrays={k: v[:2] for k, v in res.arrays.items() if k not in res.aliases},
           signals=res.signals, spec=res.spec, status="failed", failure="diverged",
           aliases=dict(res.aliases)).save(tmp_path / "r")
    code, out, err = call(capsys, "view", "--result", str(tmp_path / "r"), "--html",
                          str(tmp_path / "v.html"))
    assert code == 0 and "Traceback" not in err and (tmp_path / "v.html").is_file()
    assert "showing what was recorded" in err


# ---- tracebacks from the CLI -----------------------------------------------------------------
def test_an_os_error_while_writing_is_one_line(capsys, tmp_path, monkeypatch):
    def full(self, out):
        raise OSError(28, "No space left on device", str(out))
    monkeypatch.setattr(Result, "save", full)
    code, _, err = call(capsys, "run", "hvac-paper", "--set", "horizon=10", "--quiet",
                        "--out", str(tmp_path / "o"))
    assert_one_line(err, code, 1, "No space left on device", str(tmp_path / "o"))


def test_an_internal_error_is_one_line(capsys, monkeypatch):
    def broken(args):
        raise RuntimeError("something nobody expected")
    monkeypatch.setattr(cli, "cmd_list", broken)
    code, _, err = call(capsys, "list")
    assert_one_line(err, code, 1, "internal error: RuntimeError: something nobody expected",
                    "MJDOB_DEBUG=1")


def test_ctrl_c_is_130(capsys, monkeypatch):
    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr("mjdob.sim.run", interrupted)
    code, _, err = call(capsys, "run", "hvac-paper", "--set", "horizon=10", "--quiet")
    assert_one_line(err, code, 130, "mjdob: interrupted")


def test_argparse_errors_are_one_line(capsys):
    code, _, err = call(capsys, "run")
    assert_one_line(err, code, 2, "the following arguments are required: scenario")
    code, _, err = call(capsys, "frobnicate")
    assert_one_line(err, code, 2, "invalid choice")
    code, _, err = call(capsys, "reproduce", "--jobs", "x")
    assert_one_line(err, code, 2, "--jobs")


def _mjdob(*argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "mjdob", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_a_closed_pipe_ends_quietly():
    proc = _mjdob("list")
    proc.stdout.close()   # the reader goes away before mjdob writes
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 141 and err == ""


def test_sigterm_is_143_with_one_line(capsys, monkeypatch):
    """SIGTERM during a run: raised where the process is (so cleanups run), one line,
    143. The handler is the CLI's own, restored afterwards."""
    before = signal.getsignal(signal.SIGTERM)

    def terminated(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)   # the handler raises here
        raise AssertionError("SIGTERM was not turned into an exception")
    monkeypatch.setattr("mjdob.sim.run", terminated)
    code, _, err = call(capsys, "run", "hvac-paper", "--set", "horizon=10", "--quiet")
    assert_one_line(err, code, 143, "mjdob: terminated")
    assert signal.getsignal(signal.SIGTERM) == before


# ---- docs and messages -----------------------------------------------------------------------
def test_version_and_help(capsys):
    code, out, _ = call(capsys, "--version")
    assert code == 0 and out.strip() == f"mjdob {mjdob.__version__}"
    code, out, _ = call(capsys, "--help")
    assert code == 0 and "``" not in out and "usage: mjdob" in out


def test_show_states_the_units_and_the_paper_conversions(capsys):
    import tomllib
    code, out, _ = call(capsys, "show", "hvac-paper")
    assert code == 0
    assert "horizon = 86400.0  # s = 24 h" in out
    assert "kWh/K" in out and "(5000 kg/h)" in out         # the parameter notes
    assert "K/s = 30 K/h" in out                            # the load, per hour
    assert "1/s = -60, -70, -80 1/h" in out                 # the ESO's poles, per hour
    assert tomllib.loads(out) == mjdob.get_scenario("hvac-paper").to_dict()


@pytest.mark.parametrize("setting, fragment, not_fragment", [
    ("noise=[1, 2]", "expected 0 or 1 standard deviation", "0, 1 or 1"),
    ("disturbances.0.value=[1, 2]", "expected 1 value for this channel", "1 or 1"),
])
def test_messages_read_right(capsys, setting, fragment, not_fragment):
    code, _, err = call(capsys, "show", "hvac-paper", "--set", setting)
    assert_one_line(err, code, 2, fragment)
    assert not_fragment not in err


def test_index_into_an_empty_list_reads_right(capsys):
    code, _, err = call(capsys, "show", "hvac-paper", "--set", "disturbances=[]",
                        "--set", "disturbances.1.value=2")
    assert_one_line(err, code, 2, "the list is empty; index must be 0 to add an item")
    assert "0..-1" not in err
    code, out, err = call(capsys, "show", "hvac-paper", "--set",
                          "disturbances.3={kind = 'constant', channel = 'w', value = 1e-3}")
    assert code == 0 and out.count("[[disturbances]]") == 4


# ---- reproduce: failures isolated, Ctrl-C keeps files, --resume -------------------------------
@pytest.fixture
def short_paper(monkeypatch):
    """'mjdob reproduce' on the paper scenarios shortened to a few ticks each (in-process:
    --jobs 1), with a record of which scenarios ran."""
    import mjdob.scenarios as registry
    real = registry.get
    ran = []

    def short(name):
        sc = real(name)
        return mjdob.apply_overrides(sc, [f"horizon={30 * sc.dt_control}"])
    monkeypatch.setattr(registry, "get", short)
    real_run = cli.run_one

    def counting(sc, *a, **k):
        ran.append(sc.name)
        return real_run(sc, *a, **k)
    monkeypatch.setattr(cli, "run_one", counting)
    monkeypatch.setattr(cli, "_REPRODUCE_HOOKS", [])   # no 3D views: quick
    return ran


def test_one_failed_scenario_does_not_stop_the_others(capsys, tmp_path, short_paper,
                                                      monkeypatch):
    import mjdob.scenarios as registry
    shortened = registry.get

    def broken(name):
        if name == "hvac-paper-nodob":
            raise mjdob.ConfigError("observer.poles: broken on purpose")
        return shortened(name)
    monkeypatch.setattr(registry, "get", broken)
    code, out, err = call(capsys, "reproduce", "--only", "hvac", "--only", "amb",
                          "--jobs", "1", "--out", str(tmp_path))
    assert code == 1 and "Traceback" not in err
    assert "hvac-paper-nodob: observer.poles: broken on purpose" in err
    assert "fig1-hvac: not made, hvac-paper-nodob did not run" in err
    assert (tmp_path / "fig2_amb.png").is_file()             # the AMB figure is made
    assert Result.load(tmp_path / "hvac-paper").ok


def test_ctrl_c_keeps_finished_files_and_resume_runs_the_rest(capsys, tmp_path,
                                                               short_paper, monkeypatch):
    def interrupt_second(results, out):
        if len(short_paper) == 2:
            raise KeyboardInterrupt
        return []
    monkeypatch.setattr(cli, "_REPRODUCE_HOOKS", [interrupt_second])
    code, _, err = call(capsys, "reproduce", "--only", "hvac", "--jobs", "1", "--out",
                        str(tmp_path))
    assert_one_line(err, code, 130, "interrupted", "--resume")
    assert short_paper == ["hvac-paper", "hvac-paper-nodob"]
    assert Result.load(tmp_path / "hvac-paper").ok          # finished files are kept
    assert not list(tmp_path.rglob("*.tmp"))
    monkeypatch.setattr(cli, "_REPRODUCE_HOOKS", [])
    short_paper.clear()
    code, _, err = call(capsys, "reproduce", "--only", "hvac", "--jobs", "1", "--out",
                        str(tmp_path), "--resume")
    assert code == 0, err
    assert short_paper == []         # both results are complete: nothing runs again
    assert "hvac-paper: ok kept (--resume)" in err and (tmp_path / "fig1_hvac.png").is_file()
    # a changed spec is not kept
    summary = json.loads((tmp_path / "hvac-paper" / "summary.json").read_text())
    summary["spec"]["seed"] = 99
    (tmp_path / "hvac-paper" / "summary.json").write_text(json.dumps(summary))
    code, _, err = call(capsys, "reproduce", "--only", "hvac", "--jobs", "1", "--out",
                        str(tmp_path), "--resume")
    assert code == 0 and short_paper == ["hvac-paper"]


def test_worker_processes_are_stopped_at_once_on_ctrl_c():
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with cli._Processes(1) as pool:
            pool.imap(time.sleep, [60])
            time.sleep(1.0)
            procs = list(pool.ex._processes.values())
            raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 30
    assert procs and not any(p.is_alive() for p in procs)


@pytest.mark.slow
def test_ctrl_c_of_a_real_reproduce_with_workers(tmp_path):
    """The whole paper in two worker processes, Ctrl-C a few seconds in: exit 130, one
    line, no temporary file, every folder written is complete; --resume finishes it."""
    out = tmp_path / "paper"
    proc = _mjdob("reproduce", "--out", str(out), "--jobs", "2",
                  preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(6.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("reproduce finished before the interrupt (a fast machine)")
    assert_one_line(err, proc.returncode, 130, "interrupted", "--resume")
    assert not list(out.rglob("*.tmp"))
    for summary in out.glob("*/summary.json"):
        Result.load(summary.parent)
    proc = _mjdob("reproduce", "--out", str(out), "--jobs", "2", "--resume")
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
