"""The sweep's run path on short runs (fast enough for the mutation selection of
scripts/mutation.sh): resume runs only the missing chunks and gives the same file, a used
folder and a changed spec are refused word for word, a diverging run is a failed row with
its failure text, and runs.csv holds the rows in run order with exact floats."""
import json
import math

import numpy as np
import pytest

import mjdob
from mjdob import sweep

SPEC = {"base": "hvac-paper", "replicates": 2, "set": {"horizon": 600.0},
        "grid": {"disturbances.0.value": [30.0 / 3600, 50.0]}}


def test_resume_runs_only_the_missing_chunks_and_gives_the_same_file(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "CHUNK", 1)
    spec = sweep.spec_from_dict(SPEC)
    seen = []
    full = sweep.run_sweep(spec, tmp_path, progress=lambda d, n: seen.append((d, n)))
    assert seen == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    data = full.read_bytes()
    parts = sorted((tmp_path / "parts").iterdir())
    assert [p.name for p in parts] == [f"runs_{i:07d}_{i:07d}.json" for i in range(4)]
    kept = parts[1].read_bytes()
    for i in (0, 2, 3):
        parts[i].unlink()  # as if the sweep had stopped after its second task
    calls = []
    real = sweep._rows
    monkeypatch.setattr(sweep, "_rows", lambda scs, plans, *rest: calls.append(
        [p.index for p in plans]) or real(scs, plans, *rest))
    seen.clear()
    assert sweep.run_sweep(spec, tmp_path, resume=True,
                           progress=lambda d, n: seen.append((d, n))).read_bytes() == data
    assert calls == [[0], [2], [3]] and parts[1].read_bytes() == kept
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["spec"] == spec.to_dict() and [r["index"] for r in meta["runs"]] == [0, 1, 2, 3]
    assert [r["seed"] for r in meta["runs"]] == [p.seed for p in sweep.expand(spec)]
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.run_sweep(spec, tmp_path)  # a used folder without --resume
    assert str(err.value) == (f"--out: {tmp_path} holds runs of a sweep; pass --resume to "
                              "continue it, or choose an empty folder")
    other = sweep.spec_from_dict({**SPEC, "replicates": 1})
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.run_sweep(other, tmp_path, resume=True)
    assert str(err.value) == (f"--resume: {tmp_path / 'sweep.json'} describes another sweep "
                              "(spec or runs differ); use a new --out folder")


def test_resume_of_a_finished_sweep_runs_nothing(tmp_path, monkeypatch):
    spec = sweep.spec_from_dict({**SPEC, "replicates": 1})
    data = sweep.run_sweep(spec, tmp_path).read_bytes()
    monkeypatch.setattr(sweep, "_rows", lambda *a: pytest.fail("ran a finished chunk"))
    assert sweep.run_sweep(spec, tmp_path, resume=True).read_bytes() == data


def test_a_diverging_run_is_a_failed_row_and_the_rows_are_in_run_order(tmp_path):
    spec = sweep.spec_from_dict(SPEC)
    path = sweep.run_sweep(spec, tmp_path)
    rows = sweep.read_runs(path)
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert [r["replicate"] for r in rows] == [0, 1, 0, 1]
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "failed"]
    assert [r["disturbances.0.value"] for r in rows] == [30.0 / 3600] * 2 + [50.0] * 2
    assert rows[0]["failure"] == "" and "diverged" in rows[2]["failure"]
    base = mjdob.get_scenario("hvac-paper").seed
    assert [r["seed"] for r in rows] == [base, base + 1, base, base + 1]
    # the header: run, replicate, seed, the factors, status, failure, then the metrics
    header = path.read_text().splitlines()[0].split(",")
    assert header[:6] == ["run", "replicate", "seed", "disturbances.0.value", "status",
                          "failure"]
    assert all("[" in k for k in header[6:]) and header[6:]
    # floats are written exactly (repr), so the csv reads back to the same bits
    res = mjdob.run(mjdob.apply_overrides(mjdob.get_scenario("hvac-paper"),
                                          ["horizon=600.0", *sweep.expand(spec)[0].overrides]))
    want = sweep.metric_columns(res)
    for k, v in want.items():
        assert rows[0][k] == v or (math.isnan(v) and math.isnan(rows[0][k])), k


