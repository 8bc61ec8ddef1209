"""Command line: mjdob list | show | run | reproduce | identify | view, a thin layer over the
library.

Every error is one line on stderr, "mjdob: error: ...", and an exit code: 2 for bad input
(a scenario, a value, a path, a damaged result folder), 1 for a failed run or a file that
could not be written, 130 for Ctrl-C, 143 for SIGTERM; a closed pipe ends quietly. No
traceback reaches the user (MJDOB_DEBUG=1 shows the traceback of an internal error).
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
import warnings
from pathlib import Path

from .errors import ConfigError, ResultError
from .procpool import spawn_map, spawn_pool

DESCRIPTION = ("Disturbance observers and flatness-based control against MuJoCo/ODE plants "
               "(Kaldmae & Kotta 2020). Bad input gets one line and exit code 2, a failed "
               "run exit code 1, Ctrl-C 130.")


def load_scenario(ref: str, overrides: list[str] | None = None):
    """A scenario by registry name or TOML path, with ``--set`` overrides applied."""
    from .scenario import apply_overrides, load_toml
    from .scenarios import get
    sc = load_toml(ref) if ref.endswith(".toml") else get(ref)
    return apply_overrides(sc, overrides or [])


class ProgressLine:
    """A one-line progress report on stderr: percentage, elapsed and remaining time."""

    def __init__(self, label: str, stream=sys.stderr):
        self.label, self.stream, self.t0 = label, stream, time.perf_counter()
        self.tty = getattr(stream, "isatty", lambda: False)()
        self.last = -1.0

    def __call__(self, done: int, total: int) -> None:
        el = time.perf_counter() - self.t0
        # a terminal gets a live line twice a second; a log file a line every ~10 s
        if done < total and el - self.last < (0.5 if self.tty else 10.0):
            return
        self.last = el
        eta = el / done * (total - done) if done else 0.0
        end = "\n" if done >= total or not self.tty else ""
        self.stream.write(f"{chr(13) if self.tty else ''}{self.label}: {100 * done / total:5.1f}%  {el:6.1f} s elapsed, "
                          f"~{eta:5.1f} s left{end}")
        self.stream.flush()


def run_one(sc, out: Path, quiet: bool = False, max_memory=None):
    from .sim import run
    res = run(sc, progress=None if quiet else ProgressLine(sc.name), max_memory=max_memory)
    res.save(out)
    return res


def _print_metrics(res) -> None:
    for k, v in res.metrics.items():
        if hasattr(v, "by_label"):
            v = ", ".join(f"{lab} = {e['value']:.6g}"
                          f"{' ' + e['unit'] if e['unit'] not in ('', '1') else ''}"
                          for lab, e in v.by_label().items())
        print(f"  {k:22s} {v}")


def check_scenario(sc, max_memory=None) -> None:
    """Every check a run makes before its first tick (the components are built, the
    memory estimated), without running: 'show' validates exactly as much as 'run'."""
    from .sim import build
    parts = build(sc, max_memory)
    parts.plant.close()


def cmd_list(args) -> int:
    from .scenarios import _SCENARIOS, names
    if args.tag is not None and not names(args.tag):
        tags = sorted({t for n in names() for t in _SCENARIOS[n]().get("tags", ())})
        raise ConfigError(f"--tag: no scenario has the tag {args.tag!r}; tags: "
                          f"{', '.join(tags)}")
    for n in names(args.tag):
        spec = _SCENARIOS[n]()
        print(f"{n:28s} [{', '.join(spec.get('tags', ()))}]  {spec.get('description', '')}")
    return 0


def cmd_run(args) -> int:
    from .preflight import check_output_dir
    sc = load_scenario(args.scenario, args.set)
    out = check_output_dir("--out", Path(args.out) if args.out else Path("out") / sc.name)
    found = [n for n in ("summary.json", "result.npz") if (out / n).exists()]
    if found and not args.force:
        where = "" if args.out else " (out/NAME is the default, also of a run with --set)"
        raise ConfigError(f"--out: {out} already holds a result ({found[0]}){where}; give "
                          "another --out, or --force to replace it")
    res = run_one(sc, out, args.quiet, args.max_memory)
    line = (f"{sc.name}: {res.status}{' (' + res.failure + ')' if res.failure else ''}; "
            f"wrote {out / 'result.npz'} and {out / 'summary.json'}")
    # a failed run says so on stderr (the metrics of what was recorded stay on stdout)
    print(line, file=sys.stdout if res.ok else sys.stderr, flush=True)
    _print_metrics(res)
    return 0 if res.ok else 1


def cmd_show(args) -> int:
    from .scenario import dumps_toml
    sc = load_scenario(args.scenario, args.set)
    check_scenario(sc, args.max_memory)
    print(dumps_toml(sc, notes=True), end="")
    return 0


def cmd_reproduce(args) -> int:
    """Every scenario tagged 'paper', its figures and tables and a 3D view per run.

    One task per plant kind (its runs, views and reports), in parallel processes: each
    kernel is then compiled once (numba's first compile of a plant's loop takes seconds),
    in the process that runs that plant. A scenario that fails (or cannot run) does not
    stop the others, their views or the reports that do not need it. Every finished
    scenario's files stay on Ctrl-C; --resume keeps every result whose spec is unchanged
    and runs only the rest."""
    from concurrent.futures.process import BrokenProcessPool

    from .preflight import check_output_dir
    from .scenarios import names
    out = check_output_dir("--out", Path(args.out))
    wanted = names("paper")
    if args.only:
        wanted = [n for n in wanted if any(p and n.startswith(p) for p in args.only)]
        if not wanted:
            raise ConfigError(f"--only: no paper scenario starts with {', '.join(args.only)}; "
                              f"paper scenarios: {', '.join(names('paper'))}")
    by_plant: dict[str, list[str]] = {}
    for name in wanted:
        by_plant.setdefault(_plant_of(name), []).append(name)
    # the most work first, so the shorter tasks fill in beside it
    plants = sorted(by_plant, key=lambda p: -len(by_plant[p]))
    jobs = min(_check_jobs(args.jobs), len(plants))
    t0 = time.perf_counter()
    outcomes, problems, reported, missing = [], [], set(), set()
    tasks = [(by_plant[p], out, args.resume, args.max_memory) for p in plants]
    try:
        with _pool(jobs) as pool:
            for runs, paths, reps, probs, lost in pool.imap(_reproduce_task, tasks):
                for name, status, failure, secs in runs:
                    how = "kept (--resume)" if secs is None else f"in {secs:.1f} s"
                    print(f"{name}: {status}{' (' + failure + ')' if failure else ''} {how}",
                          file=sys.stderr)
                outcomes += runs
                problems += probs
                missing |= set(lost)
                reported |= set(reps)
                for path in paths:
                    print(f"wrote {path}")
        # reports across plant kinds
        paths, probs = _reports(wanted, out, skip=reported, missing=missing)
        problems += probs
        for path in paths:
            print(f"wrote {path}")
    except KeyboardInterrupt:
        print(f"mjdob: interrupted; the finished scenarios' files stay in {out} "
              "('mjdob reproduce --resume' runs only the rest)", file=sys.stderr)
        return 130
    except BrokenProcessPool:
        _error(f"reproduce: a worker process died (out of memory?); the finished scenarios' "
               f"files stay in {out}; try --jobs 1, or --resume")
        return 1
    print(f"reproduce: {len(wanted)} runs in {time.perf_counter() - t0:.1f} s on {jobs} "
          f"process(es)", file=sys.stderr)
    failed = [f"{n}: {f}" for n, st, f, _ in outcomes if st != "ok"] + problems
    if failed:
        print("failed:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


def _plant_of(name: str) -> str:
    """The plant kind of a named scenario; one that does not validate is grouped by what
    its spec names (its own task then reports why it cannot run)."""
    from .scenarios import _SCENARIOS, get
    try:
        return get(name).plant
    except ConfigError:
        plant = _SCENARIOS[name]().get("plant")
        return plant if isinstance(plant, str) else "?"


def _reproduce_task(task):
    return _reproduce_plant(*task)


def _reproduce_plant(wanted: list[str], out: Path, resume: bool = False, max_memory=None):
    """Run, save and view the named scenarios of one plant kind, then make every report
    that needs only them. A scenario that cannot run, a view or a report that fails is
    reported, and the rest go on. Returns (run outcomes, written paths, report names
    handled, problems); an outcome's seconds are None for a result kept by ``resume``."""
    from .results import Result
    from .scenarios import get
    runs, paths, results, problems, missing = [], [], {}, [], set()
    for name in wanted:
        t0 = time.perf_counter()
        try:
            sc = get(name)
            kept = _finished(out / name, sc) if resume else None
            res = kept or run_one(sc, out / name, quiet=True, max_memory=max_memory)
        except (ConfigError, ResultError) as err:
            problems.append(f"{name}: {err}")
            missing.add(name)
            continue
        except Exception as err:  # noqa: BLE001  (one scenario must not stop the others)
            problems.append(f"{name}: {type(err).__name__}: {err}")
            missing.add(name)
            continue
        results[name] = res
        runs.append((name, res.status, res.failure,
                     None if kept else time.perf_counter() - t0))
        for hook in _REPRODUCE_HOOKS:
            done = getattr(hook, "done", None)
            if kept is not None and done is not None and done(name, out, res):
                continue
            try:
                paths += hook({name: Result.load(out / name)}, out) or []
            except Exception as err:  # noqa: BLE001
                problems.append(f"{name}: {getattr(hook, '__name__', 'hook')}: "
                                f"{type(err).__name__}: {err}")
    reps, probs = _reports(wanted, out, results=results, missing=missing)
    return (runs, paths + reps, [r.name for r in _reports_for(wanted)], problems + probs,
            sorted(missing))


