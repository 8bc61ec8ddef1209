"""mjdob view: a run in meshcat, live or as one self-contained HTML file."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import ConfigError, ResultError
from .common import NothingToShow, load_scenario, memory_arg, number, run_ticks


def cmd_view(args) -> int:
    """3D view of a run (see :mod:`mjdob.viz.view`): live in meshcat, or ``--html`` offline."""
    if args.sweep is not None and (args.scenario is not None or args.result is not None):
        raise ConfigError("view: --sweep DIR draws a sweep's kept runs over its nominal run; "
                          "not with a scenario or --result")
    if args.sweep is None and (args.scenario is None) == (args.result is None):
        raise ConfigError("view: give a scenario name / .toml file, or --result DIR "
                          "(one of the two)")
    from ..viz import require_meshcat
    require_meshcat("view")
    if args.html:
        from ..preflight import check_output_file
        check_output_file("--html", args.html)
    from ..viz.view import build_view, serve, write_html

    if args.sweep is not None:   # a folder without kept runs: one line, before any run
        from ..viz.ghosts import kept_runs
        meta, _, _ = kept_runs(Path(args.sweep))

    def make_view():
        if args.sweep is not None:
            from ..viz.ghosts import nominal_scenario
            res = run_ticks(nominal_scenario(meta), max_memory=args.max_memory)
        elif args.result:
            from ..results import Result
            res = Result.load(Path(args.result))
        else:
            sc = load_scenario(args.scenario, args.set)
            res = run_ticks(sc, max_memory=args.max_memory)
        if res.t.size == 0:
            raise NothingToShow(f"{res.name or 'the run'}: the run failed before recording "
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
        from ..viz.numbers import plain_number
        if args.sweep is not None:
            from ..viz.ghosts import ghost_view
            view = ghost_view(args.sweep, res, view)
            print(f"{len(view.ghosts) - 1} ghost runs of {args.sweep} over the nominal run",
                  file=sys.stderr)
        print(f"playing {res.name}: {view.replay.rows.size} frames at "
              f"{plain_number(view.replay.speed)}x real time", file=sys.stderr)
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


def register(sub) -> None:
    s = sub.add_parser("view", help="3D view of a run in meshcat: live (prints the URL, "
                                    "Ctrl-C stops) or --html FILE (offline recording)")
    s.add_argument("scenario", nargs="?", help="scenario name or .toml file")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set horizon=10")
    s.add_argument("--result", metavar="DIR", help="replay a saved run (result.npz and "
                                                   "summary.json) instead of running")
    s.add_argument("--speed", type=number(0.0, name="simulated seconds per second > 0"),
                   help="simulated seconds per second (default: "
                   "real time; with --html, runs longer than 60 s play in 60 s and AMB "
                   "runs at 0.1x, as the page states)")
    s.add_argument("--sweep", metavar="DIR", help="the kept runs of a sweep folder (mjdob "
                   "sweep --keep-results) as ghost trajectories over its nominal run, teal "
                   "passed, red failed")
    s.add_argument("--html", metavar="FILE", help="write one self-contained HTML file "
                                                  "instead of starting a viewer")
    memory_arg(s)
    s.set_defaults(fn=cmd_view)