def test_keep_results_saves_every_run_folder(tmp_path):
    spec = sweep.spec_from_dict({**SPEC, "replicates": 1})
    sweep.run_sweep(spec, tmp_path, keep_results=True)
    folders = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert folders == ["run_0000000", "run_0000001"]


# ---- random factors: every refusal word for word, each bound itself, every distribution
def _refusal(random):
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.spec_from_dict({"base": "hvac-paper", "random": {"mismatch.C1": random}})
    return str(err.value)


W = "sweep.random.mismatch.C1"


@pytest.mark.parametrize("value", [0.3, {"low": 0.0, "high": 1.0}])
def test_a_random_factor_without_dist_is_refused_word_for_word(value):
    assert _refusal(value) == (f"{W}: expected {{ dist = ..., ... }} with dist one of uniform, "
                               f"normal, lognormal, truncnormal, got {value!r}")


def test_an_unknown_distribution_is_refused_word_for_word():
    assert _refusal({"dist": "beta"}) == (f"{W}.dist: unknown value 'beta'; allowed: uniform, "
                                          "normal, lognormal, truncnormal")


@pytest.mark.parametrize("value, got", [
    ({"dist": "uniform"}, "none"),
    ({"dist": "uniform", "low": 0.0}, "low"),
    ({"dist": "uniform", "low": 0.0, "high": 1.0, "std": 1.0}, "high, low, std"),
    ({"dist": "lognormal", "mean": 0.0, "std": 1.0}, "mean, std"),
])
def test_the_wrong_parameters_are_named_word_for_word(value, got):
    takes = ", ".join(sweep.DISTS[value["dist"]])
    assert _refusal(value) == f"{W}: a {value['dist']} distribution takes {takes}; got {got}"


@pytest.mark.parametrize("bad", [float("inf"), float("nan"), True, "1"])
def test_a_parameter_that_is_not_a_finite_number_is_refused_word_for_word(bad):
    assert _refusal({"dist": "normal", "mean": 0.0, "std": bad}) == \
        f"{W}.std: expected a finite number, got {bad!r}"


def test_low_must_be_below_high_word_for_word():
    assert _refusal({"dist": "uniform", "low": 0.5, "high": 0.5}) == \
        f"{W}: low must be < high, got 0.5 and 0.5"
    assert _refusal({"dist": "truncnormal", "mean": 0.0, "std": 1.0, "low": 1.0,
                     "high": -1.0}) == f"{W}: low must be < high, got 1.0 and -1.0"


@pytest.mark.parametrize("dist, key", [("normal", "std"), ("lognormal", "sigma"),
                                       ("truncnormal", "std")])
@pytest.mark.parametrize("v", [0.0, -0.5])
def test_a_spread_must_be_above_zero_word_for_word(dist, key, v):
    value = {"dist": dist, "mean": 0.0, key: v}
    if dist == "truncnormal":
        value.update(low=-1.0, high=1.0)
    assert _refusal(value) == f"{W}.{key}: must be > 0, got {v}"


def test_accepted_parameters_are_floats_and_small_spreads_pass():
    spec = sweep.spec_from_dict({"base": "hvac-paper", "random": {
        "mismatch.C1": {"dist": "uniform", "low": -1, "high": 0},
        "mismatch.C2": {"dist": "normal", "mean": 0, "std": 0.5},
        "mismatch.R": {"dist": "lognormal", "mean": 0, "sigma": 1e-300},
        "mismatch.Ro": {"dist": "truncnormal", "mean": 0, "std": 1, "low": -1e-9, "high": 0}}})
    assert spec.random["mismatch.C1"] == {"dist": "uniform", "low": -1.0, "high": 0.0}
    assert spec.random["mismatch.R"] == {"dist": "lognormal", "mean": 0.0, "sigma": 1e-300}
    assert all(type(v) is float for d in spec.random.values() for k, v in d.items()
               if k != "dist")


@pytest.mark.parametrize("dist, numpy_draw", [
    ({"dist": "uniform", "low": -0.3, "high": 0.7}, lambda g: g.uniform(-0.3, 0.7)),
    ({"dist": "normal", "mean": 0.2, "std": 0.05}, lambda g: g.normal(0.2, 0.05)),
    ({"dist": "lognormal", "mean": -1.0, "sigma": 0.4}, lambda g: g.lognormal(-1.0, 0.4)),
])
def test_each_distribution_is_numpys_draw_from_the_same_stream(dist, numpy_draw):
    for seed in range(5):
        got = sweep.draw(dist, np.random.default_rng(seed))
        assert type(got) is float and got == numpy_draw(np.random.default_rng(seed))


