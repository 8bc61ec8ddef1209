"""``mjdob robust``: the shipped robustness suite, curated sweeps for every plant.

The specs are data files in ``mjdob/suites/`` (:mod:`mjdob.suites`):

``<plant>.toml``
    ``plant``, ``base`` (registered scenario), ``title``, ``design`` (the factor whose
    values are compared, e.g. ``controller.use_estimate``) and ``designs`` (its values),
    ``headline`` (the runs.csv column the tables compare), ``notes`` (facts of the model
    that help read the results, printed with them), ``[[requirement]]`` (what a run must
    meet, the sweep vocabulary of :mod:`mjdob.requirements`: metric, label, bound,
    window; handed to every study's sweep spec) and ``interval``, ``[margin]``
    (``params``; ``step``, ``growth``, ``limit``, ``tol``, ``probes`` of
    :func:`mjdob.margin.search`; ``limits = {P = ...}`` for a parameter whose valid range
    is narrower; ``replicates``, ``level``, ``set``, ``rep_step``, ``rep_growth`` of
    :func:`mjdob.margin.replicate_margin`), and ``[sizes.<size>]`` with ``set``
    (overrides for every run of the plant at that size) and ``margin``. docs/SWEEP.md
    documents every key.
``<name>.toml`` with ``plant`` naming another file's plant (``amb_flux.toml``,
    ``ucat_real.toml``): a design level of that plant, its own base and designs, listed
    beside the plant's rows (issue 20).
``<plant>-<study>.toml``
    ``title``, ``question``, ``[sweep]`` (a sweep spec of :mod:`mjdob.sweep`; ``base``
    defaults to the plant's; the design factor is added as the last grid factor, so the
    designs of one point and replicate are paired runs with common random numbers), and
    optionally ``oat`` + ``levels`` (one sweep per parameter P with ``mismatch.P`` over the
    levels; ``param_levels = {P = [...]}`` for a parameter with a narrower range) or
    ``random_mismatch = {params, spread}`` (every ``mismatch.P`` uniform in
    [-spread, spread]); ``[sizes.<size>]`` may change ``replicates``, ``set``, ``grid``,
    ``oat`` and ``levels``.

A run *fails* when it did not finish (status ``failed``) or misses the requirement. Per
study and design the suite reports the failure probability with its 95 % interval
(Wilson or Clopper-Pearson), the failure causes, the headline statistics, and paired
ratios (no estimate / estimate on the same plant, noise and disturbance draws); per plant
and design the mismatch margin of every parameter, the first loss from nominal
(:func:`mjdob.margin.search`), against the same requirement.
"""
from __future__ import annotations

import json
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .validation import check_known

SUITES = Path(__file__).parent / "suites"
SIZES = ("quick", "default", "full")
PLANT_FIELDS = {"plant", "base", "title", "design", "designs", "headline", "requirement",
                "interval", "margin", "sizes", "notes"}
STUDY_FIELDS = {"title", "question", "sweep", "oat", "levels", "param_levels",
                "random_mismatch", "sizes"}
SIZE_FIELDS = {"replicates", "set", "grid", "oat", "levels", "margin"}
#: [margin]: the scan-then-bisect search of mjdob.margin.search, and optionally a margin
#: over replicates (mjdob.margin.replicate_margin: ``replicates`` seeds with ``set``
#: overrides, e.g. sensor noise, P(fail) crossing ``level``, scanned from ``rep_step``
#: by ``rep_growth``)
MARGIN_FIELDS = {"params", "tol", "limit", "limits", "probes", "step", "growth",
                 "replicates", "level", "set", "rep_step", "rep_growth"}
#: the order studies are reported in (others after, by name)
ORDER = ("mismatch", "mc20", "mc50", "noise", "delay", "quantization", "limited", "chirp",
         "pulse", "impulse", "daily", "runup", "current", "window", "mass", "coil", "payload")


# ---- the suite files -------------------------------------------------------------------
@dataclass(frozen=True)
class Study:
    """One sweep of the suite."""

    plant: str
    name: str           # folder name: the file's study name, or "<study>-<param>" (oat)
    group: str          # the file's study name
    title: str
    question: str
    spec: Any           # mjdob.sweep.SweepSpec
    param: str | None = None


