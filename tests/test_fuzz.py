"""Property-based fuzzing (hypothesis) of everything a user hands in: scenario tables,
``--set`` strings and result folders, damaged in every way we can think of.

The property, for every input: either a valid scenario / result comes out, or a
ConfigError / ResultError with a one-line message. Never another exception, and never a
silent coercion: a value that is accepted comes back as what was given (a number as
that number, a string as that string; the only conversions are int -> float and one
number -> a one-item list).

The default suite runs a bounded, derandomized number of examples per property (quick,
and the same examples every run); ``MJDOB_FUZZ_EXAMPLES=2000 pytest tests/test_fuzz.py``
explores further with fresh random examples.
"""
from __future__ import annotations

import copy
import json
import math
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import mjdob  # noqa: E402
from mjdob.errors import ConfigError, ResultError  # noqa: E402
from mjdob.results import Result  # noqa: E402
from mjdob.scenario import apply_overrides, from_spec  # noqa: E402
from mjdob.scenarios import names  # noqa: E402

_N = int(os.environ.get("MJDOB_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=_N or 60, deadline=None, derandomize=not _N, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

SPECS = {n: mjdob.get_scenario(n).to_dict() for n in names()}


def one_line(err: Exception) -> bool:
    text = str(err)
    return bool(text) and "\n" not in text and "\r" not in text and "Traceback" not in text


# ---- hostile values ------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
scalars = st.one_of(
    st.booleans(), st.integers(-2**70, 2**70), finite, st.floats(),   # NaN, inf
    st.sampled_from([0, 1, -1, 0.0, 1e-300, 1e300, 2.0, -0.5, 1e9]),
    st.sampled_from(["100", "1.5", "nan", "true", "", "../../x", "/abs/path", "a b",
                     "hvac-paper", "eso", "bdo", "none", "continuous", "w", "force"]),
    st.text(max_size=12), st.none(),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


def paths(spec, prefix=()):
    """Every key path of a nested spec (tables and list items), leaves and tables."""
    out = []
    if isinstance(spec, dict):
        for k, v in spec.items():
            out.append(prefix + (k,))
            out += paths(v, prefix + (k,))
    elif isinstance(spec, list):
        for i, v in enumerate(spec):
            out.append(prefix + (i,))
            out += paths(v, prefix + (i,))
    return out


def get_path(spec, path):
    for p in path:
        spec = spec[p]
    return spec


def set_path(spec, path, value):
    node = get_path(spec, path[:-1])
    node[path[-1]] = value


def accepted_as_given(given, got) -> bool:
    """``got`` (from the validated scenario) is ``given`` without a silent coercion."""
    if isinstance(given, bool) or isinstance(got, bool):
        return type(given) is type(got) and given == got
    if isinstance(given, str) or isinstance(got, str):
        return given == got
    if isinstance(given, (int, float)) and isinstance(got, (int, float)):
        return given == got
    if isinstance(given, (int, float)) and isinstance(got, list) and len(got) == 1:
        return accepted_as_given(given, got[0])           # the documented 1-item broadcast
    if isinstance(given, list) and isinstance(got, list):
        return len(given) == len(got) and all(map(accepted_as_given, given, got))
    if isinstance(given, dict) and isinstance(got, dict):
        return all(k in got and accepted_as_given(v, got[k]) for k, v in given.items()
                   if v is not None)
    return given is None   # None: the field's default (x0 = None, stop = None)


def check_scenario_or_config_error(make):
    """Run ``make()``; return the scenario, or None after a proper ConfigError."""
    try:
        sc = make()
    except ConfigError as err:
        assert one_line(err), repr(str(err))
        return None
    assert isinstance(sc, mjdob.Scenario)
    return sc


# ---- scenario tables -------------------------------------------------------------------------
@FUZZ
@given(name=st.sampled_from(sorted(SPECS)), data=st.data())
def test_scenario_tables(name, data):
    spec = copy.deepcopy(SPECS[name])
    changes = data.draw(st.lists(st.tuples(st.sampled_from(paths(spec)), values),
                                 min_size=1, max_size=3))
    applied = []
    for path, value in changes:
        try:
            set_path(spec, path, value)
        except (KeyError, IndexError, TypeError):
            continue   # an earlier change replaced the table this path went through
        applied.append((path, value))
    sc = check_scenario_or_config_error(lambda: from_spec(spec))
    if sc is None:
        return
    back = sc.to_dict()
    last = dict(applied)   # the last change of a path counts
    for path, value in last.items():
        if any(q != path and (q[:len(path)] == path or path[:len(q)] == q) for q in last):
            continue   # a table and one of its fields both changed
        try:
            got = get_path(back, path)
        except (KeyError, IndexError, TypeError):
            continue   # a table replaced as a whole (its fields' defaults filled in)
        if path[0] in ("controller", "reference") and path[-1] == "type":
            continue
        assert accepted_as_given(value, got), (path, value, got)


@FUZZ
@given(name=st.sampled_from(sorted(SPECS)), data=st.data())
def test_scenario_dataclass_replace_goes_through_the_same_checks(name, data):
    """``dataclasses.replace`` on a scenario or on one of its sections is checked too."""
    import dataclasses
    sc = mjdob.get_scenario(name)
    section = data.draw(st.sampled_from(["top", "params", "observer", "controller"]))
    target = sc if section == "top" else getattr(sc, section)
    fields = [f.name for f in dataclasses.fields(target) if f.init and f.name != "plant"]
    field = data.draw(st.sampled_from(fields))
    value = data.draw(values)

    def make():
        changed = dataclasses.replace(target, **{field: value})
        return changed if section == "top" else dataclasses.replace(sc, **{section: changed})
    try:
        out = check_scenario_or_config_error(make)
    except TypeError:
        return   # dataclasses.replace itself refusing a field type it cannot take
    if out is not None and value is not None:
        got = out.to_dict() if section == "top" else out.to_dict()[section]
        if field in got and field not in ("type", "mismatch", "disturbances"):
            assert accepted_as_given(value, got[field]), (field, value, got[field])


# ---- --set strings --------------------------------------------------------------------------
def _toml_texts():
    literal = st.one_of(
        st.sampled_from(["true", "false", '"100"', "'100'", "nan", "inf", "-inf", "1e999",
                         "0", "-1", "1.5", "[true]", "[]", "[1, 2, 3]", "[[1], [1, 2]]",
                         "{a = 1}", "{}", '"../../x"', '"/abs"', "1\nhorizon = 5",
                         "1 # c", "[-1,", "eso", "bdo", "0x10", "1_000", "2024-01-01",
                         "'''x'''", '"\\u0000"']),
        st.integers(-10**6, 10**6).map(str), finite.map(repr),
        st.text(max_size=16))
    return literal


def _keys():
    known = sorted({".".join(map(str, p)) for spec in SPECS.values() for p in paths(spec)})
    return st.one_of(st.sampled_from(known), st.text(max_size=12),
                     st.sampled_from(["disturbances.9.value", "disturbances.-1", "a..b", "",
                                      "mismatch.C2", "params", "observer.order",
                                      "disturbances.3.kind", "noise.0"]))


@FUZZ
@given(name=st.sampled_from(sorted(SPECS)),
       sets=st.lists(st.tuples(_keys(), _toml_texts()), min_size=1, max_size=3))
def test_set_strings(name, sets):
    sc = mjdob.get_scenario(name)
    items = [f"{k}={v}" for k, v in sets]
    out = check_scenario_or_config_error(lambda: apply_overrides(sc, items))
    if out is None:
        return
    # what was set is what the scenario holds (only the last --set of a key counts)
    from mjdob.scenario import parse_value
    back = out.to_dict()
    last = {}
    for k, v in sets:
        last[k.strip()] = parse_value(v.strip())
    for key, value in last.items():
        path = [int(p) if p.isdigit() else p for p in key.split(".")]
        try:
            got = get_path(back, path)
        except (KeyError, IndexError, TypeError):
            continue
        if any(k2 != key and (k2.startswith(key + ".") or key.startswith(k2 + "."))
               for k2 in last):
            continue   # a table and one of its fields both set
        if path[-1] == "type":
            continue
        assert accepted_as_given(value, got), (key, value, got)


def test_set_strings_that_were_taken_silently_before():
    """The issue's examples, each once: a bool or a numeric string is never a number."""
    sc = mjdob.get_scenario("hvac-paper")
    for item in ["horizon=true", "mismatch.C2=true", 'horizon="100"', "noise=[true]",
                 "seed=1.0", "observer.order=true", "record_period=false",
                 "disturbances.0.value=[true]", 'params.C1="5"']:
        with pytest.raises(ConfigError) as err:
            apply_overrides(sc, [item])
        assert one_line(err.value)


# ---- damaged result folders -------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """One small, real result folder (AMB: extras, aliases none; y is x) to damage."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("amb-paper"), ["horizon=0.002"])
    folder = tmp_path_factory.mktemp("fuzz") / "good"
    mjdob.run(sc).save(folder)
    Result.load(folder)   # the undamaged folder loads
    return folder


def _npz_arrays(folder: Path) -> dict:
    with np.load(folder / "result.npz") as data:
        return {k: data[k] for k in data.files}


def _write_npz(folder: Path, arrays: dict) -> None:
    with open(folder / "result.npz", "wb") as fh:
        np.savez(fh, **arrays)


DAMAGE = ["truncate_npz", "truncate_json", "flip_npz", "flip_json", "drop_array",
          "drop_summary_key", "set_summary_key", "rows", "columns", "dtype", "random_npz",
          "random_json", "remove_npz", "remove_json", "pair", "dir_as_file", "zip_junk",
          "summary_key_value"]
SUMMARY_KEYS = ["status", "failure", "spec", "columns", "metrics", "n_ticks", "aliases",
                "pair", "versions", "name", "engine"]


@FUZZ
@given(kind=st.sampled_from(DAMAGE), data=st.data())
def test_damaged_result_folders(saved, tmp_path, kind, data):
    import tempfile
    folder = Path(tempfile.mkdtemp(dir=tmp_path)) / "r"
    shutil.copytree(saved, folder)
    npz, js = folder / "result.npz", folder / "summary.json"
    if kind in ("truncate_npz", "truncate_json"):
        path = npz if kind == "truncate_npz" else js
        raw = path.read_bytes()
        path.write_bytes(raw[:data.draw(st.integers(0, len(raw) - 1))])
    elif kind in ("flip_npz", "flip_json"):
        path = npz if kind == "flip_npz" else js
        raw = bytearray(path.read_bytes())
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] = data.draw(st.integers(0, 255))
        path.write_bytes(bytes(raw))
    elif kind in ("drop_array", "rows", "columns", "dtype"):
        arrays = _npz_arrays(folder)
        key = data.draw(st.sampled_from(sorted(arrays)))
        a = arrays[key]
        if kind == "drop_array":
            del arrays[key]
        elif kind == "rows" and a.ndim:
            arrays[key] = np.concatenate([a, a[:1]]) if len(a) else np.zeros((1,) + a.shape[1:])
        elif kind == "columns" and a.ndim == 2:
            arrays[key] = np.concatenate([a, a[:, :1]], axis=1) if a.shape[1] else \
                np.zeros((a.shape[0], 1))
        elif kind == "dtype":
            arrays[key] = a.astype(str) if a.size else np.array(["x"])
        _write_npz(folder, arrays)
    elif kind in ("drop_summary_key", "set_summary_key", "summary_key_value"):
        summary = json.loads(js.read_text())
        key = data.draw(st.sampled_from(SUMMARY_KEYS))
        if kind == "drop_summary_key":
            summary.pop(key, None)
        elif kind == "set_summary_key":
            summary[key] = data.draw(values)
        else:   # one entry inside a table of the summary
            inner = summary.get(key)
            if isinstance(inner, dict) and inner:
                sub = data.draw(st.sampled_from(sorted(inner)))
                inner[sub] = data.draw(values)
        js.write_text(json.dumps(summary, allow_nan=True, default=str))
    elif kind == "random_npz":
        npz.write_bytes(data.draw(st.binary(max_size=200)))
    elif kind == "random_json":
        js.write_text(data.draw(st.text(max_size=200)))
    elif kind == "remove_npz":
        npz.unlink()
    elif kind == "remove_json":
        js.unlink()
    elif kind == "pair":
        summary = json.loads(js.read_text())
        summary["pair"] = data.draw(st.text(max_size=32))
        js.write_text(json.dumps(summary))
    elif kind == "dir_as_file":
        shutil.rmtree(folder)
        folder.write_text("not a folder")
    elif kind == "zip_junk":
        import warnings
        with warnings.catch_warnings(), zipfile.ZipFile(npz, "a") as z:
            warnings.simplefilter("ignore")   # a duplicate member name is the point
            z.writestr(data.draw(st.sampled_from(["junk.npy", "t.npy", "x.txt"])),
                       data.draw(st.binary(max_size=64)))
    try:
        res = Result.load(folder)
    except ResultError as err:
        assert one_line(err), repr(str(err))
        return
    # what loads is a consistent result: every array has the recorded rows
    n = len(res.t)
    assert res.status in ("ok", "failed")
    for key, arr in res.arrays.items():
        assert arr.shape[0] == n, key
    for key, sig in res.signals.items():
        if key in res.arrays and res.arrays[key].ndim == 2:
            assert res.arrays[key].shape[1] == len(sig), key
    for v in res.metrics.values():
        if hasattr(v, "by_label"):
            vals = v if isinstance(v, list) else [v]
            assert all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals)


def test_every_damage_kind_of_a_real_folder_is_one_line(saved, tmp_path):
    """Each kind of damage once, deterministically: ResultError, one line (the fuzz above
    also lets some harmless changes through, e.g. a flipped byte in the JSON's text)."""
    cases = {
        "no t": lambda f: _write_npz(f, {k: v for k, v in _npz_arrays(f).items() if k != "t"}),
        "truncated npz": lambda f: (f / "result.npz").write_bytes(
            (f / "result.npz").read_bytes()[:100]),
        "truncated json": lambda f: (f / "summary.json").write_text(
            (f / "summary.json").read_text()[:50]),
        "rows": lambda f: _write_npz(f, {k: (np.concatenate([v, v[:1]]) if v.ndim else v)
                                         for k, v in _npz_arrays(f).items()}),
        "status": lambda f: (f / "summary.json").write_text(
            (f / "summary.json").read_text().replace('"status": "ok"', '"status": "maybe"')),
    }
    for what, damage in cases.items():
        folder = tmp_path / what.replace(" ", "_")
        shutil.copytree(saved, folder)
        damage(folder)
        with pytest.raises(ResultError) as err:
            Result.load(folder)
        assert one_line(err.value), what


def test_nan_metrics_are_strict_json(tmp_path):
    """A run without an observer has NaN estimation errors: null in summary.json."""
    sc = mjdob.apply_overrides(mjdob.get_scenario("hvac-paper-nodob"),
                               ["horizon=10", "controller.use_estimate=none"])
    res = mjdob.run(sc)
    res.metrics["rms_estimation_error"] = type(res.metrics["rms_tracking_error"])(
        [math.nan], ["w"], ["K/s"])
    res.save(tmp_path)

    def refuse(name):
        raise ValueError(f"bare {name} in summary.json")
    json.loads((tmp_path / "summary.json").read_text(), parse_constant=refuse)
    back = Result.load(tmp_path)
    assert math.isnan(back.metrics["rms_estimation_error"][0])


# ---- what passes validation also builds ------------------------------------------------------
def _leaf_keys():
    return sorted({".".join(map(str, p)) for spec in SPECS.values() for p in paths(spec)
                   if not isinstance(get_path(spec, p), (dict, list))
                   or isinstance(get_path(spec, p), list)
                   and all(not isinstance(x, (dict, list)) for x in get_path(spec, p))})


plausible = st.one_of(
    st.floats(-1e3, 1e3, allow_nan=False).map(repr),
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), max_size=8).map(repr),
    st.sampled_from(["0", "1", "2", "3", "4", "-1", "1e-6", "0.5", '"none"', '"eso"',
                     '"bdo"', '"continuous"', '"events"', '"ode"', '"mujoco"']))