def test_truncnormal_rejects_until_a_draw_is_inside_its_closed_bounds():
    dist = {"dist": "truncnormal", "mean": 0.0, "std": 1.0, "low": 0.5, "high": 0.6}
    for seed in range(3):
        ref = np.random.default_rng(seed)
        want = next(v for v in iter(lambda: float(ref.normal(0.0, 1.0)), None)
                    if 0.5 <= v <= 0.6)
        assert sweep.draw(dist, np.random.default_rng(seed)) == want


class _Fixed:
    """A generator whose normal draws are given values, counting the calls."""

    def __init__(self, values):
        self.values, self.calls = list(values), []

    def normal(self, mean, std):
        self.calls.append((mean, std))
        return self.values.pop(0)


def test_truncnormal_keeps_a_draw_exactly_on_a_bound():
    for v in (0.5, 0.6):
        g = _Fixed([0.7, 0.4, v])
        dist = {"dist": "truncnormal", "mean": 0.1, "std": 2.0, "low": 0.5, "high": 0.6}
        assert sweep.draw(dist, g) == v and g.calls == [(0.1, 2.0)] * 3


def test_truncnormal_gives_up_after_ten_thousand_draws_word_for_word():
    g = _Fixed([9.0] * 10000)
    dist = {"dist": "truncnormal", "mean": 0.0, "std": 1e-3, "low": 5.0, "high": 6.0}
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.draw(dist, g)
    assert len(g.calls) == 10000
    assert str(err.value) == ("truncnormal: [5.0, 6.0] holds almost none of "
                              "normal(0.0, 0.001)")
    g = _Fixed([9.0] * 9999 + [5.5])
    assert sweep.draw(dist, g) == 5.5


# ---- the run path's plumbing: parts, metadata, cluster and processes, kept results ----
def test_runs_csv_gathers_every_part_and_sweep_json_lists_every_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "CHUNK", 1)
    spec = sweep.spec_from_dict({**SPEC, "random": {
        "mismatch.C1": {"dist": "uniform", "low": -0.01, "high": 0.01}}})
    rows = sweep.read_runs(sweep.run_sweep(spec, tmp_path))
    assert [r["run"] for r in rows] == [0, 1, 2, 3]  # all four parts, not the last one
    meta = json.loads((tmp_path / "sweep.json").read_text())
    plans = sweep.expand(spec)
    assert meta["runs"] == [{"index": p.index, "replicate": p.replicate, "seed": p.seed,
                             "factors": dict(p.factors)} for p in plans]
    assert (tmp_path / "sweep.json").read_text().startswith('{\n "spec": {\n  "base"')
    assert meta["spec"]["set"] == {"horizon": 600.0}
    assert meta["spec"]["random"] == {"mismatch.C1": {"dist": "uniform", "low": -0.01,
                                                      "high": 0.01}}
    assert not (tmp_path / "results").exists()  # results are kept only when asked


def test_spec_to_dict_names_every_field():
    spec = sweep.spec_from_dict({**SPEC, "random": {
        "mismatch.C1": {"dist": "normal", "mean": 0.0, "std": 0.1}}})
    assert spec.to_dict() == {"base": "hvac-paper", "replicates": 2,
                              "set": {"horizon": 600.0},
                              "grid": {"disturbances.0.value": [30.0 / 3600, 50.0]},
                              "random": {"mismatch.C1": {"dist": "normal", "mean": 0.0,
                                                         "std": 0.1}}}


def test_a_cluster_sweep_checks_the_address_and_hands_the_chunks_over(tmp_path, monkeypatch):
    from mjdob import cluster
    seen = {}
    monkeypatch.setattr(cluster, "check", lambda text: seen.setdefault("check", text)
                        and "TARGET")

    def fake_chunks(target, chunks, tasks, rows, log):
        seen.update(target=target, chunks=chunks, rows=rows, log=log)
        for c, t in zip(chunks, tasks):
            yield c, rows(*t)
    monkeypatch.setattr(cluster, "run_chunks", fake_chunks)
    log = [].append
    spec = sweep.spec_from_dict({**SPEC, "replicates": 1})
    rows = sweep.read_runs(sweep.run_sweep(spec, tmp_path, cluster="local:2", log=log))
    assert seen == {"check": "local:2", "target": "TARGET", "chunks": [[0, 1]],
                    "rows": sweep._rows, "log": log}
    assert [r["status"] for r in rows] == ["ok", "failed"]