@dataclass(frozen=True)
class PlantSuite:
    plant: str
    title: str
    base: str
    design: str
    designs: tuple
    headline: str
    requirements: tuple          # mjdob.requirements.Requirement
    margin: dict
    set: dict
    studies: tuple[Study, ...] = field(default=())
    notes: tuple[str, ...] = ()
    interval: str = "wilson"
    #: the plant kind (the file's ``plant``); a suite whose name differs from it (e.g.
    #: ``amb_flux``) is a design level of that plant: the same requirement vocabulary on
    #: a base with another design (issue 20), with fewer studies
    kind: str = ""

    @property
    def is_level(self) -> bool:
        """Whether this suite is a design level of another plant's suite."""
        return bool(self.kind) and self.kind != self.plant

    @property
    def settled(self) -> tuple[str, ...]:
        """The outputs with a steady max tracking error requirement."""
        return tuple(r.label for r in self.requirements
                     if r.metric == "steady_max_tracking_error")

    @property
    def maxima(self) -> dict:
        """The other requirements: title -> bound."""
        return {r.title: r.bound for r in self.requirements
                if r.metric != "steady_max_tracking_error"}

    def bands(self) -> dict[str, float]:
        """output -> bound of the steady max tracking error requirements."""
        return {r.label: r.bound for r in self.requirements
                if r.metric == "steady_max_tracking_error"}


def plants() -> list[str]:
    """The plants with a suite file, sorted."""
    return sorted(p.stem for p in SUITES.glob("*.toml") if "-" not in p.stem)


def _read(path: Path, allowed: set, where: str) -> dict:
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: malformed TOML: {err}") from None
    check_known(where, data, sorted(allowed))
    return data


def _size_table(data: dict, size: str, where: str) -> dict:
    table = data.get("sizes", {}).get(size, {})
    unknown = set(table) - SIZE_FIELDS
    if unknown:
        raise ConfigError(f"{where}.sizes.{size}: unknown field(s) {', '.join(sorted(unknown))}")
    return table


def load_plant(plant: str, size: str = "default") -> PlantSuite:
    """The suite of ``plant`` at ``size``, every study's sweep spec validated."""
    from .validation import check_choice
    check_choice("--plant", plant, plants())
    check_choice("--size", size, SIZES)
    where = f"suites/{plant}.toml"
    data = _read(SUITES / f"{plant}.toml", PLANT_FIELDS, where)
    sz = _size_table(data, size, where)
    from .margin import GROWTH, STEP
    from .requirements import check_interval, parse
    margin = {"params": [], "tol": 0.02, "limit": 0.9, "probes": 8, "step": STEP,
              "growth": GROWTH, **data.get("margin", {}), **sz.get("margin", {})}
    check_known(f"{where}: margin", margin, sorted(MARGIN_FIELDS))
    reqs = parse(data.get("requirement"), f"{where}: requirement")
    if not reqs:
        raise ConfigError(f"{where}: requirement: the suite needs at least one")
    suite = PlantSuite(plant, data["title"], data["base"], data["design"],
                       tuple(data["designs"]), data["headline"], reqs, margin,
                       dict(sz.get("set", {})), notes=tuple(data.get("notes", ())),
                       interval=check_interval(data.get("interval", "wilson"),
                                               f"{where}: interval"),
                       kind=str(data.get("plant", plant)))
    studies = []
    for path in sorted(SUITES.glob(f"{plant}-*.toml"), key=lambda p: _rank(p.stem)):
        studies += _studies(suite, path, size)
    return PlantSuite(**{**suite.__dict__, "studies": tuple(studies)})


def _rank(stem: str) -> tuple:
    group = stem.split("-", 1)[1]
    return (ORDER.index(group) if group in ORDER else len(ORDER), group)