@settings(FUZZ, max_examples=_N or 40)
@given(name=st.sampled_from(sorted(SPECS)),
       sets=st.lists(st.tuples(st.sampled_from(_leaf_keys()), plausible), min_size=1,
                     max_size=2))
def test_accepted_scenarios_build_or_refuse_with_one_line(tmp_path, monkeypatch, name, sets):
    """The components of an accepted scenario are built (as 'run' and 'show' do before the
    first tick): that works, or refuses with a ConfigError; nothing else."""
    from mjdob.sim import build
    monkeypatch.chdir(tmp_path)   # MuJoCo logs warnings of odd models to ./MUJOCO_LOG.TXT
    sc = check_scenario_or_config_error(
        lambda: apply_overrides(mjdob.get_scenario(name), [f"{k}={v}" for k, v in sets]))
    if sc is None:
        return
    try:
        parts = build(sc)
    except ConfigError as err:
        assert one_line(err), repr(str(err))
        return
    parts.plant.close()


# ---- the sweep layer: specs, damaged sweep folders, baseline files (issue 19) --------------
from mjdob import sweep  # noqa: E402
from mjdob.baseline_files import read as read_baseline  # noqa: E402

FUZZ_FEW = settings(FUZZ, max_examples=_N or 25,
                    phases=tuple(hypothesis.Phase) if _N else
                    (hypothesis.Phase.explicit, hypothesis.Phase.generate))   # no slow shrink
