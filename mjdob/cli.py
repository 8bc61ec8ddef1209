"""Command line: ``mjdob list | run | reproduce | ...`` — a thin layer over the library."""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .errors import ConfigError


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


def run_one(sc, out: Path, quiet: bool = False):
    from .sim import run
    res = run(sc, progress=None if quiet else ProgressLine(sc.name))
    res.save(out)
    return res


def _print_metrics(res) -> None:
    for k, v in res.metrics.items():
        print(f"  {k:22s} {v}")


def cmd_list(args) -> int:
    from .scenarios import _SCENARIOS, names
    for n in names(args.tag):
        spec = _SCENARIOS[n]()
        print(f"{n:28s} [{', '.join(spec.get('tags', ()))}]  {spec.get('description', '')}")
    return 0


def cmd_run(args) -> int:
    sc = load_scenario(args.scenario, args.set)
    out = Path(args.out or Path("out") / sc.name)
    res = run_one(sc, out, args.quiet)
    print(f"{sc.name}: {res.status}{' (' + res.failure + ')' if res.failure else ''}; "
          f"wrote {out / 'result.npz'} and {out / 'summary.json'}")
    _print_metrics(res)
    return 0 if res.ok else 1


def cmd_show(args) -> int:
    from .scenario import dumps_toml
    print(dumps_toml(load_scenario(args.scenario, args.set)), end="")
    return 0


