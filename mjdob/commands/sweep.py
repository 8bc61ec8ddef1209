"""mjdob sweep | report | robust: many runs over factors, the report of a sweep folder,
the shipped robustness suite."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from ..procpool import check_jobs
from ..procpool import pool as worker_pool
from ..progress import bar


def cmd_sweep(args) -> int:
    """Many runs of one base scenario over factors (see :mod:`mjdob.sweep`)."""
    from ..sweep import load_spec, run_sweep
    spec = load_spec(args.spec)
    if args.cluster is not None and args.jobs is not None:
        raise ConfigError("--jobs: not with --cluster (the cluster's workers are the "
                          "processes)")
    jobs = None if args.jobs is None else check_jobs(args.jobs)   # None: auto_jobs
    # in-process runs count on the bar as their ticks go; chunks from workers as they end
    with bar("sweep", enabled=not args.quiet, first_is_kept=True) as runs, runs.current():
        path = run_sweep(spec, args.out, jobs=jobs, resume=args.resume,
                         progress=None if args.quiet else runs, cluster=args.cluster,
                         keep_results=args.keep_results)
    print(f"wrote {path} and {Path(args.out) / 'sweep.json'}")
    return 0


def cmd_report(args) -> int:
    """report.md of a finished sweep folder."""
    from ..sweep import write_report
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
    from ..preflight import check_output_dir
    from ..robust import plants, run_suite
    out = check_output_dir("--out", Path(args.out))
    jobs = check_jobs(args.jobs)
    try:
        with worker_pool(jobs) as pool:
            summary = run_suite([args.plant] if args.plant else plants(), args.size, out,
                                pool=pool if jobs > 1 else None, jobs=jobs,
                                resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"mjdob: interrupted; the finished studies stay in {out} ('mjdob robust "
              "--resume' runs only the rest)", file=sys.stderr)
        return 130
    print(f"wrote {out / 'summary.md'} and {out / 'robust.json'}")
    if args.doc:
        from ..robust_doc import write_doc
        for path in write_doc(summary, out, Path(args.doc)):
            print(f"wrote {path}")
    return 0


def register(sub) -> None:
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