def _studies(suite: PlantSuite, path: Path, size: str) -> list[Study]:
    from .sweep import spec_from_dict
    group = path.stem.split("-", 1)[1]
    where = f"suites/{path.name}"
    data = _read(path, STUDY_FIELDS, where)
    sz = _size_table(data, size, where)
    sweep = dict(data.get("sweep", {}))
    sweep.setdefault("base", suite.base)
    sweep["replicates"] = sz.get("replicates", sweep.get("replicates", 1))
    sweep["set"] = {**suite.set, **sweep.get("set", {}), **sz.get("set", {})}
    grid = {**sweep.get("grid", {}), **sz.get("grid", {})}
    rand = dict(sweep.get("random", {}))
    if "random_mismatch" in data:
        rm = data["random_mismatch"]
        rand.update({f"mismatch.{p}": {"dist": "uniform", "low": -rm["spread"],
                                       "high": rm["spread"]} for p in rm["params"]})
    sweep["random"] = rand
    from .requirements import to_dicts
    sweep.setdefault("requirement", to_dicts(suite.requirements))
    sweep.setdefault("interval", suite.interval)
    title, question = data.get("title", group), data.get("question", "")
    params = sz.get("oat", data.get("oat"))
    if params is None:
        spec = spec_from_dict({**sweep, "grid": {**grid, suite.design: list(suite.designs)}})
        return [Study(suite.plant, group, group, title, question, spec)]
    levels = sz.get("levels", data.get("levels"))
    own = data.get("param_levels", {})
    out = []
    for p in params:
        g = {**grid, f"mismatch.{p}": list(own.get(p, levels)),
             suite.design: list(suite.designs)}
        spec = spec_from_dict({**sweep, "grid": g})
        out.append(Study(suite.plant, f"{group}-{p}", group, title, question, spec, p))
    return out


# ---- the requirement -------------------------------------------------------------------
def requirement_columns(suite: PlantSuite, row: dict) -> list[tuple[str, float]]:
    """(runs.csv column, upper bound) of every requirement of the plant."""
    out = []
    for r in suite.requirements:
        col = r.column(row)
        if col is None:
            raise ConfigError(f"suites/{suite.plant}.toml: requirement {r.title}: no column "
                              f"{r.metric}{'.' + r.label if r.label else ''} [...] in the runs")
        out.append((col, r.bound))
    return out


def spec_ratio(suite: PlantSuite, row: dict) -> float:
    """max over the requirements of value / bound (> 1: lost; inf for a failed run or a
    missing value; a bound of 0 counts as lost on any value > 0)."""
    from .requirements import spec_ratio as ratio
    return ratio(suite.requirements, row)


def lost(suite: PlantSuite, row: dict) -> bool:
    from .requirements import lost_by
    return lost_by(suite.requirements, row)


def cause(suite: PlantSuite, row: dict) -> str:
    from .requirements import cause as why
    return why(suite.requirements, row)


# ---- running ---------------------------------------------------------------------------
def _study_task(task) -> tuple[str, str, int, float]:
    study, folder, resume, headline = task
    from .sweep import run_sweep, write_report
    t0 = time.perf_counter()
    csv = Path(folder) / "runs.csv"
    before = csv.read_bytes() if resume and csv.is_file() else None
    run_sweep(study.spec, folder, jobs=1, resume=resume)
    if before != csv.read_bytes() or not (Path(folder) / "report.md").is_file():
        write_report(folder, metric=headline)
    elif before is not None:   # resumed and unchanged: it keeps its report and its time
        return study.plant, study.name, _n_runs(study), None
    return study.plant, study.name, _n_runs(study), time.perf_counter() - t0


def _n_runs(study: Study) -> int:
    n = study.spec.replicates
    for v in study.spec.grid.values():
        n *= len(v)
    return n