def _finished(folder: Path, sc):
    """The saved result of ``sc`` in ``folder`` if it is complete and of the same spec and
    mjdob version, else None."""
    from . import __version__
    from .results import Result
    if not (folder / "summary.json").is_file():
        return None
    try:
        res = Result.load(folder)
    except ResultError:
        return None
    if res.spec != sc.to_dict() or res.versions.get("mjdob") != __version__:
        return None
    return res


def _reports_for(wanted, skip=()):
    from .scenarios import reports
    return [r for r in reports() if r.name not in skip and set(r.scenarios) <= set(wanted)]


def _reports(wanted, out: Path, skip=(), results=None,
             missing=()) -> tuple[list[Path], list[str]]:
    """Every report whose scenarios are all in ``wanted`` (loaded from ``out`` unless
    given), except those named in ``skip``: (written paths, problems). A report that needs
    a scenario in ``missing`` (it could not run: an older folder of it is not used) or
    without a result is not made, one that fails is reported; the others are made."""
    from .results import Result
    written, problems = [], []
    for rep in _reports_for(wanted, skip):
        lost = [n for n in rep.scenarios if n in missing]
        if lost:
            problems.append(f"{rep.name}: not made, {', '.join(lost)} did not run")
            continue
        try:
            res = {n: (results or {}).get(n) or Result.load(out / n) for n in rep.scenarios}
        except ResultError as err:
            problems.append(f"{rep.name}: not made, a scenario has no result ({err})")
            continue
        try:
            written += list(rep.make(res, out))
        except Exception as err:  # noqa: BLE001  (one report must not stop the others)
            problems.append(f"{rep.name}: {type(err).__name__}: {err}")
    return written, problems