def cmd_reproduce(args) -> int:
    """Every scenario tagged 'paper', its figures and tables and a 3D view per run.

    One task per plant kind (its runs, views and reports), in parallel processes: each
    kernel is then compiled once (numba's first compile of a plant's loop takes seconds),
    in the process that runs that plant."""
    from .scenarios import get, names
    out = Path(args.out)
    wanted = names("paper")
    if args.only:
        wanted = [n for n in wanted if any(n.startswith(p) for p in args.only)]
        if not wanted:
            raise ConfigError(f"--only: no paper scenario starts with {', '.join(args.only)}; "
                              f"paper scenarios: {', '.join(names('paper'))}")
    by_plant: dict[str, list[str]] = {}
    for name in wanted:
        by_plant.setdefault(get(name).plant, []).append(name)
    # the most work first, so the shorter tasks fill in beside it
    plants = sorted(by_plant, key=lambda p: -len(by_plant[p]))
    jobs = min(_check_jobs(args.jobs), len(plants))
    t0 = time.perf_counter()
    outcomes, reported = [], set()
    with _pool(jobs) as pool:
        for runs, paths, reps in pool.map(_reproduce_plant, [by_plant[p] for p in plants],
                                          [out] * len(plants)):
            for name, status, failure, secs in runs:
                print(f"{name}: {status}{' (' + failure + ')' if failure else ''} in "
                      f"{secs:.1f} s", file=sys.stderr)
            outcomes += runs
            reported |= set(reps)
            for path in paths:
                print(f"wrote {path}")
    for path in _reports(wanted, out, skip=reported):  # reports across plant kinds
        print(f"wrote {path}")
    print(f"reproduce: {len(wanted)} runs in {time.perf_counter() - t0:.1f} s on {jobs} "
          f"process(es)", file=sys.stderr)
    failed = [f"{n}: {f}" for n, st, f, _ in outcomes if st != "ok"]
    if failed:
        print("failed runs:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


def _reproduce_plant(wanted: list[str], out: Path):
    """Run, save and view the named scenarios of one plant kind, then make every report
    that needs only them. Returns (run outcomes, written paths, report names)."""
    from .results import Result
    from .scenarios import get
    runs, paths, results = [], [], {}
    for name in wanted:
        t0 = time.perf_counter()
        res = results[name] = run_one(get(name), out / name, quiet=True)
        runs.append((name, res.status, res.failure, time.perf_counter() - t0))
        for hook in _REPRODUCE_HOOKS:
            paths += hook({name: Result.load(out / name)}, out) or []
    reps = _reports(wanted, out, results=results)
    return runs, paths + reps, [r.name for r in _reports_for(wanted)]


def _reports_for(wanted, skip=()):
    from .scenarios import reports
    return [r for r in reports() if r.name not in skip and set(r.scenarios) <= set(wanted)]


def _reports(wanted, out: Path, skip=(), results=None) -> list[Path]:
    """Every report whose scenarios are all in ``wanted`` (loaded from ``out`` unless
    given), except those named in ``skip``."""
    from .results import Result
    written = []
    for rep in _reports_for(wanted, skip):
        res = {n: (results or {}).get(n) or Result.load(out / n) for n in rep.scenarios}
        written += list(rep.make(res, out))
    return written


def _check_jobs(jobs: int | None) -> int:
    if jobs is None:
        return max(1, os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {jobs}")
    return jobs


class _InProcess:
    """The pool interface without processes (``--jobs 1``)."""

    def map(self, fn, *iterables):
        return map(fn, *iterables)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _pool(jobs: int):
    if jobs == 1:
        return _InProcess()
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    # spawn: a clean interpreter per worker (no inherited threads from the caller)
    return ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"))


def cmd_sweep(args) -> int:
    """Many runs of one base scenario over factors (see :mod:`mjdob.sweep`)."""
    from .sweep import load_spec, run_sweep
    spec = load_spec(args.spec)
    path = run_sweep(spec, args.out, jobs=_check_jobs(args.jobs), resume=args.resume,
                     progress=None if args.quiet else ProgressLine("sweep"))
    print(f"wrote {path} and {Path(args.out) / 'sweep.json'}")
    return 0


def cmd_report(args) -> int:
    """report.md of a finished sweep folder."""
    from .sweep import write_report
    folder = Path(args.dir)
    if not ((folder / "runs.csv").is_file() and (folder / "sweep.json").is_file()):
        raise ConfigError(f"report: {folder} holds no runs.csv and sweep.json (a folder "
                          "written by 'mjdob sweep')")
    if not 0 < args.alpha < 1:
        raise ConfigError(f"--alpha: must be in (0, 1), got {args.alpha}")
    print(f"wrote {write_report(folder, args.alpha, args.metric)}")
    return 0


def cmd_margin(args) -> int:
    """How far one true parameter may be off before a requirement is lost."""
    from .margin import Requirement, margin
    sc = load_scenario(args.scenario, args.set)
    if args.array not in ("x", "y", "z", "u", "w", "w_hat", "x_hat"):
        raise ConfigError(f"--array: allowed: x, y, z, u, w, w_hat, x_hat; got {args.array!r}")
    if not args.bound > 0:
        raise ConfigError(f"--bound: must be > 0, got {args.bound}")
    if not (0 < args.tol < args.limit):
        raise ConfigError(f"--tol: must be in (0, --limit = {args.limit}), got {args.tol}")
    req = Requirement(args.array, args.label, args.bound, args.target, args.t_from)
    neg, pos = margin(sc, args.param, req, limit=args.limit, tol=args.tol)
    edge = lambda v: "beyond the searched limit" if abs(v) >= args.limit - 1e-12 else ""
    print(f"{sc.name}: {args.param} may be off by {100 * neg:+.1f} % ... {100 * pos:+.1f} % "
          f"before {req.words()} (searched +-{100 * args.limit:g} % in steps of "
          f"{100 * args.tol:g} %){'; ' + edge(neg) if edge(neg) else ''}"
          f"{'; the + side holds ' + edge(pos) if edge(pos) else ''}")
    return 0


def cmd_period(args) -> int:
    """Critical sample period h*, measured and predicted, per observer form
    (see :mod:`mjdob.sampling`)."""
    from .sampling import markdown, period_table
    sc = load_scenario(args.scenario, args.set)
    log = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    rows = period_table(sc, forms=tuple(args.forms.split(",")), k_max=args.k_max, log=log,
                        k_min=args.k_min)
    text = markdown(sc, rows)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


def cmd_identify(args) -> int:
    """Fit eq. (28) to open-loop runs of the scenario's plant (see :mod:`mjdob.identify`)."""
    import json

    from .identify import identify
    sc = load_scenario(args.scenario, args.set)
    idr = identify(sc, duration=args.duration, tolerance=args.tolerance,
                   log_period=args.log_period or None)
    print(f"{sc.name}: eq. (28) fitted to {idr.samples} log samples x 3 equations "
          f"(mismatch: {dict(sc.mismatch) or 'none'})")
    print(idr.table())
    changed = idr.changed()
    print(f"changed by more than {100 * args.tolerance:g} %: {', '.join(changed) or 'none'}")
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"values": idr.values, "nominal": idr.nominal, "rel_error": idr.rel_error(),
             "changed": changed, "residual_rms": idr.residual_rms}, indent=2))
        print(f"wrote {args.json}")
    return 0


def cmd_view(args) -> int:
    """3D view of a run (see :mod:`mjdob.viz.view`): live in meshcat, or ``--html`` offline."""
    from .viz.view import build_view, serve, write_html
    if (args.scenario is None) == (args.result is None):
        raise ConfigError("view: give a scenario name / .toml file, or --result DIR "
                          "(one of the two)")
    if args.speed is not None and not args.speed > 0:
        raise ConfigError(f"--speed: must be > 0 (simulated s per wall-clock s), got {args.speed}")

    def make_view():
        if args.result:
            from .results import Result
            folder = Path(args.result)
            if not ((folder / "result.npz").is_file() and (folder / "summary.json").is_file()):
                raise ConfigError(f"--result: {folder} holds no result.npz and summary.json "
                                  "(a folder written by 'mjdob run')")
            res = Result.load(folder)
        else:
            from .sim import run
            sc = load_scenario(args.scenario, args.set)
            res = run(sc, progress=ProgressLine(sc.name))
        if not res.ok:
            print(f"note: the run failed ({res.failure}); showing what was recorded",
                  file=sys.stderr)
        # live: real time unless --speed; a recording picks a watchable speed and says so
        speed = args.speed if (args.speed or args.html) else 1.0
        view = build_view(res, speed=speed)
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


