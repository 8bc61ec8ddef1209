"""Sweeps: many runs of one base scenario over factors, through the batch engine.

A sweep spec (TOML, or the same table from Python)::

    base = "ucat-paper"                  # a registered scenario or a scenario TOML file
    replicates = 4                       # seeds: base seed + 0 .. replicates - 1
    [set]                                # fixed overrides for every run, as --set
    horizon = 20.0
    [grid]                               # full factorial over any --set path
    "mismatch.a22" = [-0.2, 0.0, 0.2]
    "controller.use_estimate" = ["none", "continuous"]
    [random]                             # Monte Carlo factors, drawn per replicate
    "mismatch.Yvv" = { dist = "uniform", low = -0.3, high = 0.3 }

Runs are the grid points times the replicates. The random factors and the seed of a run
depend on its replicate only, so the runs of one replicate share their draws and their
disturbance and noise streams whatever the grid factors are (common random numbers):
designs are compared on the same plants and the same disturbances.

:func:`run_sweep` writes ``DIR/sweep.json`` (the spec, the expanded run list, versions)
and ``DIR/runs.csv``: one row per run, in run order, with the factor values, replicate,
seed, status, failure text and every metric, its unit in the column name. Finished runs
are kept in ``DIR/parts/`` as they complete: a sweep stopped by Ctrl-C or a crash keeps
them, and ``resume=True`` runs only what is missing. The rows are the same bits whatever
the number of processes. ``cluster=`` runs the chunks on Dask distributed instead
(:mod:`mjdob.cluster`, ``docs/CLUSTER.md``); ``keep_results=True`` also saves every run's
result folder in ``DIR/results/``.
"""
from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import logging
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .errors import ConfigError
from .statistics import cvar, wilson_interval  # noqa: F401  (the report's; mjdob.sweep.cvar kept)
from .sweep_rows import cell_value as _number
from .sweep_rows import metric_columns, row  # noqa: F401  (runs.csv rows; mjdob.sweep.row kept)
from .validation import check_known

_log = logging.getLogger(__name__)

SPEC_FIELDS = ("base", "replicates", "set", "grid", "random", "requirement", "interval")
#: distributions of random factors and their parameters
DISTS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
         "lognormal": ("mean", "sigma"), "truncnormal": ("mean", "std", "low", "high")}
#: runs per task: one run_batch call (one lockstep group when the runs agree in structure)
CHUNK = 64
#: the random factors' stream is spawned from the base seed with this key (not the seed a
#: run's disturbances use), so adding a random factor does not change the disturbances
_DRAW_KEY = 0x5EE9


@dataclass(frozen=True)
class SweepSpec:
    base: str
    replicates: int = 1
    set: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, tuple] = field(default_factory=dict)
    random: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    #: what a run must meet (:mod:`mjdob.requirements`) and the interval of P(fail); they
    #: judge the runs, they do not change them (not part of the resume check)
    requirements: tuple = ()
    interval: str = "wilson"

    def to_dict(self) -> dict:
        return {"base": self.base, "replicates": self.replicates, "set": dict(self.set),
                "grid": {k: list(v) for k, v in self.grid.items()},
                "random": {k: dict(v) for k, v in self.random.items()}}


@dataclass(frozen=True)
class RunPlan:
    """One run of a sweep: its place, its factor values and the overrides that make it."""

    index: int
    replicate: int
    seed: int
    factors: Mapping[str, Any]
    overrides: tuple[str, ...]


