"""Issue 19: the sweep layer's folders, files and options get the care of a single run.

One test (or a parametrized family) per class of the issue, A-K, the Python API and the
"also" items. Each checks the class's property: one line, exit 2 for bad input (no
traceback, no "internal error"), nothing written or overwritten, before any work.
"""
from __future__ import annotations

import json
import shutil

import pytest

import mjdob
from mjdob import sweep
from mjdob.cli import main
from mjdob.errors import ConfigError, ResultError

# 2 x 2 short HVAC runs: a few seconds
SPEC = ('base = "hvac-paper"\nreplicates = 2\n[set]\nhorizon = 3600.0\n'
        'dt_control = 1.0\ndt_physics = 1.0\n[grid]\n"mismatch.C2" = [0.0, 0.2]\n')


def spec_file(tmp_path, text=SPEC):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def call(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def refused(code, err, *words):
    """Exit 2, one line on stderr naming ``words``, no internal error."""
    assert code == 2, err
    assert err.startswith("mjdob: error:") and err.count("\n") == 1, err
    assert "internal error" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) \
        if folder.exists() else None


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished sweep folder (copied by each test that damages it)."""
    root = tmp_path_factory.mktemp("done")
    spec = spec_file(root)
    assert main(["sweep", str(spec), "--out", str(root / "out"), "--quiet"]) == 0
    return spec, root / "out"


def copy(finished, tmp_path):
    spec, out = finished
    dst = tmp_path / "out"
    shutil.copytree(out, dst)
    return spec, dst


def files_bytes(folder):
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# ---- A: damaged sweep folders ---------------------------------------------------------------
PART = "parts/runs_0000000_0000003.json"
DAMAGE = {
    "empty list part": (PART, b"[]"),
    "truncated part": (PART, None),        # cut in half below
    "part of a table": (PART, b'{"a": 1}'),
    "part with a wrong run id": (PART, "run"),
    "part with a bad status": (PART, "status"),
    "sweep.json not json": ("sweep.json", b"{not json"),
    "sweep.json a list": ("sweep.json", b"[]"),
    "sweep.json empty": ("sweep.json", b""),
    "sweep.json without runs": ("sweep.json", "runs"),
}


def _damage(out, path, how):
    p = out / path
    if how is None:
        p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])
    elif how == "run":
        rows = json.loads(p.read_text())
        rows[1]["run"] = 7
        p.write_text(json.dumps(rows))
    elif how == "status":
        rows = json.loads(p.read_text())
        rows[0]["status"] = "fine"
        p.write_text(json.dumps(rows))
    elif how == "runs":
        meta = json.loads(p.read_text())
        del meta["runs"]
        p.write_text(json.dumps(meta))
    else:
        p.write_bytes(how)


@pytest.mark.parametrize("what", list(DAMAGE))
def test_A_a_damaged_sweep_folder_is_refused_on_resume_and_nothing_is_overwritten(
        finished, tmp_path, capsys, what):
    spec, out = copy(finished, tmp_path)
    path, how = DAMAGE[what]
    _damage(out, path, how)
    before = files_bytes(out)
    code, _, err = call(capsys, "sweep", spec, "--out", out, "--resume", "--quiet")
    refused(code, err, str(out / path))
    assert files_bytes(out) == before            # nothing rewritten, runs.csv kept
    assert ".tmp" not in err and "JSONDecodeError" not in err


def test_A_a_part_replaced_by_a_folder_is_refused(finished, tmp_path, capsys):
    spec, out = copy(finished, tmp_path)
    (out / PART).unlink()
    (out / PART).mkdir()
    code, _, err = call(capsys, "sweep", spec, "--out", out, "--resume", "--quiet")
    refused(code, err, "expected a file, found a folder")


@pytest.mark.parametrize("damage, words", [
    (lambda t: t.splitlines()[0] + "\n", "0 row(s), but sweep.json lists 4 runs"),
    (lambda t: "\n".join(t.splitlines()[:2] + t.splitlines()[3:]) + "\n",
     "3 row(s), but sweep.json lists 4 runs"),                                 # a row deleted
    (lambda t: "\n".join([t.splitlines()[0], t.splitlines()[2], t.splitlines()[1],
                          *t.splitlines()[3:]]) + "\n", "line 2: run is"),  # rows swapped
    (lambda t: "garbage\x00,,\n1,2\n", "no column"),
    (lambda t: t.replace(",ok,", ",maybe,", 1), "status is 'maybe'"),
    (lambda t: "", "no column run"),
])
def test_A_report_checks_runs_csv_against_sweep_json(finished, tmp_path, capsys, damage,
                                                     words):
    _, out = copy(finished, tmp_path)
    csv = out / "runs.csv"
    csv.write_text(damage(csv.read_text()))
    code, _, err = call(capsys, "report", out)
    refused(code, err, str(csv), words)
    assert not (out / "report.md").exists()


def test_A_report_of_a_good_folder_still_works(finished, tmp_path, capsys):
    _, out = copy(finished, tmp_path)
    code, stdout, _ = call(capsys, "report", out)
    assert code == 0 and "report.md" in stdout


BASE = {"name": "paper", "kind": "scenarios", "entries": {"hvac-paper": {
    "status": "ok", "kpis": {"rms_tracking_error.x2 [K]": {"value": 0.1, "tol": 1e-9}}}}}


def _with(path, *keys_value):
    data = json.loads(json.dumps(BASE))
    *keys, value = keys_value
    d = data
    for k in keys[:-1]:
        d = d[k]
    if value is KeyError:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value
    return data


E = ("entries", "hvac-paper")
K = E + ("kpis", "rms_tracking_error.x2 [K]")
BAD_BASELINES = {
    "truncated": (b'{"name": "paper", "ki', "not valid JSON"),
    "empty": (b"", "empty"),
    "a list": (b"[]", "expected a table"),
    "no entries": (_with(None, "entries", KeyError), "'entries'"),
    "tol null": (_with(None, *K, "tol", None), "tol is None"),
    "tol negative": (_with(None, *K, "tol", -1.0), "tol is -1.0"),
    "value text": (_with(None, *K, "value", "abc"), "value is 'abc'"),
    "unknown kpi": (_with(None, *E, "kpis", {"wobble.x [K]": {"value": 1.0, "tol": 0.1}}),
                    "unknown KPI"),
    "unknown scenario": (_with(None, "entries", {"nope": BASE["entries"]["hvac-paper"]}),
                         "unknown scenario 'nope'"),
    "unknown kind": (_with(None, "kind", "other"), "kind is 'other'"),
}


@pytest.mark.parametrize("what", list(BAD_BASELINES))
def test_A_a_broken_baseline_is_refused_before_any_run(tmp_path, capsys, monkeypatch, what):
    import mjdob.baselines as bl
    monkeypatch.setattr(bl, "scenario_kpis", lambda *a, **k: pytest.fail("ran"))
    data, words = BAD_BASELINES[what]
    (tmp_path / "paper.json").write_bytes(data if isinstance(data, bytes)
                                          else json.dumps(data).encode())
    code, _, err = call(capsys, "check", "--dir", tmp_path)
    refused(code, err, str(tmp_path / "paper.json"), words)
    assert "moved:" not in err


def test_A_the_shipped_baselines_pass_their_schema():
    import mjdob.baselines as bl
    for name in bl.names():
        assert bl.load(name)["entries"]


# ---- B: seed is not a factor ----------------------------------------------------------------
@pytest.mark.parametrize("table", ["grid", "random"])
@pytest.mark.parametrize("value", ["[1.5]", "[-3]", "[0, 1]",
                                   '{ dist = "uniform", low = 0, high = 9 }'])
def test_B_a_seed_factor_is_refused_with_replicates_named(tmp_path, capsys, table, value):
    text = f'base = "hvac-paper"\n[{table}]\n"seed" = {value}\n'
    code, _, err = call(capsys, "sweep", spec_file(tmp_path, text), "--out", tmp_path / "o")
    refused(code, err, f"sweep.{table}.seed", "replicates")
    assert not (tmp_path / "o").exists()


# ---- C: a refused sweep leaves nothing ----------------------------------------------------
@pytest.mark.parametrize("text, extra", [
    (SPEC.replace("horizon = 3600.0", "horizon = 1e12"), ()),
    (SPEC, ("--cluster", "tcp://[::1:8786")),
    (SPEC + '"observer.poles" = [[1.0, 2.0]]\n', ()),
    (SPEC.replace("replicates = 2", "replicates = 100000000"), ()),
])
def test_C_a_refused_sweep_writes_nothing(tmp_path, capsys, text, extra):
    out = tmp_path / "o"
    code, _, err = call(capsys, "sweep", spec_file(tmp_path, text), "--out", out, *extra)
    assert code == 2, err
    assert tree(out) is None


def test_C_an_unreachable_scheduler_leaves_no_files(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import mjdob.cluster as C
    monkeypatch.setattr(C, "CONNECT_TIMEOUT", 1.0)
    out = tmp_path / "o"
    code, _, err = call(capsys, "sweep", spec_file(tmp_path), "--out", out, "--cluster",
                        "tcp://127.0.0.1:1", "--quiet")
    refused(code, err, "no Dask scheduler answered")
    assert tree(out) is None


def test_C_an_empty_out_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = call(capsys, "sweep", spec_file(tmp_path), "--out", "")
    refused(code, err, "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


# ---- D: --out checked before work -----------------------------------------------------------
@pytest.mark.parametrize("where", ["file", "under-file", "/proc/mjdob-x", "/sys/mjdob-x",
                                   "result"])
def test_D_out_is_checked_before_work(tmp_path, capsys, monkeypatch, where):
    monkeypatch.setattr(sweep, "expand", lambda spec: pytest.fail("worked"))
    afile = tmp_path / "f"
    afile.write_text("x")
    res = tmp_path / "res"
    res.mkdir()
    (res / "summary.json").write_text("{}")
    out = {"file": afile, "under-file": afile / "sub", "result": res}.get(where, where)
    code, _, err = call(capsys, "sweep", spec_file(tmp_path), "--out", out)
    refused(code, err, "--out")


def test_D_resume_keep_results_on_a_sweep_without_results_is_refused(finished, tmp_path,
                                                                     capsys):
    spec, out = copy(finished, tmp_path)
    code, _, err = call(capsys, "sweep", spec, "--out", out, "--resume", "--keep-results")
    refused(code, err, "--keep-results", "no result folder")
    assert not (out / "results").exists()


# ---- E: the sweep's size, and progress --------------------------------------------------------
def test_E_a_sweep_above_the_run_limit_is_refused_at_once(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, "base_scenario", lambda spec: pytest.fail("planned"))
    text = SPEC.replace("replicates = 2", "replicates = 100000000")
    code, _, err = call(capsys, "sweep", spec_file(tmp_path, text), "--out", tmp_path / "o")
    refused(code, err, "200,000,000 runs", "MJDOB_MAX_RUNS")


def test_E_the_plan_of_a_sweep_is_held_to_the_memory_limit(monkeypatch):
    monkeypatch.setattr(sweep, "base_scenario", lambda spec: pytest.fail("planned"))
    monkeypatch.setenv("MJDOB_MAX_MEMORY", "64M")
    with pytest.raises(ConfigError, match=r"10,000 runs .* above the limit of 64 MiB"):
        sweep.expand(sweep.spec_from_dict({"base": "hvac-paper", "replicates": 10000}))


def test_E_the_limit_can_be_raised_and_a_long_check_reports_progress(tmp_path, monkeypatch):
    from mjdob import sweep_files as sf
    monkeypatch.setenv("MJDOB_MAX_RUNS", "3")
    with pytest.raises(ConfigError, match="more than the limit of 3"):
        sweep.expand(sweep.spec_from_dict({"base": "hvac-paper", "replicates": 4}))
    monkeypatch.setenv("MJDOB_MAX_RUNS", "0")
    with pytest.raises(ConfigError, match="MJDOB_MAX_RUNS: expected a whole number"):
        sweep.expand(sweep.spec_from_dict({"base": "hvac-paper"}))
    seen, clock = [], [0.0]
    monkeypatch.setattr("time.perf_counter", lambda: clock[0])
    note = sf.note_every(seen.append, seconds=5.0)
    note(0, 10, "x")          # at once: nothing
    clock[0] = 1.5
    note(1, 10, "x")          # after a second: a line
    clock[0] = 2.0
    note(2, 10, "x")          # then not before 5 s more
    assert seen == ["x: 1 / 10"]


def test_E_a_large_sweep_says_what_it_does_before_planning(tmp_path, monkeypatch):
    def stop(spec):
        raise ConfigError("stop")
    monkeypatch.setattr(sweep, "expand", stop)
    seen = []
    with pytest.raises(ConfigError, match="stop"):
        sweep.run_sweep(sweep.spec_from_dict({"base": "hvac-paper", "replicates": 5000}),
                        tmp_path / "o", log=seen.append)
    assert seen == ["sweep: 5,000 runs; planning them and checking each run's scenario"]


def test_E_check_and_margin_say_what_they_do_at_once(tmp_path, capsys, monkeypatch):
    import mjdob.baselines as bl
    monkeypatch.setattr(bl, "check", lambda *a, **k: [])
    _, _, err = call(capsys, "check")
    assert "check: paper: rerunning" in err
    import mjdob.margin as M
    monkeypatch.setattr(M, "search", lambda *a, **k: M.MarginResult(
        "C2", 0.5, M.Side(-0.1, -0.11, -0.9), M.Side(0.1, 0.11, 0.9), 1, 0.01, 1.5, 0.005, "w"))
    code, _, err = call(capsys, *HVAC_MARGIN)
    assert code == 0 and err.startswith("margin: ")


def test_E_keep_results_is_refused_when_the_disk_cannot_hold_it(tmp_path, capsys,
                                                                monkeypatch):
    import collections
    Usage = collections.namedtuple("Usage", "total used free")
    monkeypatch.setattr("shutil.disk_usage", lambda p: Usage(10, 10, 10))
    code, _, err = call(capsys, "sweep", spec_file(tmp_path), "--out", tmp_path / "o",
                        "--keep-results")
    refused(code, err, "--keep-results", "of disk")
    assert tree(tmp_path / "o") is None


# ---- F: delays shorter than the run -----------------------------------------------------------
@pytest.mark.parametrize("field", ["sensor.delay", "actuator.delay"])
@pytest.mark.parametrize("delay", ["1e6", "1e9", "3600.0"])
def test_F_a_delay_of_the_whole_run_is_refused(field, delay):
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["horizon=3600.0"])
    with pytest.raises(ConfigError, match=rf"{field}\[0\]: .* not shorter than the run"):
        mjdob.apply_overrides(sc, [f"{field}=[{delay}]"])


def test_F_the_memory_pre_flight_counts_the_delay_lines():
    from mjdob.preflight import check_delays, delay_bytes
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"), ["sensor.delay=[8640.0]"])
    assert delay_bytes(sc, 1, 1) == pytest.approx(8 * (86400 + 2))
    with pytest.raises(ConfigError, match="sensor.delay / actuator.delay: the delay lines"):
        check_delays(sc, 1, 1, max_memory=1000)


# ---- G: chirps below Nyquist --------------------------------------------------------------
@pytest.mark.parametrize("name, f", [("hvac-paper", "f1 = 100.0"), ("hvac-paper", "f0 = 6.0"),
                                     ("amb-paper", "f1 = 1e6")])
def test_G_a_chirp_above_nyquist_is_refused_as_a_sine_is(name, f):
    sc = mjdob.get_scenario(name)
    ch = sc.to_dict()["disturbances"][0]["channel"]
    with pytest.raises(ConfigError, match=rf"disturbances\[0\]\.f[01]: .* Nyquist"):
        mjdob.apply_overrides(sc, [f'disturbances=[{{kind = "chirp", channel = "{ch}", '
                                   f'amplitude = 1.0, {f}}}]'])


# ---- H: every option checked before any work ----------------------------------------------
def _no_work(monkeypatch):
    import mjdob.batch
    import mjdob.sim
    monkeypatch.setattr(mjdob.sim, "run", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(mjdob.batch, "run_batch", lambda *a, **k: pytest.fail("ran"))


HVAC_MARGIN = ["margin", "hvac-paper", "--set", "dt_control=1.0", "--set", "dt_physics=1.0",
               "--set", "horizon=3600.0", "--param", "C2", "--array", "x", "--target", "20",
               "--label", "x1", "--bound", "0.5"]


@pytest.mark.parametrize("argv, words", [
    (["sweep", "S", "--out", "O", "--cluster", "local:²"], "local:N needs a whole number"),
    (["sweep", "S", "--out", "O", "--cluster", "tcp://[::1:8786"], "in brackets"),
    (HVAC_MARGIN + ["--limit", "5"], "--limit: "),
    (HVAC_MARGIN[:-4] + ["--label", "nope", "--bound", "0.5"], "--label: x has no column"),
    (HVAC_MARGIN + ["--t-from", "1e9"], "--t-from"),
    (HVAC_MARGIN + ["--bound", "inf"], "--bound"),
    (["period", "hvac-paper", "--k-min", "10", "--k-max", "5"], "--k-max: must be >="),
    (["period", "hvac-paper", "--k-min", "0"], "--k-min"),
    (["period", "hvac-paper", "--forms", "nope"], "--forms"),
    (["period", "hvac-paper", "--plot", "OUT.txt"], "--plot"),
    (["compare-observers", "hvac-paper", "--out", "O", "--t-from", "1e9"], "--t-from"),
    (["report", "D", "--metric", "status"], "not a metric"),
    (["report", "D", "--metric", "run"], "not a metric"),
])
def test_H_options_are_checked_before_any_work(finished, tmp_path, capsys, monkeypatch,
                                               argv, words):
    _no_work(monkeypatch)
    _, out = copy(finished, tmp_path)
    subs = {"S": str(spec_file(tmp_path)), "O": str(tmp_path / "o"), "D": str(out),
            "OUT.txt": str(tmp_path / "out.txt")}
    code, _, err = call(capsys, *[subs.get(a, a) for a in argv])
    refused(code, err, words)
    assert not (tmp_path / "o").exists() and not (tmp_path / "out.txt").exists()


# ---- I: a requirement lost at nominal -------------------------------------------------------
def test_I_a_requirement_lost_at_nominal_is_said_so(capsys):
    code, out, _ = call(capsys, *HVAC_MARGIN[:-1], "1e-9")
    assert code == 1 and "fails at nominal" in out and "+0.0 %" not in out


# ---- J: messages name the right field -------------------------------------------------------
def test_J_a_truncnormal_failure_names_its_factor(tmp_path):
    spec = sweep.spec_from_dict({"base": "hvac-paper", "random": {"mismatch.C2": {
        "dist": "truncnormal", "mean": 0.0, "std": 1e-3, "low": 5.0, "high": 6.0}}})
    with pytest.raises(ConfigError, match=r"^sweep\.random\.mismatch\.C2: "):
        sweep.expand(spec)


def test_J_a_drift_closing_the_air_gap_names_the_drift():
    with pytest.raises(ConfigError) as err:
        mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), [
            'drift=[{param = "s0", amount = -0.9, shape = "ramp", duration = 1.0}]'])
    assert str(err.value).startswith("drift[0].amount: at the drift's extreme s0 = ")


def test_J_period_k_min_0_names_k_min(capsys):
    code, _, err = call(capsys, "period", "hvac-paper", "--k-min", "0")
    refused(code, err, "--k-min")
    assert "dt_control" not in err


# ---- K: no Dask traceback for a malformed address -------------------------------------------
@pytest.mark.parametrize("address", ["tcp://[::1:8786", "tcp://::1:8786", "tcp://a b:1",
                                     "tcp://[1.2.3.4]:5", "tcp://h:٣٣"])
def test_K_a_malformed_address_is_refused_before_dask(tmp_path, capsys, monkeypatch,
                                                      address):
    import mjdob.cluster as C
    monkeypatch.setattr(C, "client_for", lambda *a, **k: pytest.fail("connected"))
    code, _, err = call(capsys, "sweep", spec_file(tmp_path), "--out", tmp_path / "o",
                        "--cluster", address)
    refused(code, err, "--cluster")


# ---- Python API -----------------------------------------------------------------------------
def test_api_run_batch_of_one_scenario_is_one_line():
    with pytest.raises(ConfigError, match="run_batch: expected a list of Scenarios"):
        mjdob.run_batch(mjdob.get_scenario("hvac-paper"))


@pytest.mark.parametrize("kw, words", [
    ({"jobs": 0}, "jobs: expected a whole number >= 1"),
    ({"jobs": 1.5}, "jobs:"), ({"progress": 5}, "progress: expected a function"),
    ({"resume": "yes"}, "resume:"), ({"log": 3}, "log:"),
])
def test_api_run_sweep_checks_its_arguments_before_any_file(tmp_path, kw, words):
    spec = sweep.spec_from_dict({"base": "hvac-paper"})
    with pytest.raises(ConfigError, match=words):
        sweep.run_sweep(spec, tmp_path / "o", **kw)
    assert not (tmp_path / "o").exists()


def test_api_tuples_are_taken_where_lists_are():
    spec = sweep.spec_from_dict({"base": "hvac-paper", "grid": {"mismatch.C2": (0.0, 0.1)}})
    assert spec.grid["mismatch.C2"] == (0.0, 0.1)
    assert len(sweep.expand(spec)) == 2


# ---- also -----------------------------------------------------------------------------------
def test_also_run_refuses_a_folder_holding_a_result_unless_force(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["run", "hvac-paper", "--set", "horizon=600.0", "--set", "dt_control=1.0",
            "--set", "dt_physics=1.0", "--out", out, "--quiet"]
    assert call(capsys, *argv)[0] == 0
    before = (out / "summary.json").read_bytes()
    code, _, err = call(capsys, *argv[:-3], "--set", "mismatch.C2=0.1", "--out", out,
                        "--quiet")
    refused(code, err, "already holds a result", "--force")
    assert (out / "summary.json").read_bytes() == before
    assert call(capsys, *argv, "--force")[0] == 0


def test_also_a_failed_run_says_so_on_stderr(tmp_path, capsys):
    code, out, err = call(capsys, "run", "hvac-paper", "--set", "horizon=21600",
                          "--set", "dt_control=60", "--set", "dt_physics=60", "--out",
                          tmp_path / "f", "--quiet")
    assert code == 1 and "failed" in err and "failed" not in out