SWEEP_KEYS = st.one_of(st.sampled_from(["horizon", "mismatch.C2", "seed", "observer.poles",
                                        "noise", "sensor.delay", "actuator.delay",
                                        "dt_control", "record_period", "nope.x"]),
                       st.text(max_size=8))
dists = st.one_of(values, st.fixed_dictionaries(
    {"dist": st.sampled_from(["uniform", "normal", "lognormal", "truncnormal", "beta"])},
    optional={k: st.one_of(finite, values) for k in ("low", "high", "mean", "std", "sigma")}))
sweep_tables = st.fixed_dictionaries({}, optional={
    "base": st.one_of(st.sampled_from(["hvac-paper", "amb-paper", "nope", "x.toml", ""]),
                      values),
    "replicates": st.one_of(st.integers(-2, 6), values),
    "set": st.one_of(st.dictionaries(SWEEP_KEYS, values, max_size=3), values),
    "grid": st.one_of(st.dictionaries(SWEEP_KEYS, st.one_of(
        st.lists(values, max_size=3), values), max_size=2), values),
    "random": st.one_of(st.dictionaries(SWEEP_KEYS, dists, max_size=2), values),
    "extra": values,
})


@FUZZ
@given(table=sweep_tables)
def test_sweep_specs(monkeypatch, table):
    """A sweep table gives a spec whose every run's scenario validates, or one line."""
    monkeypatch.setenv("MJDOB_MAX_RUNS", "12")
    try:
        spec = sweep.spec_from_dict(table)
        plans = sweep.expand(spec)
        scs = sweep.scenarios(spec, plans)
    except ConfigError as err:
        assert one_line(err), repr(str(err))
        return
    assert "seed" not in spec.grid and "seed" not in spec.random
    assert len(scs) == len(plans) == spec.replicates * math.prod(len(v) for v in
                                                                 spec.grid.values())
    for p, sc in zip(plans, scs):
        assert sc.seed == p.seed