def test_jobs_above_one_map_the_chunks_over_spawned_workers(tmp_path, monkeypatch):
    from mjdob import procpool
    seen = {}

    class Pool:
        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False
    monkeypatch.setattr(procpool, "spawn_pool", lambda jobs: seen.setdefault("jobs", jobs)
                        and Pool())

    def fake_map(pool, fn, *iterables):
        seen.update(pool=type(pool), fn=fn)
        return map(fn, *iterables)
    monkeypatch.setattr(procpool, "spawn_map", fake_map)
    monkeypatch.setattr(sweep, "CHUNK", 2)
    spec = sweep.spec_from_dict(SPEC)
    serial = sweep.run_sweep(spec, tmp_path / "a", jobs=1).read_bytes()
    assert seen == {}  # one process: no pool
    assert sweep.run_sweep(spec, tmp_path / "b", jobs=2).read_bytes() == serial
    assert seen == {"jobs": 2, "pool": Pool, "fn": sweep._rows}
    seen.clear()
    monkeypatch.setattr(sweep, "CHUNK", 4)  # one task: no pool even with jobs = 2
    assert sweep.run_sweep(spec, tmp_path / "c", jobs=2).read_bytes() == serial
    assert seen == {}


def test_rows_keep_whole_records_only_when_results_are_kept(tmp_path, monkeypatch):
    import mjdob.batch
    asked = []
    real = mjdob.batch.run_batch
    monkeypatch.setattr(mjdob.batch, "run_batch", lambda scs, **kw: asked.append(kw)
                        or real(scs, **kw))
    spec = sweep.spec_from_dict({**SPEC, "replicates": 1})
    sweep.run_sweep(spec, tmp_path / "a")
    sweep.run_sweep(spec, tmp_path / "b", keep_results=True)
    assert asked == [{"metrics_only": True}, {"metrics_only": False}]


class _Res:
    def __init__(self, metrics):
        self.metrics, self.status, self.failure = metrics, "ok", ""


def test_metric_columns_of_plain_lists_and_scalars_and_numpy_numbers_in_a_part(tmp_path):
    cols = sweep.metric_columns(_Res({"a": [1, 2.5], "b": 3.25, "c": np.float64(0.5)}))
    assert cols == {"a.0": 1.0, "a.1": 2.5, "b": 3.25, "c": 0.5}
    assert [type(v) for v in cols.values()] == [float, float, float, np.float64]
    sweep._write_part(tmp_path / "p.json", [{"run": 0, **cols, "n": np.int64(3)}])
    assert json.loads((tmp_path / "p.json").read_text()) == [
        {"run": 0, "a.0": 1.0, "a.1": 2.5, "b": 3.25, "c": 0.5, "n": 3}]


def test_rows_missing_a_column_get_an_empty_cell_and_lines_end_in_newline(tmp_path):
    # the chunks' rows as the parts hold them (checked on load by mjdob.sweep_files)
    text = sweep._assemble(tmp_path, [[{"run": 0, "x [1]": 0.1}],
                                      [{"run": 1, "y [1]": 2.0}]]).read_bytes()
    assert text == b"run,x [1],y [1]\n0,0.1,\n1,,2.0\n"


# ---- loading a spec: the refusals word for word -----------------------------------------
def test_a_missing_or_malformed_spec_file_is_refused_word_for_word(tmp_path):
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.load_spec(tmp_path / "none.toml")
    assert str(err.value) == (f"sweep spec {tmp_path / 'none.toml'}: cannot read "
                              "(No such file or directory)")
    bad = tmp_path / "bad.toml"
    bad.write_text("base = \n")
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.load_spec(bad)
    assert str(err.value).startswith(f"sweep spec {bad}: malformed TOML: ")


# ---- margins: the scan's and the bisection's probes, the tolerance, the words -----------
class _Probe:
    def __init__(self, rel):
        self.rel, self.ok = rel, True


