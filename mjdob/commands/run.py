"""mjdob list | run | show: the named scenarios, one run saved, one scenario checked and
printed as TOML."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from . import common
from .common import load_scenario, memory_arg, scenario_args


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
    from ..sim import build
    parts = build(sc, max_memory)
    parts.plant.close()


def cmd_list(args) -> int:
    from ..scenarios import _SCENARIOS, names
    if args.tag is not None and not names(args.tag):
        tags = sorted({t for n in names() for t in _SCENARIOS[n]().get("tags", ())})
        raise ConfigError(f"--tag: no scenario has the tag {args.tag!r}; tags: "
                          f"{', '.join(tags)}")
    for n in names(args.tag):
        spec = _SCENARIOS[n]()
        print(f"{n:28s} [{', '.join(spec.get('tags', ()))}]  {spec.get('description', '')}")
    return 0


def cmd_run(args) -> int:
    from ..preflight import check_output_dir
    sc = load_scenario(args.scenario, args.set)
    out = check_output_dir("--out", Path(args.out) if args.out else Path("out") / sc.name)
    found = [n for n in ("summary.json", "result.npz") if (out / n).exists()]
    if found and not args.force:
        where = "" if args.out else " (out/NAME is the default, also of a run with --set)"
        raise ConfigError(f"--out: {out} already holds a result ({found[0]}){where}; give "
                          "another --out, or --force to replace it")
    res = common.run_one(sc, out, args.quiet, args.max_memory)
    line = (f"{sc.name}: {res.status}{' (' + res.failure + ')' if res.failure else ''}; "
            f"wrote {out / 'result.npz'} and {out / 'summary.json'}")
    # a failed run says so on stderr (the metrics of what was recorded stay on stdout)
    print(line, file=sys.stdout if res.ok else sys.stderr, flush=True)
    _print_metrics(res)
    return 0 if res.ok else 1


def cmd_show(args) -> int:
    from ..scenario import dumps_toml
    sc = load_scenario(args.scenario, args.set)
    check_scenario(sc, args.max_memory)
    print(dumps_toml(sc, notes=True), end="")
    return 0


def register(sub) -> None:
    s = sub.add_parser("list", help="list the named scenarios and their tags")
    s.add_argument("--tag", help="only scenarios with this tag")
    s.set_defaults(fn=cmd_list)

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