SWEEP_TOML = ('base = "hvac-paper"\nreplicates = 2\n[set]\nhorizon = 600.0\ndt_control = 1.0\n'
              'dt_physics = 1.0\n[grid]\n"mismatch.C2" = [0.0, 0.2]\n')


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A finished sweep of 4 runs in 2 parts, and its runs.csv."""
    old = sweep.CHUNK
    sweep.CHUNK = 2
    try:
        out = tmp_path_factory.mktemp("sweep") / "o"
        path = sweep.run_sweep(sweep.spec_from_dict(__import__("tomllib").loads(SWEEP_TOML)),
                               out)
    finally:
        sweep.CHUNK = old
    return out, path.read_text()


SWEEP_FILES = ["sweep.json", "parts/runs_0000000_0000001.json",
               "parts/runs_0000002_0000003.json", "runs.csv"]
SWEEP_DAMAGE = ["truncate", "flip", "random", "remove", "folder", "json_value", "json_drop"]


#: damage to a file's bytes: cut short, up to 6 bytes overwritten, or random bytes
BYTE_DAMAGE = ("truncate", "flip", "random")


def _damaged_bytes(raw: bytes, kind: str, data) -> bytes:
    """``raw`` damaged as BYTE_DAMAGE's ``kind`` says, drawn from ``data``."""
    if kind == "truncate":
        return raw[:data.draw(st.integers(0, len(raw) - 1))]
    if kind == "flip":
        b = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 6))):
            b[data.draw(st.integers(0, len(b) - 1))] = data.draw(st.integers(0, 255))
        return bytes(b)
    return data.draw(st.binary(max_size=120))