def _reproduce_views(results, out) -> list[Path]:
    from .viz.view import reproduce_views
    return reproduce_views(results, out, quiet=True)


#: extra steps of ``mjdob reproduce`` after the reports, ``hook(results, out_dir)``
_REPRODUCE_HOOKS: list = [_reproduce_views]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjdob", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("list", help="list the named scenarios and their tags")
    s.add_argument("--tag", help="only scenarios with this tag")
    s.set_defaults(fn=cmd_list)

    def scenario_args(s):
        s.add_argument("scenario", help="scenario name (see 'mjdob list') or a .toml file")
        s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a field, e.g. --set observer.poles=[-30,-35,-40]")

    s = sub.add_parser("run", help="run one scenario; writes result.npz and summary.json")
    scenario_args(s)
    s.add_argument("--out", help="output folder (default out/NAME)")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(fn=cmd_run)

    s = sub.add_parser("show", help="print a scenario as TOML (after --set overrides)")
    scenario_args(s)
    s.set_defaults(fn=cmd_show)

    s = sub.add_parser("reproduce", help="run every scenario tagged 'paper'; write figures "
                                         "and tables")
    s.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    s.add_argument("--only", action="append", metavar="PREFIX",
                   help="only scenarios whose name starts with PREFIX (repeatable)")
    s.add_argument("--quiet", action="store_true")
    s.add_argument("--jobs", type=int, help="processes (default: one per core)")
    s.set_defaults(fn=cmd_reproduce)

    s = sub.add_parser("sweep", help="many runs of one scenario over a grid and random "
                                     "factors (TOML spec); writes runs.csv and sweep.json")
    s.add_argument("spec", help="sweep spec (.toml): base, replicates, [set], [grid], [random]")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--jobs", type=int, help="processes (default: one per core)")
    s.add_argument("--resume", action="store_true", help="continue a stopped sweep in --out")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(fn=cmd_sweep)

    s = sub.add_parser("report", help="report.md of a sweep folder: failure probability "
                                      "(Wilson 95 %%) and metric statistics per design")
    s.add_argument("dir", help="a folder written by 'mjdob sweep'")
    s.add_argument("--alpha", type=float, default=0.9, help="CVaR level (default 0.9)")
    s.add_argument("--metric", help="runs.csv column for the factor figure (default: the "
                                    "first tracking-error column)")
    s.set_defaults(fn=cmd_report)

    s = sub.add_parser("margin", help="how far one true parameter may be off (relative) "
                                      "before a requirement is lost, by bisection")
    scenario_args(s)
    s.add_argument("--param", required=True, help="true parameter, e.g. C2")
    s.add_argument("--array", default="z", help="recorded array (default z)")
    s.add_argument("--label", required=True, help="its column, e.g. x1")
    s.add_argument("--bound", type=float, required=True, help="allowed max |value - target|")
    s.add_argument("--target", type=float, help="target value (default: the reference)")
    s.add_argument("--t-from", type=float, default=0.0, help="window start, s (default 0)")
    s.add_argument("--limit", type=float, default=0.9, help="search up to +-limit (0.9)")
    s.add_argument("--tol", type=float, default=0.005, help="bracket width (0.005)")
    s.set_defaults(fn=cmd_margin)

    s = sub.add_parser("identify", help="fit m11, m22, m33, Xuu, Yvv, Nrr of eq. (28) to "
                                        "open-loop runs of a U-CAT scenario's plant")
    s.add_argument("scenario", nargs="?", default="ucat-paper",
                   help="scenario name or .toml file (default ucat-paper)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set mismatch.a22=0.2")
    s.add_argument("--duration", type=float, default=20.0, help="s per excitation profile")
    s.add_argument("--tolerance", type=float, default=0.03,
                   help="relative change reported as 'changed' (default 0.03)")
    s.add_argument("--log-period", type=float, default=0.01,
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
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(fn=cmd_period)

    s = sub.add_parser("view", help="3D view of a run in meshcat: live (prints the URL, "
                                    "Ctrl-C stops) or --html FILE (offline recording)")
    s.add_argument("scenario", nargs="?", help="scenario name or .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set horizon=10")
    s.add_argument("--result", metavar="DIR", help="replay a saved run (result.npz and "
                                                   "summary.json) instead of running")
    s.add_argument("--speed", type=float, help="simulated seconds per second (default: "
                   "real time; with --html, runs longer than 60 s play in 60 s and AMB "
                   "runs at 0.1x, as the page states)")
    s.add_argument("--html", metavar="FILE", help="write one self-contained HTML file "
                                                  "instead of starting a viewer")
    s.set_defaults(fn=cmd_view)

    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except ConfigError as err:
        print(f"mjdob: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjdob: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