# ---- the spec ----------------------------------------------------------------------------
def read_toml(path: str | Path, what: str = "sweep spec") -> dict:
    """A spec file's TOML table; one-line ConfigErrors naming ``what`` and the file."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except OSError as err:
        raise ConfigError(f"{what} {path}: cannot read ({err.strerror})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{what} {path}: malformed TOML: {err}") from None


def load_spec(path: str | Path) -> SweepSpec:
    return spec_from_dict(read_toml(path))


def spec_from_dict(data: Mapping[str, Any]) -> SweepSpec:
    """Validate a sweep table; every problem is a ConfigError naming the field."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"sweep: expected a table, got {type(data).__name__}")
    check_known("sweep", data, SPEC_FIELDS)
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"sweep.base: expected a scenario name or .toml path, got {base!r}")
    reps = data.get("replicates", 1)
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        raise ConfigError(f"sweep.replicates: expected a whole number >= 1, got {reps!r}")
    fixed = _table("sweep.set", data.get("set", {}))
    for where in ("grid", "random"):
        table = data.get(where, {})
        if isinstance(table, Mapping) and "seed" in table:
            raise ConfigError(f"sweep.{where}.seed: the seed is not a factor; use "
                              "replicates = N (runs with seeds base seed + 0 .. N - 1), and "
                              "set the base seed in [set] or the base scenario")
    grid = {}
    for key, values in _table("sweep.grid", data.get("grid", {})).items():
        if not isinstance(values, (list, tuple)) or not values:
            raise ConfigError(f"sweep.grid.{key}: expected a non-empty list of values, "
                              f"got {values!r}")
        grid[key] = tuple(values)
    rand = {k: _dist(f"sweep.random.{k}", v)
            for k, v in _table("sweep.random", data.get("random", {})).items()}
    both = (set(grid) & set(rand)) | (set(fixed) & (set(grid) | set(rand)))
    if both:
        raise ConfigError(f"sweep: {', '.join(sorted(both))} set in more than one of "
                          "set, grid and random")
    from .requirements import check_interval, parse
    reqs = parse(data.get("requirement"), "sweep.requirement")
    method = check_interval(data.get("interval", "wilson"), "sweep.interval")
    return SweepSpec(base, reps, fixed, grid, rand, reqs, method)


def _table(where: str, value: Any) -> dict:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a table of key = value, got {value!r}")
    return dict(value)


def _dist(where: str, value: Any) -> dict:
    if not isinstance(value, Mapping) or "dist" not in value:
        raise ConfigError(f"{where}: expected {{ dist = ..., ... }} with dist one of "
                          f"{', '.join(DISTS)}, got {value!r}")
    name = value["dist"]
    if name not in DISTS:
        raise ConfigError(f"{where}.dist: unknown value {name!r}; allowed: {', '.join(DISTS)}")
    want = set(DISTS[name])
    if set(value) - {"dist"} != want:
        raise ConfigError(f"{where}: a {name} distribution takes {', '.join(DISTS[name])}; "
                          f"got {', '.join(sorted(set(value) - {'dist'})) or 'none'}")
    out = {"dist": name}
    for k in DISTS[name]:
        v = value[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}.{k}: expected a finite number, got {v!r}")
        out[k] = float(v)
    for lo, hi in (("low", "high"),):
        if lo in out and not out[lo] < out[hi]:
            raise ConfigError(f"{where}: low must be < high, got {out[lo]} and {out[hi]}")
    for k in ("std", "sigma"):
        if k in out and not out[k] > 0:
            raise ConfigError(f"{where}.{k}: must be > 0, got {out[k]}")
    return out


# ---- expansion ---------------------------------------------------------------------------
def draw(dist: Mapping[str, Any], rng: np.random.Generator, where: str = "truncnormal") -> float:
    """One value of a random factor."""
    kind = dist["dist"]
    if kind == "uniform":
        return float(rng.uniform(dist["low"], dist["high"]))
    if kind == "normal":
        return float(rng.normal(dist["mean"], dist["std"]))
    if kind == "lognormal":
        return float(rng.lognormal(dist["mean"], dist["sigma"]))
    for _ in range(10000):  # truncnormal by rejection: exact, and the bounds hold
        v = float(rng.normal(dist["mean"], dist["std"]))
        if dist["low"] <= v <= dist["high"]:
            return v
    raise ConfigError(f"{where}: [{dist['low']}, {dist['high']}] holds almost none of "
                      f"normal({dist['mean']}, {dist['std']})")


def base_scenario(spec: SweepSpec):
    """The base scenario (a registered name or a .toml path) with the ``set`` overrides."""
    from .scenario import load_toml, with_values
    from .scenarios import get
    sc = load_toml(spec.base) if spec.base.endswith(".toml") else get(spec.base)
    return with_values(sc, spec.set)


def expand(spec: SweepSpec) -> list[RunPlan]:
    """Grid points (in the spec's order, the last key fastest) times replicates."""
    from .sweep_files import check_size
    check_size(spec)
    base = base_scenario(spec)
    keys = list(spec.grid)
    draws = []
    for r in range(spec.replicates):
        rng = np.random.default_rng([base.seed, r, _DRAW_KEY])
        draws.append({k: draw(spec.random[k], rng, f"sweep.random.{k}") for k in spec.random})
    plans = []
    for point in itertools.product(*(spec.grid[k] for k in keys)):
        for r in range(spec.replicates):
            factors = {**dict(zip(keys, point)), **draws[r]}
            seed = base.seed + r
            over = tuple(f"{k}={_toml(v)}" for k, v in factors.items()) + (f"seed={seed}",)
            plans.append(RunPlan(len(plans), r, seed, factors, over))
    return plans