def _damaged_json(raw: bytes, paths_of, drop: bool, data) -> str:
    """The JSON ``raw`` with one entry of ``paths_of(obj)`` dropped or given a hostile
    value, as text."""
    obj = json.loads(raw)
    where = data.draw(st.sampled_from(paths_of(obj)))
    parent = get_path(obj, where[:-1])
    if drop:
        del parent[where[-1]]
    else:
        parent[where[-1]] = data.draw(values)
    return json.dumps(obj, allow_nan=True, default=str)


def _json_paths(obj, prefix=()):
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _json_paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:6]):
            out += _json_paths(v, prefix + (i,))
    return out


def _structure(text):
    import csv as _csv
    import io
    keys = ("run", "replicate", "seed", "mismatch.C2", "status")
    return [tuple(r[k] for k in keys) for r in _csv.DictReader(io.StringIO(text))]


@FUZZ_FEW
@given(name=st.sampled_from(SWEEP_FILES), kind=st.sampled_from(SWEEP_DAMAGE), data=st.data())
def test_damaged_sweep_folders(swept, tmp_path, monkeypatch, name, kind, data):
    """A damaged sweep folder: --resume and report either work (the rows are those of the
    sweep) or refuse with one line and leave every file as it was."""
    import tempfile
    import tomllib
    monkeypatch.setattr(sweep, "CHUNK", 2)
    out = Path(tempfile.mkdtemp(dir=tmp_path)) / "o"
    shutil.copytree(swept[0], out)
    path = out / name
    raw = path.read_bytes()
    if kind in BYTE_DAMAGE:
        path.write_bytes(_damaged_bytes(raw, kind, data))
    elif kind == "remove":
        path.unlink()
    elif kind == "folder":
        path.unlink()
        path.mkdir()
    elif name.endswith(".json"):
        path.write_text(_damaged_json(raw, _json_paths, kind == "json_drop", data))
    else:
        return
    import mjdob.viz.plots_sweep as P
    monkeypatch.setattr(P, "factor_figure", lambda *a: None)
    monkeypatch.setattr(P, "map_figure", lambda *a: None)
    spec = sweep.spec_from_dict(tomllib.loads(SWEEP_TOML))
    try:
        sweep.write_report(out)
    except (ConfigError, ResultError) as err:
        assert one_line(err), repr(str(err))
    before = {p: (p.read_bytes() if p.is_file() else None) for p in out.rglob("*")}
    try:
        result = sweep.run_sweep(spec, out, resume=True)
    except (ConfigError, ResultError) as err:
        assert one_line(err), repr(str(err))
        after = {p: (p.read_bytes() if p.is_file() else None) for p in out.rglob("*")}
        assert after == before
        return
    assert _structure(result.read_text()) == _structure(swept[1])