def _bisect(monkeypatch, holds_below):
    """margin._run replaced: a probe holds while its relative error is inside
    ``holds_below`` (neg, pos); returns the list of probe lists asked."""
    from mjdob import margin as M
    asked = []

    def fake_run(scenarios, param, rel):
        asked.append([float(v) for v in rel])
        return [_Probe(float(v)) for v in rel]
    monkeypatch.setattr(M, "_run", fake_run)
    neg, pos = holds_below
    req = M.Requirement("x", "x1", bound=1.0)
    monkeypatch.setattr(M.Requirement, "ratio",
                        lambda self, r: 0.5 if (neg < r.rel < pos or r.rel == 0) else 2.0)
    monkeypatch.setattr(M.Requirement, "growing", lambda self, r: False)
    monkeypatch.setattr(M, "_check_param", lambda sc, p: None)
    return M, req, asked


def test_the_margin_scans_outward_then_bisects_the_first_pair(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (-0.3, 0.42))
    neg, pos = M.margin("SC", "C1", req, limit=0.8, tol=0.01, probes=3)
    grid = M.scan_points(0.01, 1.5, 0.8)
    assert asked[0] == [0.0] + [-g for g in grid] + grid                # one batch
    assert neg == pytest.approx(-0.3, abs=0.01) and neg > -0.3
    assert pos == pytest.approx(0.42, abs=0.01) and pos < 0.42
    # every round bisects both open sides in one batch of 2 x probes
    assert all(len(a) == 6 for a in asked[1:-1]) and len(asked[-1]) in (3, 6)


def test_a_side_that_holds_up_to_the_limit_returns_the_limit(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (-2.0, 2.0))
    assert M.margin("SC", "C1", req, limit=0.5, tol=0.01, probes=4) == (-0.5, 0.5)
    assert len(asked) == 1                                   # the scan alone
    M, req, asked = _bisect(monkeypatch, (-2.0, 2.0))
    assert M.margin("SC", "C1", req, limit=1.5, probes=2)[0] == -0.999  # short of -1


def test_the_default_scan_and_tolerance(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (-0.25, 2.0))
    res = M.search("SC", "C1", req)
    assert M.scan_points(0.01, 1.5, 0.9)[:3] == pytest.approx([0.01, 0.015, 0.0225])
    assert res.neg.edge > -0.25 and res.neg.resolution <= 0.005 and res.pos.edge == 0.9
    assert len(asked[1]) == 8                                 # 8 probes per side and round


def test_the_bisection_stops_at_a_bracket_tol_wide(monkeypatch):
    # fixed steps of 0.25: 0.25 holds, 0.5 fails, tol 0.25: no bisection
    M, req, asked = _bisect(monkeypatch, (-9.0, 0.3))
    res = M.search("SC", "C1", req, limit=1.0, tol=0.25, step=0.25, growth=1)
    assert res.pos.edge == 0.25 and res.pos.fail == 0.5 and len(asked) == 1


def test_a_first_probe_that_fails_brackets_from_zero(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (-9.0, 0.005))
    res = M.search("SC", "C1", req, limit=1.0, tol=0.001, probes=4)
    assert asked[1] == pytest.approx(list(np.linspace(0.0, 0.01, 6)[1:-1]))
    assert 0.004 <= res.pos.edge < 0.005


def test_a_nominal_run_that_fails_gives_no_margin(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (0.0, 0.0))
    monkeypatch.setattr(M.Requirement, "ratio", lambda self, r: 2.0)
    assert M.margin("SC", "C1", req) == (0.0, 0.0) and len(asked) == 1


def test_requirement_window_edge_words_and_refusal():
    from mjdob.margin import Requirement
    from mjdob.results import Result
    from mjdob.signals import Signals
    t = np.array([0.0, 1.0, 2.0])
    res = Result(arrays={"t": t, "x": np.array([[5.0], [1.0], [0.5]]),
                         "y_ref": np.zeros((3, 1))},
                 signals={"t": Signals(("t",), ("s",)), "x": Signals(("x1",), ("1",)),
                          "y_ref": Signals(("x1",), ("1",))}, spec={}, status="ok")
    assert Requirement("x", "x1", 1.0, target=0.0, t_from=1.0 + 1e-9).error(res) == 1.0
    assert Requirement("x", "x1", 1.0, target=0.0, t_from=1.0 + 2e-9).error(res) == 0.5
    assert Requirement("x", "x1", 1.0).error(res) == 5.0    # the reference column
    with pytest.raises(mjdob.ConfigError) as err:
        Requirement("x", "x1", 1.0, t_from=3.0).error(res)
    assert str(err.value) == "requirement: no recorded row at t >= 3.0 s"
    assert Requirement("x", "x1", 0.5, t_from=2.0).words() == \
        "max |x1 - reference| over t >= 2 s exceeds 0.5"
    assert Requirement("x", "x1", 0.5, target=20.0).words() == \
        "max |x1 - 20| over t >= 0 s exceeds 0.5"