def scenarios(spec: SweepSpec, plans: list[RunPlan], note=None) -> list:
    """Every run's scenario, validated before anything runs (the error names the run);
    ``note(done, total, what)`` is told the progress of a long check."""
    from .scenario import apply_overrides
    base = base_scenario(spec)
    out = []
    for p in plans:
        if note is not None and p.index % 256 == 0:
            note(p.index, len(plans), "sweep: checking every run's scenario")
        try:
            out.append(apply_overrides(base, list(p.overrides)))
        except ConfigError as err:
            raise ConfigError(f"sweep run {p.index} ({', '.join(p.overrides)}): {err}") from None
    return out


def _toml(value: Any) -> str:
    """A value as --set takes it (TOML)."""
    import tomli_w
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


# ---- running -----------------------------------------------------------------------------
def run_sweep(spec: SweepSpec, out: str | Path, jobs: int | None = 1, resume: bool = False,
              progress: Callable[[int, int], None] | None = None, *,
              cluster: str | None = None, keep_results: bool = False,
              log: Callable[[str], None] | None = None) -> Path:
    """Run every run of ``spec`` not yet in ``out``; write ``runs.csv``. See the module.

    ``cluster``: a Dask scheduler address or ``local:N`` instead of ``jobs`` processes
    (:mod:`mjdob.cluster`, which reports through ``log``); ``keep_results``: also write
    every run's result folder to ``out/results/run_NNNNNNN`` (on a cluster, written by
    the workers: ``out`` must be shared storage). ``jobs=None``: the faster choice for
    these runs (:func:`mjdob.procpool.auto_jobs`)."""
    from . import sweep_files as sf
    jobs = sf.check_arguments(jobs, resume, progress, keep_results, log)
    log = log if log is not None else _log.info     # the mjdob.sweep logger (mjdob.log)
    if not isinstance(spec, SweepSpec):
        spec = spec_from_dict(spec)
    if cluster is not None:
        from .cluster import check
        cluster = check(cluster)  # a bad --cluster or no Dask: one line, before any work
    # every check before anything is written: the folder, the size, every run's scenario,
    # the files of a sweep to resume, memory and disk (a refused sweep leaves no file)
    out = sf.check_out_dir(out, resume)
    n = sf.check_size(spec)   # refused above the size limit before any run is planned
    if log is not None and n >= 1000:   # ~1 ms a run: say what takes the time, at once
        log(f"sweep: {n:,} runs; planning them and checking each run's scenario")
    plans = expand(spec)
    scs = scenarios(spec, plans, sf.note_every(log))
    if jobs is None:
        from .procpool import auto_jobs
        jobs = 1 if cluster is not None else auto_jobs(scs)
    meta = _meta(spec, plans)
    chunks = [list(range(i, min(i + CHUNK, len(plans)))) for i in range(0, len(plans), CHUNK)]
    kept = _finished(out, meta, chunks) if resume else {}
    todo = [c for c in chunks if c[0] not in kept]
    if keep_results:
        sf.check_keep_results(out, [c for c in chunks if c[0] in kept])
        sf.check_disk(out, scs, sum(len(c) for c in todo))
    _check_memory([scs[c[0]] for c in todo])
    parts = out / "parts"
    keep = str((out / "results").resolve()) if keep_results else None
    done = len(plans) - sum(len(c) for c in todo)
    if progress is not None:
        progress(done, len(plans))
    started = False
    with contextlib.closing(_run_chunks(todo, scs, plans, jobs, keep, cluster, log)) as runs:
        for chunk, rows in runs:
            if not started:   # sweep.json once the first runs are in
                started = _prepare(out, meta, _judge(spec))
            _write_part(parts / _part_name(chunk), rows)
            kept[chunk[0]] = rows
            done += len(chunk)
            if progress is not None:
                progress(done, len(plans))
    if not started:
        _prepare(out, meta, _judge(spec))
    return _assemble(out, [kept[c[0]] for c in chunks])


def _meta(spec: SweepSpec, plans: list[RunPlan]) -> dict:
    return json.loads(json.dumps(
        {"spec": spec.to_dict(), "runs": [{"index": p.index, "replicate": p.replicate,
                                           "seed": p.seed, "factors": dict(p.factors)}
                                          for p in plans]}))