@pytest.fixture(scope="module")
def baseline_text():
    from mjdob.baselines import DIR
    return (Path(DIR) / "paper.json").read_text()


@FUZZ
@given(kind=st.sampled_from(["truncate", "flip", "random", "value", "drop"]), data=st.data())
def test_baseline_files(baseline_text, tmp_path, kind, data):
    """A damaged baseline file is refused on load in one line, or it satisfies the schema
    (every tolerance a number >= 0, every value a number)."""
    import tempfile
    path = Path(tempfile.mkdtemp(dir=tmp_path)) / "paper.json"
    raw = baseline_text.encode()
    if kind in BYTE_DAMAGE:
        path.write_bytes(_damaged_bytes(raw, kind, data))
    else:
        def paths_(obj):
            return [p for p in _json_paths(obj)
                    if p[0] in ("name", "kind", "entries") and len(p) <= 5]
        path.write_text(_damaged_json(raw, paths_, kind == "drop", data))
    try:
        got = read_baseline(path, "paper")
    except ResultError as err:
        assert one_line(err), repr(str(err))
        return
    for e in got["entries"].values():
        for kt in e["kpis"].values():
            tol = float(kt["tol"]) if isinstance(kt["tol"], str) else kt["tol"]
            assert isinstance(tol, (int, float)) and not isinstance(tol, bool) and tol >= 0
            v = kt["value"]
            assert (isinstance(v, (int, float)) and not isinstance(v, bool)) or \
                v in ("nan", "inf", "-inf")