def test_an_unknown_margin_parameter_is_refused_word_for_word():
    from mjdob.margin import _check_param
    sc = mjdob.get_scenario("hvac-paper")
    with pytest.raises(mjdob.ConfigError) as err:
        _check_param(sc, "nope")
    assert str(err.value).startswith("--param: unknown parameter 'nope'; allowed: ")
    allowed = str(err.value).split("allowed: ")[1].split(", ")
    assert "C1" in allowed and "R" in allowed and all(" " not in a for a in allowed)


# ---- the report's words ----------------------------------------------------------------
def _sweep_dir(tmp_path, random, rows, grid=None):
    grid = grid if grid is not None else {"d": [1, 2]}
    # a consistent folder (sweep.json's runs match the rows, as mjdob.sweep_files checks)
    rows = [{"run": r["run"], "replicate": r["run"] % 2, "seed": r["run"] % 2,
             **{k: 0.0 for k in random},
             **{k: v for k, v in r.items() if k != "run"}} for r in rows]
    cols = list(rows[0])
    (tmp_path / "runs.csv").write_text(
        ",".join(cols) + "\n" + "".join(",".join(str(r[c]) for c in cols) + "\n"
                                         for r in rows))
    runs = [{"index": r["run"], "replicate": r["replicate"], "seed": r["seed"],
             "factors": {k: r[k] for k in [*grid, *random]}} for r in rows]
    (tmp_path / "sweep.json").write_text(json.dumps({"spec": {
        "base": "hvac-paper", "grid": grid, "replicates": 2, "random": random},
        "runs": runs}))
    return tmp_path


ROWS = [{"run": 0, "d": 1, "status": "ok", "failure": "", "e [K]": 1.0},
        {"run": 1, "d": 1, "status": "failed", "failure": "x", "e [K]": 9.0},
        {"run": 2, "d": 2, "status": "ok", "failure": "", "e [K]": 3.0},
        {"run": 3, "d": 2, "status": "ok", "failure": "", "e [K]": 5.0}]


def test_the_report_head_word_for_word(tmp_path, monkeypatch):
    import mjdob.viz.plots_sweep as P
    monkeypatch.setattr(P, "factor_figure", lambda *a: None)
    text = sweep.write_report(_sweep_dir(tmp_path, {}, ROWS), alpha=0.5).read_text()
    lo, hi = sweep.wilson_interval(1, 2)
    assert text.splitlines()[:8] == [
        "# Sweep report: hvac-paper", "",
        "4 runs: 2 design(s) x 2 replicate(s); random factors: none (common random "
        "numbers across designs).", "",
        "| design | runs | failed | P(fail) [95 % Wilson] |", "|---|---|---|---|",
        f"| d = 1 | 2 | 1 | 0.500 [{lo:.3f}, {hi:.3f}] |",
        "| d = 2 | 2 | 0 | 0.000 [0.000, 0.658] |"]
    # the failed run's 9.0 is left out of d = 1's statistics; CVaR at alpha 0.5
    assert "| d = 1 | 1 | 1 | 1 | 1 | 1 |" in text
    assert "| d = 2 | 4 | 3.1 | 4 | 4.9 | 5 |" in text
    assert "| design | mean | 5 % | median | 95 % | CVaR 0.5 |" in text


def test_the_report_names_the_random_factors(tmp_path, monkeypatch):
    import mjdob.viz.plots_sweep as P
    monkeypatch.setattr(P, "factor_figure", lambda *a: None)
    rnd = {"mismatch.C1": {"dist": "normal", "mean": 0.0, "std": 0.1},
           "mismatch.R": {"dist": "normal", "mean": 0.0, "std": 0.1}}
    text = sweep.write_report(_sweep_dir(tmp_path, rnd, ROWS)).read_text()
    assert "random factors: mismatch.C1, mismatch.R (common" in text