def _finished(out: Path, meta: dict, chunks: list[list[int]]) -> dict[int, list[dict]]:
    """--resume: the rows of every finished chunk in ``out`` (first run -> rows), each part
    checked; sweep.json must describe this sweep."""
    from . import sweep_files as sf
    path = out / "sweep.json"
    if not path.exists():
        return {}
    if not sf.same(meta, sf.read_meta(path)):
        raise ConfigError(f"--resume: {path} describes another sweep (spec or runs "
                          "differ); use a new --out folder")
    found = {}
    for c in chunks:
        part = out / "parts" / _part_name(c)
        if part.exists():
            found[c[0]] = sf.read_part(part, meta["runs"][c[0]:c[-1] + 1])
    return found


def _check_memory(scs: list) -> None:
    """The memory pre-flight of a run, once per lockstep group (the runs of a group share
    the horizon, periods and recording), before anything is written."""
    from .batch import group_key
    from .sim import build
    seen = set()
    for sc in scs:
        key = group_key(sc)
        if key not in seen:
            seen.add(key)
            build(sc).plant.close()


def _judge(spec: SweepSpec) -> dict:
    """The requirements and interval of ``spec`` for sweep.json: they judge the runs, they
    do not change them (not part of the resume check)."""
    from .requirements import to_dicts
    return {"requirement": to_dicts(spec.requirements), "interval": spec.interval}


def _prepare(out: Path, meta: dict, judge: dict | None = None) -> bool:
    from .results import atomic_write_bytes, versions
    (out / "parts").mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "sweep.json",
                       json.dumps({**meta, **(judge or {}), "versions": versions()},
                                  indent=1).encode())
    return True


def _part_name(chunk: list[int]) -> str:
    return f"runs_{chunk[0]:07d}_{chunk[-1]:07d}.json"


def _run_chunks(todo, scs, plans, jobs: int, keep: str | None = None, cluster=None,
                log=None):
    """(chunk, rows) as chunks finish: in chunk order serially or over processes, as they
    come on a cluster."""
    # scenarios travel as their spec tables (frozen Scenarios hold mapping proxies, which
    # do not pickle); every task rebuilds them the same way, serial or not
    tasks = [([scs[i].to_dict() for i in c], [plans[i] for i in c], keep) for c in todo]
    if cluster is not None and tasks:
        from .cluster import run_chunks
        yield from run_chunks(cluster, todo, tasks, _rows, log)
        return
    if jobs <= 1 or len(tasks) <= 1:
        for chunk, task in zip(todo, tasks):
            yield chunk, _rows(*task)
        return
    from .procpool import spawn_map, spawn_pool
    with spawn_pool(jobs) as pool:
        for chunk, rows in zip(todo, spawn_map(pool, _rows, *zip(*tasks))):
            yield chunk, rows


def _rows(specs: list[dict], plans: list[RunPlan], keep: str | None = None) -> list[dict]:
    """One task: the runs of a chunk through run_batch, as rows; with ``keep`` (a folder)
    each run's result is also saved there as ``run_NNNNNNN``."""
    from .batch import run_batch
    from .scenario import from_spec
    results = run_batch([from_spec(s) for s in specs], metrics_only=keep is None)
    if keep is not None:
        for p, r in zip(plans, results):
            r.save(Path(keep) / f"run_{p.index:07d}")
    return [row(p, r) for p, r in zip(plans, results)]


def _write_part(path: Path, rows: list[dict]) -> None:
    from .results import atomic_write_bytes
    atomic_write_bytes(path, json.dumps(rows, default=_plain).encode())


def _plain(v):
    return v.item() if isinstance(v, np.generic) else str(v)


def _assemble(out: Path, parts: list[list[dict]]) -> Path:
    """runs.csv from every chunk's rows, in run order (floats written exactly)."""
    from .results import atomic_write_bytes
    rows = [r for rs in parts for r in rs]
    rows.sort(key=lambda r: r["run"])
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _cell(r.get(k, "")) for k in keys})
    path = out / "runs.csv"
    atomic_write_bytes(path, buf.getvalue().encode())
    return path


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)  # shortest exact form: the csv round-trips to the same bits
    return str(v)


def read_runs(path: str | Path) -> list[dict]:
    """runs.csv rows with numbers as numbers."""
    with open(path, newline="") as fh:
        return [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(fh)]


