"""Checks of a sweep before any work: its arguments, its folder, its size, and every file of
it that is read back (``sweep.json``, ``parts/*.json``, ``runs.csv``).

A file that is damaged (not JSON, truncated, of the wrong shape, describing other runs) is
a :class:`ResultError` naming the file and what is wrong (exit 2 from the command line), as
:meth:`mjdob.results.Result.load` does for a result folder; nothing is overwritten. A bad
argument or folder is a :class:`ConfigError` naming the option.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Mapping

from .errors import ConfigError, ResultError
from .jsonfile import read_json
from .validation import env_whole_number, show

#: refuse sweeps of more runs than this (``MJDOB_MAX_RUNS`` raises it)
MAX_RUNS = 1_000_000
RUNS_ENV = "MJDOB_MAX_RUNS"
#: the columns every row of runs.csv has, before the factors
ROW_KEYS = ("run", "replicate", "seed")
STATUSES = ("ok", "failed")
#: memory a sweep holds per run while it runs: its plan, its validated scenario (about
#: 3.5 KiB measured for ucat-paper) and its row, generously
RUN_BYTES = 8 * 2**10


# ---- arguments ---------------------------------------------------------------------------
def check_arguments(jobs: Any, resume: Any, progress: Any, keep_results: Any,
                    log: Any) -> int:
    """``run_sweep``'s options, as the command line checks them; returns ``jobs`` (None:
    chosen for the runs)."""
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"jobs: expected a whole number >= 1 (or None), got {show(jobs)}")
    for name, value in (("resume", resume), ("keep_results", keep_results)):
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected True or False, got {show(value)}")
    for name, value in (("progress", progress), ("log", log)):
        if value is not None and not callable(value):
            raise ConfigError(f"{name}: expected a function or None, got {show(value)}")
    return jobs


def max_runs() -> int:
    n = env_whole_number(RUNS_ENV)
    return MAX_RUNS if n is None else n


def check_size(spec) -> int:
    """The number of runs of ``spec`` (grid points x replicates), refused above the limit
    before any run is planned."""
    n = spec.replicates
    for values in spec.grid.values():
        n *= len(values)
    limit = max_runs()
    if n > limit:
        grid = " x ".join(str(len(v)) for v in spec.grid.values()) or "1"
        raise ConfigError(f"sweep.replicates: the sweep has {n:,} runs ({grid} grid point(s) "
                          f"x {spec.replicates:,} replicates), more than the limit of "
                          f"{limit:,}; lower replicates or the grid, split the sweep, or "
                          f"raise the limit ({RUNS_ENV}={n})")
    from .preflight import ENV, human, memory_limit
    need, mem = n * RUN_BYTES, memory_limit()
    if need > mem:
        raise ConfigError(f"sweep.replicates: the plan of the sweep's {n:,} runs (their "
                          f"scenarios and rows, kept while it runs) would need about "
                          f"{human(need)} of memory, above the limit of {human(mem)}; split "
                          f"the sweep, or raise the limit ({ENV}=16G)")
    return n


# ---- the folder --------------------------------------------------------------------------
def check_out_dir(out: Any, resume: bool) -> Path:
    """``--out``: a folder that is, or can become, a sweep folder, and can be written; a
    result folder of ``mjdob run`` (or any folder holding one's files) is refused. Nothing
    is created."""
    from .preflight import check_output_dir
    if not isinstance(out, (str, os.PathLike)):
        raise ConfigError(f"--out: expected a folder name, got {show(out)}")
    if not str(out).strip():
        raise ConfigError(f"--out: expected a folder name, got {show(str(out))}")
    path = Path(out)
    check_output_dir("--out", path)
    if path.is_dir():
        found = [n for n in ("summary.json", "result.npz") if (path / n).exists()]
        if found:
            raise ConfigError(f"--out: {path} is the result folder of a run ({found[0]}), "
                              "not a sweep folder; choose another folder")
        for name in ("sweep.json", "runs.csv"):   # files a sweep writes: not folders
            if (path / name).is_dir():
                raise ResultError(f"{path / name}: expected a file of the sweep, found a "
                                  "folder; remove it or choose another --out")
        parts = path / "parts"
        if parts.exists() and not parts.is_dir():
            raise ResultError(f"{parts}: expected the folder of a sweep's finished runs, "
                              "found a file")
        if not resume and parts.is_dir() and any(parts.iterdir()):
            raise ConfigError(f"--out: {path} holds runs of a sweep; pass --resume to "
                              "continue it, or choose an empty folder")
    return path


def check_keep_results(out: Path, done: list[list[int]]) -> None:
    """``--keep-results``: ``out/results`` is a folder (or absent), and on ``--resume``
    every finished run has its result folder."""
    if (out / "results").exists() and not (out / "results").is_dir():
        raise ConfigError(f"--keep-results: {out / 'results'} is a file, not the folder of "
                          "the runs' results")
    lost = [i for c in done for i in c
            if not (out / "results" / f"run_{i:07d}" / "summary.json").is_file()]
    if lost:
        raise ConfigError(f"--keep-results: {len(lost)} finished run(s) in {out} have no "
                          f"result folder in {out / 'results'} (first: run {lost[0]}; they "
                          "were run without --keep-results), and --resume does not run "
                          "them again; use a new --out folder for a sweep with every "
                          "result")


def check_disk(out: Path, scenarios: list, todo: int) -> None:
    """``--keep-results``: the result folders must fit on the disk of ``out``."""
    from .preflight import _existing_ancestor, human
    if not scenarios or not todo:
        return
    sc = max(scenarios, key=lambda s: math.ceil((s.n_ticks + 1) / s.record_every))
    rows = math.ceil((sc.n_ticks + 1) / sc.record_every) + 1
    per_run = rows * 8 * 64 + 64 * 2**10   # generous columns, and summary.json
    need = per_run * todo
    try:
        free = shutil.disk_usage(_existing_ancestor(out)).free
    except OSError:
        return
    if need > free:
        raise ConfigError(f"--keep-results: {todo:,} result folders would need about "
                          f"{human(need)} of disk in {out}, more than the {human(free)} "
                          "free; drop --keep-results, lower record_period's resolution "
                          "(raise it) or choose another --out")


# ---- sweep.json ----------------------------------------------------------------------------
def _json_file(path: Path) -> Any:
    return read_json(path)


def read_meta(path: str | Path) -> dict:
    """``sweep.json`` checked: a table with the spec (base, replicates, grid, random) and the
    run list (index, replicate, seed, factors), runs numbered 0, 1, ... in order."""
    path = Path(path)
    if not path.exists():
        raise ResultError(f"{path}: missing; the folder is not a sweep folder (written by "
                          "'mjdob sweep')")
    data = _json_file(path)

    def bad(msg: str) -> ResultError:
        return ResultError(f"{path}: {msg}; the file is damaged (or not a sweep's)")
    if not isinstance(data, dict):
        raise bad(f"expected a table, found {type(data).__name__}")
    spec, runs = data.get("spec"), data.get("runs")
    if not isinstance(spec, dict):
        raise bad("'spec' must be a table")
    if not isinstance(spec.get("base"), str):
        raise bad("spec.base must be a scenario name")
    reps = spec.get("replicates")
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        raise bad("spec.replicates must be a whole number >= 1")
    for key in ("set", "grid", "random"):   # the grid and random factors name columns
        if not isinstance(spec.get(key, {} if key == "set" else None), dict):
            raise bad(f"spec.{key} must be a table")
    if not isinstance(runs, list) or not runs:
        raise bad("'runs' must be a non-empty list of runs")
    factors = set(spec["grid"]) | set(spec["random"])
    for i, r in enumerate(runs):
        if not isinstance(r, dict) or r.get("index") != i or type(r.get("index")) is not int:
            raise bad(f"runs[{i}] must be a table with index {i}")
        for key in ("replicate", "seed"):
            if isinstance(r.get(key), bool) or not isinstance(r.get(key), int):
                raise bad(f"runs[{i}].{key} must be a whole number")
        if not isinstance(r.get("factors"), dict) or set(r["factors"]) != factors:
            raise bad(f"runs[{i}].factors must name the factors "
                      f"{', '.join(sorted(factors)) or '(none)'}")
    return data


# ---- parts -------------------------------------------------------------------------------
def read_part(path: str | Path, runs: list[dict]) -> list[dict]:
    """A part file checked against the runs it holds (``runs``: sweep.json's entries of
    them, in order): one row per run, with that run's index, replicate, seed and factor
    values, a status and a failure text."""
    path = Path(path)
    rows = _json_file(path)

    def bad(msg: str) -> ResultError:
        return ResultError(f"{path}: {msg}; the file is damaged: delete it and run the "
                           "same command with --resume to run its runs again")
    if not isinstance(rows, list):
        raise bad(f"expected a list of {len(runs)} rows, found {type(rows).__name__}")
    if len(rows) != len(runs):
        raise bad(f"expected {len(runs)} rows (runs {runs[0]['index']}-{runs[-1]['index']}), "
                  f"found {len(rows)}")
    for row, plan in zip(rows, runs):
        i = plan["index"]
        if not isinstance(row, dict):
            raise bad(f"the row of run {i} is not a table")
        for key, want in (("run", i), ("replicate", plan["replicate"]),
                          ("seed", plan["seed"])):
            if type(row.get(key)) is not int or row.get(key) != want:
                raise bad(f"the row of run {i}: {key} is {show(row.get(key))}, "
                          f"expected {want}")
        for k, v in plan["factors"].items():
            if k not in row or json.dumps(row[k]) != json.dumps(v):
                raise bad(f"the row of run {i}: factor {k} is {show(row.get(k))}, "
                          f"expected {show(v)}")
        if row.get("status") not in STATUSES:
            raise bad(f"the row of run {i}: status is {show(row.get('status'))}, expected "
                      f"one of {', '.join(STATUSES)}")
        if not isinstance(row.get("failure"), str):
            raise bad(f"the row of run {i}: failure must be a text")
        for k, v in row.items():
            if "[" in k and not (v is None or (isinstance(v, (int, float))
                                               and not isinstance(v, bool))):
                raise bad(f"the row of run {i}: metric {k} is {show(v)}, not a number")
    return rows


# ---- runs.csv ------------------------------------------------------------------------------
def read_sweep(folder: str | Path) -> tuple[dict, list[dict]]:
    """(sweep.json, the rows of runs.csv) of a finished sweep folder, both checked: one row
    per run of sweep.json, in order, with its replicate and seed, every factor's column,
    a status, and numbers in the metric columns."""
    from .sweep_rows import cell_value as _number
    folder = Path(folder)
    meta = read_meta(folder / "sweep.json")
    path = folder / "runs.csv"
    if path.is_dir() or not path.exists():
        raise ResultError(f"{path}: missing (or a folder); the sweep did not finish: run "
                          "'mjdob sweep' on it with --resume")
    runs = meta["runs"]

    def bad(msg: str) -> ResultError:
        return ResultError(f"{path}: {msg}; the file is damaged or from another sweep "
                           "(rerun 'mjdob sweep' with --resume to write it again from "
                           "parts/)")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            raw = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise bad(f"cannot be read as CSV ({err})") from None
    need = [*ROW_KEYS, *meta["spec"].get("grid", {}), *meta["spec"].get("random", {}),
            "status", "failure"]
    lost = [k for k in need if k not in header]
    if lost:
        raise bad(f"no column {', '.join(lost)}")
    if len(set(header)) != len(header):
        raise bad("a column name appears twice")
    if len(raw) != len(runs):
        raise bad(f"{len(raw)} row(s), but sweep.json lists {len(runs)} runs")
    rows = []
    for line, (r, plan) in enumerate(zip(raw, runs), start=2):
        if None in r or any(v is None for v in r.values()):
            raise bad(f"line {line}: {'too many' if None in r else 'too few'} cells")
        row = {k: _number(v) for k, v in r.items()}
        for key, want in (("run", plan["index"]), ("replicate", plan["replicate"]),
                          ("seed", plan["seed"])):
            if row[key] != want:
                raise bad(f"line {line}: {key} is {show(r[key])}, expected {want} (rows "
                          "missing, reordered or edited)")
        if row["status"] not in STATUSES:
            raise bad(f"line {line}: status is {show(r['status'])}, expected one of "
                      f"{', '.join(STATUSES)}")
        for k in header:
            if "[" in k and r[k] != "" and not isinstance(row[k], (int, float)):
                raise bad(f"line {line}: {k} is {show(r[k])}, not a number")
        rows.append(row)
    return meta, rows


def metric_columns(rows: list[dict]) -> list[str]:
    """The metric columns of runs.csv rows (their names carry a unit in brackets)."""
    return [k for k in (rows[0] if rows else {}) if "[" in k]


def check_metric(metric: Any, rows: list[dict]) -> None:
    """``--metric``: one of the metric columns (not a factor, the status or the run id)."""
    cols = metric_columns(rows)
    if metric is None or metric in cols:
        return
    if rows and metric in rows[0]:
        raise ConfigError(f"--metric: {metric!r} is a column of runs.csv but not a metric "
                          f"(a metric's name ends in its unit in brackets); columns: "
                          f"{', '.join(cols) or '(none)'}")
    raise ConfigError(f"--metric: unknown column {metric!r}; columns: "
                      f"{', '.join(cols) or '(none)'}")


def note_every(log: Callable[[str], None] | None, seconds: float = 5.0):
    """A function ``(done, total, what)`` that logs ``what: done / total`` once a second
    has passed, then at most every ``seconds``: progress of a long check (a short one
    says nothing)."""
    import time
    last = [time.perf_counter() - seconds + 1.0]

    def note(done: int, total: int, what: str) -> None:
        now = time.perf_counter()
        if log is not None and now - last[0] >= seconds and total:
            last[0] = now
            log(f"{what}: {done:,} / {total:,}")
    return note


def same(meta: Mapping, old: Mapping) -> bool:
    """Whether two sweep.json tables describe the same sweep (spec and runs)."""
    return {k: old.get(k) for k in meta} == json.loads(json.dumps(meta))
