"""The sweep's run path on short runs (fast enough for the mutation selection of
scripts/mutation.sh): resume runs only the missing chunks and gives the same file, a used
folder and a changed spec are refused word for word, a diverging run is a failed row with
its failure text, and runs.csv holds the rows in run order with exact floats."""
import json
import math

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
