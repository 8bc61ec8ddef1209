"""mjdob reproduce: every scenario tagged 'paper', its figures and tables and a 3D view
per run, one process per plant kind."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import ConfigError, ResultError
from ..procpool import check_jobs
from ..procpool import pool as worker_pool
from ..progress import FolderWatch, bar, write_line
from . import common
from .common import error, memory_arg


def cmd_reproduce(args) -> int:
    """Every scenario tagged 'paper', its figures and tables and a 3D view per run.

    One task per plant kind (its runs, views and reports), in parallel processes: each
    kernel is then compiled once (numba's first compile of a plant's loop takes seconds),
    in the process that runs that plant. A scenario that fails (or cannot run) does not
    stop the others, their views or the reports that do not need it. Every finished
    scenario's files stay on Ctrl-C; --resume keeps every result whose spec is unchanged
    and runs only the rest."""
    from concurrent.futures.process import BrokenProcessPool

    from ..preflight import check_output_dir
    from ..scenarios import names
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
    jobs = min(check_jobs(args.jobs), len(plants))
    from ..viz import meshcat_missing
    missing_viz = meshcat_missing("reproduce: the 3D view of each run (view.html)")
    if missing_viz and _reproduce_views in _REPRODUCE_HOOKS:
        print(f"{missing_viz}; the runs, figures and tables are made without them",
              file=sys.stderr)
    t0 = time.perf_counter()
    outcomes, problems, reported, missing = [], [], set(), set()
    tasks = [(by_plant[p], out, args.resume, args.max_memory) for p in plants]
    kept = [0]

    def finished() -> int:   # runs saved since the start (a worker's too), and those kept
        return kept[0] + sum(_saved_since(out / n, t0) for n in wanted)
    try:
        with bar("reproduce", len(wanted), enabled=not args.quiet) as runs_bar, \
                FolderWatch(runs_bar, finished), worker_pool(jobs) as pool:
            for runs, paths, reps, probs, lost in pool.imap(_reproduce_task, tasks):
                for name, status, failure, secs in runs:
                    how = "kept (--resume)" if secs is None else f"in {secs:.1f} s"
                    write_line(f"{name}: {status}{' (' + failure + ')' if failure else ''} "
                               f"{how}")
                kept[0] += sum(secs is None for *_, secs in runs)
                runs_bar.to(finished())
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
        error(f"reproduce: a worker process died (out of memory?); the finished scenarios' "
              f"files stay in {out}; try --jobs 1, or --resume")
        return 1
    print(f"reproduce: {len(wanted)} runs in {time.perf_counter() - t0:.1f} s on {jobs} "
          f"process(es)", file=sys.stderr)
    failed = [f"{n}: {f}" for n, st, f, _ in outcomes if st != "ok"] + problems
    if failed:
        print("failed:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1
    return 0


def _saved_since(folder: Path, t0: float) -> bool:
    """``folder`` holds a result saved after ``t0`` (perf_counter time): a finished run."""
    try:
        age = time.time() - (folder / "summary.json").stat().st_mtime
    except OSError:
        return False
    return age <= time.perf_counter() - t0 + 1.0


def _plant_of(name: str) -> str:
    """The plant kind of a named scenario; one that does not validate is grouped by what
    its spec names (its own task then reports why it cannot run)."""
    from ..scenarios import _SCENARIOS, get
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
    from ..results import Result
    from ..scenarios import get
    runs, paths, results, problems, missing = [], [], {}, [], set()
    for name in wanted:
        t0 = time.perf_counter()
        try:
            sc = get(name)
            kept = _finished(out / name, sc) if resume else None
            res = kept or common.run_one(sc, out / name, quiet=True, max_memory=max_memory)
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
    from ..version import __version__
    from ..results import Result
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
    from ..scenarios import reports
    return [r for r in reports() if r.name not in skip and set(r.scenarios) <= set(wanted)]


def _reports(wanted, out: Path, skip=(), results=None,
             missing=()) -> tuple[list[Path], list[str]]:
    """Every report whose scenarios are all in ``wanted`` (loaded from ``out`` unless
    given), except those named in ``skip``: (written paths, problems). A report that needs
    a scenario in ``missing`` (it could not run: an older folder of it is not used) or
    without a result is not made, one that fails is reported; the others are made."""
    from ..results import Result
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


def _reproduce_views(results, out) -> list[Path]:
    from ..viz import meshcat_missing
    if meshcat_missing("the 3D views"):   # a core install: said once, by cmd_reproduce
        return []
    from ..viz.view import reproduce_views
    return reproduce_views(results, out, quiet=True)


def _view_done(name: str, out: Path, res) -> bool:
    """The view of a kept result is there (or none is made: fewer than two rows)."""
    return res.t.size < 2 or (out / name / "view.html").is_file()


_reproduce_views.done = _view_done


#: extra steps of ``mjdob reproduce`` after the reports, ``hook(results, out_dir)``
_REPRODUCE_HOOKS: list = [_reproduce_views]


def register(sub) -> None:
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
