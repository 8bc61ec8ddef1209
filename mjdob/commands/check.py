"""mjdob check | margin: rerun the stored baselines; how far one true parameter may be
off before a requirement is lost."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from ..errors import ConfigError
from ..progress import bar
from .common import load_scenario, log, scenario_args


def cmd_check(args) -> int:
    """Rerun stored baselines (baselines/*.json) and name every KPI that moved beyond its
    tolerance (exit 1); --update rewrites them from this run instead."""
    from .. import baselines as bl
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
        log.info(f"check: {name}: rerunning its scenarios (this takes a while)")
        stored = bl.load(name, folder)
        total = len(stored["entries"]) if stored["kind"] == "scenarios" else None
        with bar(f"check {name}", total, enabled=not args.quiet) as runs, runs.current():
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
    from ..margin import Requirement, search
    sc = load_scenario(args.scenario, args.set)
    _check_margin_options(sc, args)
    req = Requirement(args.array, args.label, args.bound, args.target, args.t_from)
    log.info(f"margin: {sc.name}: {args.param}, a nominal run and a scan outward from "
             f"nominal (first step {100 * args.step:g} %, x{args.growth:g} per step) in one "
             "batch, then rounds of 8 runs per side until the first holding/failing pair is "
             "narrower than --tol")
    # the number of runs depends on where the requirement is lost: counted, no ETA
    with bar("margin", enabled=not args.quiet) as runs, runs.current():
        res = search(sc, args.param, req, limit=args.limit, tol=args.tol, step=args.step,
                     growth=args.growth)
    print(res.sentence(sc.name))
    if not res.nominal_holds:
        return 1
    return 0


def _check_margin_options(sc, args) -> None:
    """Every option of 'margin' before any run: ranges, and the array and label against
    the scenario's recorded signals."""
    from ..margin import _check_param
    from ..sim import build, signals_of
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


def register(sub) -> None:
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