# ---- statistics over a sweep -----------------------------------------------------------
def summarize(rows: list[dict], design: list[str], alpha: float = 0.9) -> list[dict]:
    """Per design (the values of the ``design`` factors): runs, failures with the Wilson
    interval, and mean / 5-50-95 % quantiles / CVaR of every metric over the ok runs."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in design), []).append(r)
    metrics = [k for k in (rows[0] if rows else {}) if "[" in k]
    out = []
    for key, rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok"]
        fails = len(rs) - len(ok)
        lo, hi = wilson_interval(fails, len(rs))
        entry = {**dict(zip(design, key)), "runs": len(rs), "failed": fails,
                 "p_fail": fails / len(rs), "p_fail_lo": lo, "p_fail_hi": hi}
        for m in metrics:
            v = np.array([r[m] for r in ok if isinstance(r[m], (int, float))], dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                q = np.quantile(v, [0.05, 0.5, 0.95])
                entry[m] = {"mean": float(v.mean()), "q05": float(q[0]), "q50": float(q[1]),
                            "q95": float(q[2]), f"cvar{alpha:g}": cvar(v, alpha)}
        out.append(entry)
    return out


def write_report(out: str | Path, alpha: float = 0.9, metric: str | None = None) -> Path:
    """``DIR/report.md``: failure probability and metric statistics per design, with
    ``factors.png`` (P(fail) and ``metric`` — default the first tracking-error column —
    against each grid factor) and ``map.png`` (P(fail) over the first two factors)."""
    from .results import atomic_write_bytes
    from .sweep_files import check_metric, read_sweep
    out = Path(out)
    meta, rows = read_sweep(out)   # both files checked: one row per run of sweep.json
    check_metric(metric, rows)
    design = list(meta["spec"]["grid"])
    summary = summarize(rows, design, alpha)
    lines = [f"# Sweep report: {meta['spec']['base']}", "",
             f"{len(rows)} runs: {len(summary)} design(s) x {meta['spec']['replicates']} "
             f"replicate(s); random factors: {', '.join(meta['spec']['random']) or 'none'} "
             "(common random numbers across designs).", "",
             "| design | runs | failed | P(fail) [95 % Wilson] |", "|---|---|---|---|"]
    for e in summary:
        name = ", ".join(f"{k} = {e[k]}" for k in design) or "(all runs)"
        lines.append(f"| {name} | {e['runs']} | {e['failed']} | {e['p_fail']:.3f} "
                     f"[{e['p_fail_lo']:.3f}, {e['p_fail_hi']:.3f}] |")
    metrics = [k for k in (rows[0] if rows else {}) if "[" in k]
    for m in metrics:
        lines += ["", f"## {m}", "", f"| design | mean | 5 % | median | 95 % | CVaR {alpha:g} |",
                  "|---|---|---|---|---|---|"]
        for e in summary:
            s = e.get(m)
            name = ", ".join(f"{k} = {e[k]}" for k in design) or "(all runs)"
            if s:
                lines.append(f"| {name} | {s['mean']:.4g} | {s['q05']:.4g} | {s['q50']:.4g} | "
                             f"{s['q95']:.4g} | {s[f'cvar{alpha:g}']:.4g} |")
    from .requirements import parse, report_lines
    reqs = parse(meta.get("requirement") or None, "sweep.json: requirement")
    lines[4:4] = report_lines(reqs, rows, design, meta.get("interval", "wilson"))
    lines += _figures(out, rows, design, metric or next(iter(metrics), None), reqs,
                      meta.get("interval", "wilson"))
    path = out / "report.md"
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())
    return path


def _figures(out: Path, rows: list[dict], design: list[str], metric: str | None,
             reqs=(), method: str = "wilson") -> list[str]:
    if not design or not rows or metric is None:
        return []
    from .viz.plots_sweep import factor_figure, map_figure
    factor_figure(rows, design, metric, out / "factors.png", reqs, method)
    lines = ["", "## Figures", "", f"![P(fail) and {metric} per factor](factors.png)"]
    if len(design) >= 2:
        map_figure(rows, design[0], design[1], out / "map.png", reqs, method)
        lines += ["", f"![failure map over {design[0]} and {design[1]}](map.png)"]
    from .viz.plots_paired import paired_figure
    if paired_figure(rows, design, metric, out / "paired.png") is not None:
        lines += ["", f"![paired differences of {metric} (common random numbers)](paired.png)"]
    return lines