def _check_jobs(jobs: int | None) -> int:
    if jobs is None:
        return max(1, os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {jobs}")
    return jobs


class _InProcess:
    """The pool interface without processes (``--jobs 1``)."""

    def imap(self, fn, iterable):
        return map(fn, iterable)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class _Processes:
    """Worker processes (spawn: a clean interpreter each, no inherited threads). Leaving
    the block normally waits for them; leaving it by an exception (Ctrl-C, SIGTERM)
    terminates them at once (SIGTERM, which each worker turns into SystemExit so that a
    save in progress removes its temporary files)."""

    def __init__(self, jobs: int):
        self.ex = spawn_pool(jobs)

    def imap(self, fn, iterable):
        return spawn_map(self.ex, fn, iterable)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            # the executor has no public way to stop running tasks (Python < 3.14): its
            # worker processes, which this object started, are terminated by handle
            for proc in list((getattr(self.ex, "_processes", None) or {}).values()):
                proc.terminate()
            self.ex.shutdown(wait=True, cancel_futures=True)
        else:
            self.ex.shutdown(wait=True)
        return False


def _pool(jobs: int):
    return _InProcess() if jobs == 1 else _Processes(jobs)


def cmd_sweep(args) -> int:
    """Many runs of one base scenario over factors (see :mod:`mjdob.sweep`)."""
    from .sweep import load_spec, run_sweep
    spec = load_spec(args.spec)
    if args.cluster is not None and args.jobs is not None:
        raise ConfigError("--jobs: not with --cluster (the cluster's workers are the "
                          "processes)")
    jobs = None if args.jobs is None else _check_jobs(args.jobs)   # None: auto_jobs
    path = run_sweep(spec, args.out, jobs=jobs, resume=args.resume,
                     progress=None if args.quiet else ProgressLine("sweep"),
                     cluster=args.cluster, keep_results=args.keep_results,
                     log=None if args.quiet else _note)
    print(f"wrote {path} and {Path(args.out) / 'sweep.json'}")
    return 0


def _note(text: str) -> None:
    """A line of its own on stderr, also under a live progress line (which redraws)."""
    tty = getattr(sys.stderr, "isatty", lambda: False)()
    _error_line(f"\r\033[K{text}" if tty else text)


def cmd_report(args) -> int:
    """report.md of a finished sweep folder."""
    from .sweep import write_report
    folder = Path(args.dir)
    if not 0 < args.alpha < 1:
        raise ConfigError(f"--alpha: must be in (0, 1), got {args.alpha}")
    if not ((folder / "runs.csv").exists() and (folder / "sweep.json").exists()):
        raise ConfigError(f"report: {folder} holds no runs.csv and sweep.json (a folder "
                          "written by 'mjdob sweep')")
    print(f"wrote {write_report(folder, args.alpha, args.metric)}")
    return 0


def cmd_robust(args) -> int:
    """The shipped robustness suite (see :mod:`mjdob.robust`); --doc writes the document."""
    from .preflight import check_output_dir
    from .robust import plants, run_suite
    out = check_output_dir("--out", Path(args.out))
    jobs = _check_jobs(args.jobs)
    try:
        with _pool(jobs) as pool:
            summary = run_suite([args.plant] if args.plant else plants(), args.size, out,
                                pool=pool if jobs > 1 else None, jobs=jobs,
                                resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"mjdob: interrupted; the finished studies stay in {out} ('mjdob robust "
              "--resume' runs only the rest)", file=sys.stderr)
        return 130
    print(f"wrote {out / 'summary.md'} and {out / 'robust.json'}")
    if args.doc:
        from .robust_doc import write_doc
        for path in write_doc(summary, out, Path(args.doc)):
            print(f"wrote {path}")
    return 0


def cmd_check(args) -> int:
    """Rerun stored baselines (baselines/*.json) and name every KPI that moved beyond its
    tolerance (exit 1); --update rewrites them from this run instead."""
    from . import baselines as bl
    folder = Path(args.dir) if args.dir else bl.DIR
    names = args.names or list(bl.FAST)
    overrides: dict[str, list[str]] = {}
    for item in args.set:
        scen, sep, rest = item.partition(":")
        if not sep or "=" not in rest:
            raise ConfigError(f"--set: expected SCENARIO:KEY=VALUE, got {item!r}")
        overrides.setdefault(scen, []).append(rest)
    if args.update:
        return _update_baselines(bl, names, folder, args)
    for name in names:   # every file checked before the first run
        bl.load(name, folder)
    moved_any = False
    for name in names:
        print(f"check: {name}: rerunning its scenarios (this takes a while)",
              file=sys.stderr, flush=True)
        rows = bl.check(name, folder, overrides or None)
        moved = [r for r in rows if r["moved"]]
        moved_any |= bool(moved)
        entries = sorted({r["entry"] for r in rows})
        print(f"## {name}: {len(rows)} KPIs of {len(entries)} entries, {len(moved)} moved "
              "beyond tolerance\n")
        print(bl.entry_table(rows) + "\n")
        if moved or args.all:
            print(bl.table(rows, everything=args.all) + "\n")
        for r in moved:
            print(f"moved: {name}: {r['entry']}: {r['kpi']}", file=sys.stderr)
    return 1 if moved_any else 0


def _update_baselines(bl, names, folder, args) -> int:
    for name in names:
        if name in bl.SCENARIO_SETS:
            print(f"wrote {bl.update_scenarios(name, folder)}")
        elif name.startswith("robust-"):
            import json
            out = Path(args.out) if args.out else None
            if out is None or not (out / "robust.json").is_file():
                raise ConfigError(f"--update {name}: give --out DIR of a finished 'mjdob "
                                  f"robust --size {name[7:]}' run")
            summary = json.loads((out / "robust.json").read_text())
            if summary["size"] != name[7:]:
                raise ConfigError(f"--out: {out} holds a {summary['size']} run, not "
                                  f"{name[7:]}")
            print(f"wrote {bl.update_robust(summary, out, folder)}")
        else:
            raise ConfigError(f"--update: unknown baseline {name!r}; allowed: "
                              f"{', '.join(bl.SCENARIO_SETS)}, robust-<size>")
    return 0


def cmd_margin(args) -> int:
    """How far one true parameter may be off before a requirement is lost."""
    from .margin import Requirement, search
    sc = load_scenario(args.scenario, args.set)
    _check_margin_options(sc, args)
    req = Requirement(args.array, args.label, args.bound, args.target, args.t_from)
    print(f"margin: {sc.name}: {args.param}, a nominal run and a scan outward from nominal "
          f"(first step {100 * args.step:g} %, x{args.growth:g} per step) in one batch, then "
          "rounds of 8 runs per side until the first holding/failing pair is narrower than "
          "--tol", file=sys.stderr, flush=True)
    res = search(sc, args.param, req, limit=args.limit, tol=args.tol, step=args.step,
                 growth=args.growth)
    print(res.sentence(sc.name))
    if not res.nominal_holds:
        return 1
    return 0


def _check_margin_options(sc, args) -> None:
    """Every option of 'margin' before any run: ranges, and the array and label against
    the scenario's recorded signals."""
    from .margin import _check_param
    from .sim import build, signals_of
    arrays = ("x", "y", "z", "u", "w", "w_hat", "x_hat")
    if args.array not in arrays:
        raise ConfigError(f"--array: allowed: {', '.join(arrays)}; got {args.array!r}")
    for flag, v in (("--bound", args.bound), ("--limit", args.limit), ("--tol", args.tol),
                    ("--t-from", args.t_from), ("--target", args.target)):
        if v is not None and not math.isfinite(v):
            raise ConfigError(f"{flag}: expected a finite number, got {v}")
    if not args.bound > 0:
        raise ConfigError(f"--bound: must be > 0, got {args.bound}")
    if not 0 < args.limit < 1:
        raise ConfigError(f"--limit: the largest relative error searched, must be in (0, 1) "
                          f"(1 would make the parameter 0 or double it), got {args.limit}")
    if not (0 < args.tol < args.limit):
        raise ConfigError(f"--tol: must be in (0, --limit = {args.limit}), got {args.tol}")
    if not 0 <= args.t_from < sc.horizon:
        raise ConfigError(f"--t-from: must be in [0, horizon = {sc.horizon:g} s), got "
                          f"{args.t_from}")
    _check_param(sc, args.param)
    parts = build(sc)
    parts.plant.close()
    sig = signals_of(parts, sc)
    labels = sig[args.array].labels
    if args.label not in labels:
        raise ConfigError(f"--label: {args.array} has no column {args.label!r}; allowed: "
                          f"{', '.join(labels)}")
    if args.target is None and args.label not in sig["y_ref"].labels:
        raise ConfigError(f"--label: {args.label!r} has no reference (y_ref: "
                          f"{', '.join(sig['y_ref'].labels)}); give --target")


def cmd_period(args) -> int:
    """Critical sample period h*, measured and predicted, per observer form
    (see :mod:`mjdob.sampling`)."""
    from .preflight import check_output_file
    from .sampling import check_options, markdown, period_table, spec_of
    sc = load_scenario(args.scenario, args.set)
    forms = tuple(args.forms.split(","))
    check_options(sc, forms, args.k_min, args.k_max)   # every option before any work
    for flag in ("out", "plot", "statespace"):
        if getattr(args, flag):
            check_output_file(f"--{flag}", getattr(args, flag))
    if args.plot:
        _check_figure_name("--plot", args.plot)
    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    if args.statespace:   # the linearization at the scenario's own period (python-control)
        from .statespace import all_systems, save_npz
        save_npz(args.statespace, all_systems(sc))
    rows = period_table(sc, forms=forms, k_max=args.k_max, log=log,
                        k_min=args.k_min)
    text = markdown(sc, rows)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    if args.plot:
        from .viz.plots_sampling import h_star_figure
        h_star_figure(sc.name or sc.plant, spec_of(sc.plant), rows, Path(args.plot))
    return 0


def _check_figure_name(flag: str, path: str) -> None:
    """A figure's file name ends in a format matplotlib writes (.png, .pdf, .svg, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase
    kinds = sorted(FigureCanvasBase.get_supported_filetypes())
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in kinds:
        raise ConfigError(f"{flag}: {path!r} does not end in a figure format; allowed: "
                          f"{', '.join('.' + k for k in kinds)}")


def cmd_compare_observers(args) -> int:
    """BDO k = 1, 2, 3 and the ESO, each form, on common random numbers (see
    :mod:`mjdob.compare`): markdown table, JSON and figure in --out."""
    from .compare import compare, markdown, write
    from .preflight import check_output_dir
    sc = load_scenario(args.scenario, args.set)
    check_output_dir("--out", Path(args.out))
    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    result = compare(sc, sigma=args.noise, noise_on=args.noise_on, step=args.step,
                     t_from=args.t_from, log=log)
    print(markdown(result), end="")
    for path in write(result, args.out):
        print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_identify(args) -> int:
    """Fit eq. (28) to open-loop runs of the scenario's plant (see :mod:`mjdob.identify`)."""
    import json

    from .identify import identify
    from .preflight import check_output_file
    from .results import atomic_write_bytes
    from .validation import strict_json
    sc = load_scenario(args.scenario, args.set)
    if args.json:
        check_output_file("--json", args.json)
    idr = identify(sc, duration=args.duration, tolerance=args.tolerance,
                   log_period=args.log_period or None)
    print(f"{sc.name}: eq. (28) fitted to {idr.samples} log samples x 3 equations "
          f"(mismatch: {dict(sc.mismatch) or 'none'})")
    print(idr.table())
    changed = idr.changed()
    print(f"changed by more than {100 * args.tolerance:g} %: {', '.join(changed) or 'none'}")
    if args.json:
        text = json.dumps(strict_json(
            {"values": idr.values, "nominal": idr.nominal, "rel_error": idr.rel_error(),
             "changed": changed, "residual_rms": idr.residual_rms}), indent=2,
            allow_nan=False)
        atomic_write_bytes(Path(args.json), text.encode())
        print(f"wrote {args.json}")
    return 0


def cmd_view(args) -> int:
    """3D view of a run (see :mod:`mjdob.viz.view`): live in meshcat, or ``--html`` offline."""
    if (args.scenario is None) == (args.result is None):
        raise ConfigError("view: give a scenario name / .toml file, or --result DIR "
                          "(one of the two)")
    if args.html:
        from .preflight import check_output_file
        check_output_file("--html", args.html)
    from .viz.view import build_view, serve, write_html

    def make_view():
        if args.result:
            from .results import Result
            res = Result.load(Path(args.result))
        else:
            from .sim import run
            sc = load_scenario(args.scenario, args.set)
            res = run(sc, progress=ProgressLine(sc.name), max_memory=args.max_memory)
        if res.t.size == 0:
            raise _NothingToShow(f"{res.name or 'the run'}: the run failed before recording "
                                 f"a row ({res.failure or 'no failure text'}); nothing to show")
        if not res.ok:
            print(f"note: the run failed ({res.failure}); showing what was recorded",
                  file=sys.stderr)
        # live: real time unless --speed; a recording picks a watchable speed and says so
        speed = args.speed if (args.speed or args.html) else 1.0
        try:
            view = build_view(res, speed=speed)
        except (KeyError, IndexError) as err:
            if not args.result:
                raise
            # a saved folder whose columns are not those of its plant (foreign or edited)
            raise ResultError(f"{args.result}: cannot be shown: its columns are not those "
                              f"of a {res.spec.get('plant')!r} run ({err})") from None
        print(f"playing {res.name}: {view.replay.rows.size} frames at "
              f"{view.replay.speed:.3g}x real time", file=sys.stderr)
        return view

    if args.html:
        path = write_html(make_view(), args.html)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, plays offline)")
        return 0
    try:
        serve(make_view)  # stops its server in every case, Ctrl-C included
    except KeyboardInterrupt:
        # The server is stopped. Leave without the interpreter's teardown: twice, on a
        # loaded machine, the process was seen not to exit after Ctrl-C (cause not
        # localized); skipping finalizers (pyzmq, tornado) rules that place out.
        print("mjdob: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)
    return 0


class _NothingToShow(Exception):
    """A failed run recorded no row: exit 1 with one line."""


def _reproduce_views(results, out) -> list[Path]:
    from .viz.view import reproduce_views
    return reproduce_views(results, out, quiet=True)


def _view_done(name: str, out: Path, res) -> bool:
    """The view of a kept result is there (or none is made: fewer than two rows)."""
    return res.t.size < 2 or (out / name / "view.html").is_file()


_reproduce_views.done = _view_done


#: extra steps of ``mjdob reproduce`` after the reports, ``hook(results, out_dir)``
_REPRODUCE_HOOKS: list = [_reproduce_views]


class _Parser(argparse.ArgumentParser):
    """argparse with errors on one line: "mjdob: error: ... (see 'mjdob run --help')"."""

    def error(self, message):
        sys.stderr.write(f"mjdob: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def _number(low: float | None = None, strict: bool = True, name: str = "a number"):
    """An argparse type: a finite number (no nan/inf), > ``low`` (or >= with strict=False)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {name}, got {text!r}") from None
        if not math.isfinite(v) or (low is not None and (v <= low if strict else v < low)):
            raise argparse.ArgumentTypeError(f"expected {name}, got {text!r}")
        return v
    parse.__name__ = name
    return parse


def _size(text: str):
    from .preflight import parse_bytes
    try:
        return parse_bytes("--max-memory", text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--max-memory: ")) from None


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    p = _Parser(prog="mjdob", description=DESCRIPTION)
    p.add_argument("--version", action="version", version=f"mjdob {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("list", help="list the named scenarios and their tags")
    s.add_argument("--tag", help="only scenarios with this tag")
    s.set_defaults(fn=cmd_list)

    def scenario_args(s):
        s.add_argument("scenario", help="scenario name (see 'mjdob list') or a .toml file")
        s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a field, e.g. --set observer.poles=[-30,-35,-40]")

    def memory_arg(s):
        s.add_argument("--max-memory", type=_size, metavar="SIZE",
                       help="refuse a run estimated to need more memory than this, e.g. 16G "
                            "(default: $MJDOB_MAX_MEMORY, else 4G)")

    s = sub.add_parser("run", help="run one scenario; writes result.npz and summary.json")
    scenario_args(s)
    s.add_argument("--out", help="output folder (default out/NAME)")
    s.add_argument("--force", action="store_true",
                   help="replace a result already in the output folder")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    memory_arg(s)
    s.set_defaults(fn=cmd_run)

    s = sub.add_parser("show", help="check a scenario as 'run' would and print it as TOML "
                                    "(after --set overrides), with units as comments")
    scenario_args(s)
    memory_arg(s)
    s.set_defaults(fn=cmd_show)

    s = sub.add_parser("reproduce", help="run every scenario tagged 'paper'; write figures "
                                         "and tables")
    s.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    s.add_argument("--only", action="append", metavar="PREFIX",
                   help="only scenarios whose name starts with PREFIX (repeatable)")
    s.add_argument("--resume", action="store_true",
                   help="keep every result already in the output folder whose spec is "
                        "unchanged; run only the rest")
    s.add_argument("--quiet", action="store_true")
    s.add_argument("--jobs", type=int, help="processes (default: one per core)")
    memory_arg(s)
    s.set_defaults(fn=cmd_reproduce)

    from .commands import tune as tune_command; tune_command.register(sub)  # noqa: E702
    s = sub.add_parser("sweep", help="many runs of one scenario over a grid and random "
                                     "factors (TOML spec); writes runs.csv and sweep.json")
    s.add_argument("spec", help="sweep spec (.toml): base, replicates, [set], [grid], [random]")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--jobs", type=int, help="processes (default: 1 when the runs take "
                   "compiled kernels, which then use a thread per core; else one per core)")
    s.add_argument("--resume", action="store_true", help="continue a stopped sweep in --out")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.add_argument("--cluster", metavar="ADDRESS|local:N",
                   help="run on Dask distributed: a scheduler's address (tcp://HOST:PORT) "
                        "or local:N worker processes on 127.0.0.1 (needs "
                        "'mjdob[cluster]'; see docs/CLUSTER.md)")
    s.add_argument("--keep-results", action="store_true",
                   help="also save every run's result folder in --out/results/ (on a "
                        "cluster, written by the workers: --out must be shared storage)")
    s.set_defaults(fn=cmd_sweep)

    s = sub.add_parser("report", help="report.md of a sweep folder: failure probability "
                                      "(Wilson 95 %%) and metric statistics per design")
    s.add_argument("dir", help="a folder written by 'mjdob sweep'")
    s.add_argument("--alpha", type=float, default=0.9, help="CVaR level (default 0.9)")
    s.add_argument("--metric", help="runs.csv column for the factor figure (default: the "
                                    "first tracking-error column)")
    s.set_defaults(fn=cmd_report)

    s = sub.add_parser("robust", help="the shipped robustness suite: every plant with and "
                                      "without the disturbance estimate under mismatch, "
                                      "noise and disturbances; failure probabilities, "
                                      "margins, report")
    s.add_argument("--plant", help="only this plant (default: every plant with a suite)")
    s.add_argument("--size", default="default", help="quick (for tests: 10-25 s per plant), "
                                                     "default (~10 min on 2 cores) or full")
    s.add_argument("--out", default="out/robust", help="output folder (default out/robust)")
    s.add_argument("--jobs", type=int, help="processes (default: one per core)")
    s.add_argument("--resume", action="store_true", help="keep finished studies and margins")
    s.add_argument("--doc", nargs="?", const="docs/ROBUSTNESS.md", metavar="PATH",
                   help="also write the document (default docs/ROBUSTNESS.md, figures in "
                        "docs/robustness/)")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(fn=cmd_robust)

    s = sub.add_parser("check", help="rerun the stored baselines (baselines/*.json) and "
                                     "name every KPI that moved beyond its tolerance "
                                     "(exit 1)")
    s.add_argument("names", nargs="*", metavar="NAME",
                   help="baselines (default: paper; catalog: the other registered "
                        "scenarios; robust-quick, robust-default rerun the suite)")
    s.add_argument("--update", action="store_true",
                   help="rewrite the baselines from this run (robust-*: from --out)")
    s.add_argument("--set", action="append", default=[], metavar="SCENARIO:KEY=VALUE",
                   help="check a changed scenario, e.g. hvac-paper:controller.poles=[-3e-4,"
                        "-3e-4]")
    s.add_argument("--out", help="with --update robust-SIZE: the folder of that run")
    s.add_argument("--dir", help="baselines folder (default: the checkout's baselines/)")
    s.add_argument("--all", action="store_true", help="print every KPI, not only moved ones")
    s.set_defaults(fn=cmd_check)

    s = sub.add_parser("margin", help="how far one true parameter may be off (relative) "
                                      "before a requirement is first lost: a scan "
                                      "outward from nominal, then bisection")
    scenario_args(s)
    s.add_argument("--param", required=True, help="true parameter, e.g. C2")
    s.add_argument("--array", default="z", help="recorded array (default z)")
    s.add_argument("--label", required=True, help="its column, e.g. x1")
    s.add_argument("--bound", type=float, required=True, help="allowed max |value - target|")
    s.add_argument("--target", type=float, help="target value (default: the reference)")
    s.add_argument("--t-from", type=float, default=0.0, help="window start, s (default 0)")
    s.add_argument("--limit", type=float, default=0.9, help="search up to +-limit (0.9)")
    s.add_argument("--tol", type=float, default=0.005, help="bracket width (0.005)")
    s.add_argument("--step", type=float, default=0.01,
                   help="first scan step outward from nominal (0.01)")
    s.add_argument("--growth", type=float, default=1.5,
                   help="each scan step this times the last (1.5; 1: fixed steps)")
    s.set_defaults(fn=cmd_margin)

    s = sub.add_parser("identify", help="fit m11, m22, m33, Xuu, Yvv, Nrr of eq. (28) to "
                                        "open-loop runs of a U-CAT scenario's plant")
    s.add_argument("scenario", nargs="?", default="ucat-paper",
                   help="scenario name or .toml file (default ucat-paper)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set mismatch.a22=0.2")
    s.add_argument("--duration", type=_number(0.0, name="seconds > 0"), default=20.0,
                   help="s per excitation profile")
    s.add_argument("--tolerance", type=_number(0.0, name="a fraction > 0"), default=0.03,
                   help="relative change reported as 'changed' (default 0.03)")
    s.add_argument("--log-period", type=_number(0.0, strict=False, name="seconds >= 0"),
                   default=0.01,
                   help="state log period, s (default 0.01; 0: every physics step, exact)")
    s.add_argument("--json", metavar="PATH", help="also write the fit as JSON")
    s.set_defaults(fn=cmd_identify)

    s = sub.add_parser("period", help="critical controller period h*: bisection on "
                                      "dt_control against the plant's specification, "
                                      "and the h* of the discrete-time linearization")
    s.add_argument("scenario", help="scenario name or .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set dt_physics=10")
    s.add_argument("--forms", default="predictive,current:zoh,current:foh",
                   help="observer forms, FORM[:HOLD], comma-separated")
    s.add_argument("--k-max", type=int, default=60,
                   help="longest period tried, in physics steps (default 60)")
    s.add_argument("--k-min", type=int, default=1,
                   help="shortest period tried, in physics steps (default 1)")
    s.add_argument("--out", metavar="PATH", help="also write the markdown table")
    s.add_argument("--plot", metavar="PNG", help="also plot the measured spec value and the "
                   "predicted spectral radius against the period")
    s.add_argument("--statespace", metavar="NPZ", help="also write the linearization at the "
                   "scenario's period (closed loop; plant continuous and discrete) for "
                   "python-control, see mjdob.statespace")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(fn=cmd_period)

    s = sub.add_parser("compare-observers", help="BDO k = 1, 2, 3 and the ESO, each "
                       "discrete form, on one plant and one disturbance set (common random "
                       "numbers): RMS, lag, peaking, noise gain; table and figure")
    s.add_argument("scenario", help="scenario name or .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set horizon=1")
    s.add_argument("--out", required=True, metavar="DIR",
                   help="folder for compare.md, compare.json and compare.png")
    s.add_argument("--noise", type=_number(0.0, name="a std > 0"),
                   help="sensor noise std on --noise-on (default 1e-3 of its largest |y|)")
    s.add_argument("--noise-on", metavar="LABEL", help="the noisy output (default: the "
                   "first measured one)")
    s.add_argument("--step", type=_number(0.0, name="a step size > 0"),
                   help="step on the first disturbance channel (default: 10 %% of its "
                   "largest |d|)")
    s.add_argument("--t-from", type=_number(0.0, strict=False, name="seconds >= 0"),
                   help="start of the measured window, s (default 10 %% of the horizon)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(fn=cmd_compare_observers)

    s = sub.add_parser("view", help="3D view of a run in meshcat: live (prints the URL, "
                                    "Ctrl-C stops) or --html FILE (offline recording)")
    s.add_argument("scenario", nargs="?", help="scenario name or .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set horizon=10")
    s.add_argument("--result", metavar="DIR", help="replay a saved run (result.npz and "
                                                   "summary.json) instead of running")
    s.add_argument("--speed", type=_number(0.0, name="simulated seconds per second > 0"),
                   help="simulated seconds per second (default: "
                   "real time; with --html, runs longer than 60 s play in 60 s and AMB "
                   "runs at 0.1x, as the page states)")
    s.add_argument("--html", metavar="FILE", help="write one self-contained HTML file "
                                                  "instead of starting a viewer")
    memory_arg(s)
    s.set_defaults(fn=cmd_view)

    return p


class _Terminated(BaseException):
    """SIGTERM, raised where the process is, so that every cleanup runs on the way out."""


def _on_sigterm(signum, frame):
    raise _Terminated


def _error(message: str) -> None:
    from .errors import one_line
    try:
        print(f"mjdob: error: {one_line(message)}", file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass   # stderr itself is gone


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush does
    not report the pipe again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:   # --help, --version, or a usage error (one line, code 2)
        return exit_.code if isinstance(exit_.code, int) else 0
    from .kernels import jitcache
    notices = jitcache.compile_notices   # --quiet: no compile notice either, for this call
    jitcache.compile_notices = notices and not getattr(args, "quiet", False)
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:   # not the main thread (an embedding program): leave signals alone
        pass
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            # a library's deprecation is for its developers, not for a user of the CLI
            warnings.filterwarnings("ignore", category=DeprecationWarning)
            warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
            return args.fn(args)
    except (ConfigError, ResultError) as err:
        _error(str(err))
        return 2
    except _NothingToShow as err:
        _error(str(err))
        return 1
    except KeyboardInterrupt:
        _error_line("mjdob: interrupted")
        return 130
    except _Terminated:
        _error_line("mjdob: terminated")
        return 143
    except BrokenPipeError:
        _quiet_stdout()   # the reader went away (e.g. 'mjdob list | head'): nothing to say
        return 141
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        _error(f"{where}{err.strerror or err}")
        return 1
    except Exception as err:  # noqa: BLE001  (the last line of defence: no traceback)
        if os.environ.get("MJDOB_DEBUG"):
            raise
        _error(f"internal error: {type(err).__name__}: {err} (please report it; "
               "MJDOB_DEBUG=1 shows the traceback)")
        return 1
    finally:
        jitcache.compile_notices = notices
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning (numpy's overflow, a library's deprecation) on one line, like errors."""
    from .errors import one_line
    _error_line(f"mjdob: warning: {category.__name__}: {one_line(str(message))} "
                f"({Path(filename).name}:{lineno})")


def _error_line(text: str) -> None:
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
