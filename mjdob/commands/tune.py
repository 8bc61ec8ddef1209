"""``mjdob tune SPEC.toml --out DIR``: robust tuning with a certificate (:mod:`mjdob.tune`)."""
from __future__ import annotations

from ..errors import ConfigError
from ..procpool import check_jobs
from ..progress import write_line as note   # a line on stderr from the first second


def cmd_tune(args) -> int:
    from ..tune import load_spec, run_tune
    spec = load_spec(args.spec)
    if args.cluster is not None and args.jobs is not None:
        raise ConfigError("--jobs: not with --cluster (the cluster's workers are the "
                          "processes)")
    jobs = None if args.jobs is None else check_jobs(args.jobs)   # None: auto_jobs
    out = run_tune(spec, args.out, budget=args.budget, jobs=jobs, cluster=args.cluster,
                   resume=args.resume, log=None if args.quiet else note)
    print(f"wrote {out / 'certificate.json'}, {out / 'tuned.toml'}, {out / 'tune.json'} and "
          f"{out / 'report.md'}")
    return 0


def register(sub) -> None:
    s = sub.add_parser("tune", help="tune the observer and controller settings against a "
                                    "sweep spec's uncertainty set and requirement; a "
                                    "validated P(fail) certificate (docs/TUNING.md)")
    s.add_argument("spec", help="tune spec (.toml): a sweep spec with a [tune] table")
    s.add_argument("--out", required=True, help="output folder: tune.json, certificate.json, "
                                                "tuned.toml, report.md")
    s.add_argument("--budget", type=int, metavar="RUNS",
                   help="training runs of the search (default: the spec's tune.budget)")
    s.add_argument("--jobs", type=int, metavar="N",
                   help="worker processes (default: as 'mjdob sweep' chooses)")
    s.add_argument("--cluster", metavar="ADDR",
                   help="run each generation's chunks on a Dask scheduler (docs/CLUSTER.md)")
    s.add_argument("--resume", action="store_true",
                   help="go on with the search stored in --out (same result as unbroken)")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(fn=cmd_tune)