def _margin_task(task) -> dict:
    plant, _design, value, spec, param, margin = task
    from .margin import FromRows, replicate_margin, search
    from .requirements import parse
    from .scenario import from_spec, with_values
    sc = from_spec(spec)
    req = FromRows(parse(margin["requirement"]))
    t0 = time.perf_counter()
    limit = margin.get("limits", {}).get(param, margin["limit"])
    res = search(sc, param, req, limit, margin["tol"], margin["probes"], margin["step"],
                 margin["growth"])
    out = {"plant": plant, "design": value, **res.to_dict(), "tol": margin["tol"],
           "limit": limit, "words": req.words(), "sentence": res.sentence()}
    if margin.get("replicates"):
        noisy = with_values(sc, margin.get("set", {}))
        out["replicated"] = replicate_margin(
            noisy, param, req, margin["replicates"], margin.get("level", 0.5), limit,
            margin.get("rep_step", 0.025), margin.get("rep_growth", 1.6),
            margin.get("interval", "wilson"))
        out["replicated"]["set"] = dict(margin.get("set", {}))
    out["seconds"] = time.perf_counter() - t0
    return out


def margin_tasks(suite: PlantSuite) -> list[tuple]:
    """(plant, design, value, scenario spec, param, margin settings) per design and param:
    the base with the plant's size settings, deterministic (no noise)."""
    from .requirements import to_dicts
    from .scenario import with_values
    from .scenarios import get
    out = []
    for value in suite.designs:
        sc = with_values(get(suite.base), {**suite.set, suite.design: value})
        for p in suite.margin["params"]:
            out.append((suite.plant, suite.design, value, sc.to_dict(), p,
                        {**suite.margin, "requirement": to_dicts(suite.requirements),
                         "interval": suite.interval}))
    return out


#: margin searches: runs per search, for the ETA (nominal + the 2 x 13 scan points + 2
#: sides x ~2 rounds x 8 probes)
MARGIN_RUNS = 1 + 2 * 13 + 2 * 2 * 8


def run_suite(plant_names: list[str], size: str, out: str | Path, pool=None, jobs: int = 1,
              resume: bool = False, progress: bool = True, stream=None) -> dict:
    """Run every study and margin search of ``plant_names`` at ``size`` into ``out``;
    write each study's ``report.md``, ``out/robust.json`` and ``out/summary.md``.
    ``pool``: an object with ``imap`` (and ``ex``, a concurrent.futures executor, for
    results as they finish), e.g. the CLI's pool of ``jobs`` processes; None runs in this
    process. Finished studies and margin searches stay in ``out`` (``resume`` keeps
    them)."""
    from .results import atomic_write_bytes
    out = Path(out)
    suites = [load_plant(p, size) for p in plant_names]
    validate(suites)
    t0 = time.perf_counter()
    tasks = [(s, out / s.plant / s.name, resume, su.headline) for su in suites
             for s in su.studies]
    tasks.sort(key=lambda t: -_n_runs(t[0]))      # the most runs first
    mtasks = [t for su in suites for t in margin_tasks(su)]
    total = {su.plant: 0 for su in suites}
    for t in tasks:
        total[t[0].plant] += _n_runs(t[0])
    for t in mtasks:
        total[t[0]] += MARGIN_RUNS
    from .progress import bar
    prog = bar("robust", sum(total.values()), stream=stream, enabled=progress)
    cached = _cached_margins(out, mtasks) if resume else {}
    todo_m = [t for t in mtasks if _mkey(t) not in cached]
    margins = list(cached.values())
    items = [("study", t) for t in tasks] + [("margin", t) for t in todo_m]
    timing = _load_json(out / "timing.json") if resume else {}
    # in-process runs count on the bar as they go; a task from a worker when it ends
    with prog, prog.current():
        worked = _run_tasks(pool, items, out, mtasks, margins, timing, prog) or bool(todo_m)
    _save_margins(out, mtasks, margins)
    # wall time over every invocation that worked on this folder (a resume adds its own)
    timing["_wall"] = timing.get("_wall", 0.0) + time.perf_counter() - t0
    if worked or "_jobs" not in timing:
        timing["_jobs"] = jobs if pool is not None else 1
    atomic_write_bytes(out / "timing.json", json.dumps(timing, indent=1).encode())
    from .robust_doc import summarize_suite, write_summary
    summary = summarize_suite(suites, out, margins, size, timing["_wall"])
    summary["task_seconds"] = sum(timing.get(f"{s.plant}/{s.name}", 0.0) for su in suites
                                  for s in su.studies) + sum(m["seconds"] for m in margins)
    summary["jobs"] = timing.get("_jobs", jobs if pool is not None else 1)
    atomic_write_bytes(out / "robust.json", json.dumps(_finite(summary), indent=1).encode())
    write_summary(summary, out / "summary.md")
    return summary