def test_a_sweep_without_a_grid_is_one_design_of_all_runs(tmp_path):
    text = sweep.write_report(_sweep_dir(tmp_path, {}, ROWS, grid={})).read_text()
    assert "| (all runs) | 4 | 1 | 0.250 [" in text and "## Figures" not in text


def test_a_round_that_holds_everywhere_moves_the_bracket_to_its_last_point(monkeypatch):
    M, req, asked = _bisect(monkeypatch, (-9.0, 0.95))
    res = M.search("SC", "C1", req, limit=1.0, tol=0.01, probes=3, step=0.5, growth=1)
    assert asked[0][-2:] == [0.5, 1.0]                          # 1 fails: bracket (0.5, 1)
    assert asked[1] == list(np.linspace(0.5, 1.0, 5)[1:-1])     # all hold
    assert asked[2] == list(np.linspace(asked[1][-1], 1.0, 5)[1:-1])
    assert 0.94 <= res.pos.edge < 0.95


# ---- the spec's own refusals word for word ----------------------------------------------
@pytest.mark.parametrize("data, words", [
    ([1], "sweep: expected a table, got list"),
    ({"base": "hvac-paper", "colour": 1, "axes": 2},
     "sweep: unknown field(s) axes, colour; allowed: base, replicates, set, grid, random, "
     "requirement, interval"),
    ({"base": ""}, "sweep.base: expected a scenario name or .toml path, got ''"),
    ({"base": 3}, "sweep.base: expected a scenario name or .toml path, got 3"),
    ({"base": "hvac-paper", "set": [1]}, "sweep.set: expected a table of key = value, got [1]"),
    ({"base": "hvac-paper", "grid": 2}, "sweep.grid: expected a table of key = value, got 2"),
    ({"base": "hvac-paper", "random": "x"},
     "sweep.random: expected a table of key = value, got 'x'"),
    ({"base": "hvac-paper", "set": {"b": 1, "a": 1}, "grid": {"a": [1]},
      "random": {"b": {"dist": "normal", "mean": 0, "std": 1}}},
     "sweep: a, b set in more than one of set, grid and random"),
    ({"base": "hvac-paper", "grid": {"a": [1]},
      "random": {"a": {"dist": "normal", "mean": 0, "std": 1}}},
     "sweep: a set in more than one of set, grid and random"),
])
def test_the_spec_refusals_word_for_word(data, words):
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.spec_from_dict(data)
    assert str(err.value) == words


def test_one_replicate_by_default():
    assert sweep.spec_from_dict({"base": "hvac-paper"}).replicates == 1


# ---- the report's sections, figures and edge cases ---------------------------------------
def test_the_report_metric_section_and_figures_word_for_word(tmp_path, monkeypatch):
    import mjdob.viz.plots_sweep as P
    drawn = []
    monkeypatch.setattr(P, "factor_figure", lambda rows, design, metric, path, *a:
                        drawn.append(("factors", tuple(design), metric, path.name)))
    monkeypatch.setattr(P, "map_figure", lambda rows, a, b, path, *c:
                        drawn.append(("map", a, b, path.name)))
    rows = [dict(r, q=r["d"] * 10) for r in ROWS]
    path = sweep.write_report(_sweep_dir(tmp_path, {}, rows, grid={"d": [1, 2], "q": [10, 20]}),
                              alpha=0.5)
    text = path.read_text()
    assert text.endswith("](map.png)\n") and not text.endswith("\n\n")
    lines = text.splitlines()
    i = lines.index("## e [K]")
    assert lines[i - 1:i + 4] == ["", "## e [K]", "",
                                  "| design | mean | 5 % | median | 95 % | CVaR 0.5 |",
                                  "|---|---|---|---|---|---|"]
    assert lines[i + 4].startswith("| d = 1, q = 10 | 1 |")
    assert lines[-6:] == ["", "## Figures", "", "![P(fail) and e [K] per factor](factors.png)",
                          "", "![failure map over d and q](map.png)"]
    assert drawn == [("factors", ("d", "q"), "e [K]", "factors.png"),
                     ("map", "d", "q", "map.png")]


