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