def validate(suites) -> None:
    """Every run's scenario of every study, and every margin probe's extremes, checked
    before anything runs (a ConfigError names the study)."""
    from .scenario import with_values
    from .sweep import expand, scenarios
    for su in suites:
        for s in su.studies:
            try:
                scenarios(s.spec, expand(s.spec))
            except ConfigError as err:
                raise ConfigError(f"suites/{su.plant}-{s.group}.toml ({s.name}): {err}") from None
        for t in margin_tasks(su):
            from .scenario import from_spec
            sc, p = from_spec(t[3]), t[4]
            lim = t[5].get("limits", {}).get(p, t[5]["limit"])
            for rel in (-min(lim, 0.999), lim):
                try:
                    with_values(sc, {f"mismatch.{p}": rel})
                except ConfigError as err:
                    raise ConfigError(f"suites/{su.plant}.toml: margin of {p} up to "
                                      f"{rel:+g}: {err}; set margin.limits.{p}") from None


def _run_tasks(pool, items, out: Path, mtasks, margins: list, timing: dict, prog) -> bool:
    """Run the study and margin tasks, keeping each result in ``out`` as it comes (a study's
    time in ``timing``, a margin in ``margins``); True if a study did any work."""
    from .results import atomic_write_bytes
    worked, done = False, 0.0
    for kind, res in _unordered(pool, _task, items):
        if kind == "study":
            plant, name, runs, secs = res
            if secs is not None:
                worked = True
                timing[f"{plant}/{name}"] = secs
                atomic_write_bytes(out / "timing.json", json.dumps(timing, indent=1).encode())
            done += runs
            prog.note(f"{plant}/{name}")
        else:
            margins.append(res)
            _save_margins(out, mtasks, margins)
            # the search's real count of runs replaces its estimate in the total
            ran = res.get("runs", MARGIN_RUNS) + res.get("replicated", {}).get("runs", 0)
            if prog.total is not None:
                prog.set_total(prog.total + ran - MARGIN_RUNS)
            done += ran
            prog.note(f"{res['plant']} margin {res['param']} ({res['design']})")
        prog.to(done)
    return worked


def _load_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def _task(item):
    kind, task = item
    return kind, (_study_task(task) if kind == "study" else _margin_task(task))


def _unordered(pool, fn, items):
    """fn over items: in this process, or on the pool's executor as they finish."""
    ex = getattr(pool, "ex", None)
    if ex is None:
        yield from (pool.imap(fn, items) if pool is not None else map(fn, items))
        return
    from concurrent.futures import as_completed
    for f in as_completed([ex.submit(fn, it) for it in items]):
        yield f.result()


def _mkey(task) -> str:
    plant, _design, value, spec, param, margin = task
    return json.dumps([plant, value, spec, param, margin], sort_keys=True, default=str)


def _cached_margins(out: Path, tasks) -> dict:
    old = _load_json(out / "margins.json")
    keys = {_mkey(t) for t in tasks}
    return {k: v for k, v in old.items() if k in keys}


def _save_margins(out: Path, tasks, margins: list[dict]) -> None:
    from .results import atomic_write_bytes
    by = {(m["plant"], m["design"], m["param"]): m for m in margins}
    table = {_mkey(t): by[(t[0], t[2], t[4])] for t in tasks if (t[0], t[2], t[4]) in by}
    atomic_write_bytes(out / "margins.json", json.dumps(table, indent=1).encode())


def _finite(obj):
    """JSON without NaN/inf (as null)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def plan_counts(plant_names: list[str], size: str) -> dict[str, int]:
    """Runs per plant at ``size`` (the sweeps, not the margin searches)."""
    return {p: sum(_n_runs(s) for s in load_plant(p, size).studies) for p in plant_names}