def test_the_report_of_one_run_and_a_wrong_metric(tmp_path, monkeypatch):
    import mjdob.viz.plots_sweep as P
    monkeypatch.setattr(P, "factor_figure", lambda *a: None)
    d = _sweep_dir(tmp_path, {}, [dict(ROWS[0], **{"f [1]": 2.0})], grid={"d": [1]})
    assert "![P(fail) and e [K] per factor](factors.png)" in sweep.write_report(d).read_text()
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.write_report(d, metric="nope")
    assert str(err.value) == "--metric: unknown column 'nope'; columns: e [K], f [1]"


def test_a_report_without_metric_columns_draws_no_figure(tmp_path):
    rows = [{"run": 0, "d": 1, "status": "ok", "failure": ""}]
    text = sweep.write_report(_sweep_dir(tmp_path, {}, rows, grid={"d": [1]})).read_text()
    assert "## Figures" not in text and "| d = 1 | 1 | 0 | 0.000 [" in text


def test_summaries_of_no_rows_are_empty_and_a_header_only_runs_csv_is_refused(tmp_path):
    assert sweep.summarize([], ["d"]) == []
    (tmp_path / "runs.csv").write_text("run,replicate,seed,d,status,failure\n")
    (tmp_path / "sweep.json").write_text(json.dumps({"spec": {
        "base": "hvac-paper", "grid": {"d": [1]}, "replicates": 1, "random": {}},
        "runs": [{"index": 0, "replicate": 0, "seed": 0, "factors": {"d": 1}}]}))
    # issue 19 A: not "0 runs" with exit 0, but a damaged file named
    with pytest.raises(mjdob.ResultError, match=r"runs.csv: 0 row\(s\), but sweep.json "
                                                r"lists 1 runs"):
        sweep.write_report(tmp_path)


def test_the_default_alpha_is_0_9():
    v = np.arange(1.0, 21.0)
    assert sweep.cvar(v) == 19.5                    # the worst 10 % of 20: two values
    rows = [{"run": i, "status": "ok", "e [K]": x} for i, x in enumerate(v)]
    assert sweep.summarize(rows, [])[0]["e [K]"]["cvar0.9"] == 19.5


def test_the_report_tables_name_multi_factor_designs_and_all_runs(tmp_path, monkeypatch):
    import mjdob.viz.plots_sweep as P
    monkeypatch.setattr(P, "factor_figure", lambda *a: None)
    monkeypatch.setattr(P, "map_figure", lambda *a: None)
    rows = [dict(r, q=r["d"] * 10) for r in ROWS]
    text = sweep.write_report(_sweep_dir(tmp_path, {}, rows,
                                         grid={"d": [1, 2], "q": [10, 20]})).read_text()
    assert "| d = 1, q = 10 | 2 | 1 | 0.500 [" in text and "CVaR 0.9 |" in text
    text = sweep.write_report(_sweep_dir(tmp_path, {}, ROWS, grid={})).read_text()
    assert "| (all runs) | 3 | 1.2 | 3 | 4.8 | 5 |" in text


def test_a_base_scenario_file_with_the_set_overrides(tmp_path):
    from mjdob.scenario import save_toml
    path = tmp_path / "base.toml"
    save_toml(mjdob.get_scenario("hvac-paper"), path)
    spec = sweep.spec_from_dict({"base": str(path), "set": {"horizon": 60.0}})
    sc = sweep.base_scenario(spec)
    assert sc.horizon == 60.0 and sc.plant == "hvac"


def test_a_run_that_does_not_validate_is_named_word_for_word():
    spec = sweep.spec_from_dict({"base": "hvac-paper", "grid": {"mismatch.nope": [0.1]}})
    with pytest.raises(mjdob.ConfigError) as err:
        sweep.scenarios(spec, sweep.expand(spec))
    seed = mjdob.get_scenario("hvac-paper").seed
    assert str(err.value).startswith(f"sweep run 0 (mismatch.nope=0.1, seed={seed}): ")


def test_set_values_go_to_toml_whole():
    assert sweep._toml("a=b=c") == '"a=b=c"'


def test_the_sweep_folder_holds_only_parts_sweep_json_and_runs_csv(tmp_path):
    import os
    sweep.run_sweep(sweep.spec_from_dict({**SPEC, "replicates": 1}), tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["parts", "runs.csv", "sweep.json"]
