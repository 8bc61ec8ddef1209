"""mjdob identify | period | compare-observers: parameter fit of eq. (28), the critical
controller period, the observers side by side."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ConfigError
from ..log import get
from ..progress import bar
from .common import load_scenario, number


def cmd_period(args) -> int:
    """Critical sample period h*, measured and predicted, per observer form
    (see :mod:`mjdob.sampling`)."""
    from ..preflight import check_output_file
    from ..sampling import check_options, markdown, period_table, spec_of
    sc = load_scenario(args.scenario, args.set)
    forms = tuple(args.forms.split(","))
    check_options(sc, forms, args.k_min, args.k_max)   # every option before any work
    for flag in ("out", "plot", "statespace"):
        if getattr(args, flag):
            check_output_file(f"--{flag}", getattr(args, flag))
    if args.plot:
        _check_figure_name("--plot", args.plot)
    if args.statespace:   # the linearization at the scenario's own period (python-control)
        from ..statespace import all_systems, save_npz
        save_npz(args.statespace, all_systems(sc))
    with bar("period", enabled=not args.quiet) as runs, runs.current():
        rows = period_table(sc, forms=forms, k_max=args.k_max, log=get("period").info,
                            k_min=args.k_min)
    text = markdown(sc, rows)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    if args.plot:
        from ..viz.plots_sampling import h_star_figure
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
    from ..compare import compare, markdown, write
    from ..preflight import check_output_dir
    sc = load_scenario(args.scenario, args.set)
    check_output_dir("--out", Path(args.out))
    with bar("compare-observers", enabled=not args.quiet) as runs, runs.current():
        result = compare(sc, sigma=args.noise, noise_on=args.noise_on, step=args.step,
                         t_from=args.t_from, log=get("compare").info)
    print(markdown(result), end="")
    for path in write(result, args.out):
        print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_identify(args) -> int:
    """Fit eq. (28) to open-loop runs of the scenario's plant (see :mod:`mjdob.identify`)."""
    import json

    from ..identify import identify
    from ..preflight import check_output_file
    from ..results import atomic_write_bytes
    from ..validation import strict_json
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
            {"values": idr.values, "nominal": idr.nominal, "rel_error": idr.relerror(),
             "changed": changed, "residual_rms": idr.residual_rms}), indent=2,
            allow_nan=False)
        atomic_write_bytes(Path(args.json), text.encode())
        print(f"wrote {args.json}")
    return 0


def register(sub) -> None:
    s = sub.add_parser("identify", help="fit m11, m22, m33, Xuu, Yvv, Nrr of eq. (28) to "
                                        "open-loop runs of a U-CAT scenario's plant")
    s.add_argument("scenario", nargs="?", default="ucat-paper",
                   help="scenario name or .toml file (default ucat-paper)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field, e.g. --set mismatch.a22=0.2")
    s.add_argument("--duration", type=number(0.0, name="seconds > 0"), default=20.0,
                   help="s per excitation profile")
    s.add_argument("--tolerance", type=number(0.0, name="a fraction > 0"), default=0.03,
                   help="relative change reported as 'changed' (default 0.03)")
    s.add_argument("--log-period", type=number(0.0, strict=False, name="seconds >= 0"),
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
    s.add_argument("--noise", type=number(0.0, name="a std > 0"),
                   help="sensor noise std on --noise-on (default 1e-3 of its largest |y|)")
    s.add_argument("--noise-on", metavar="LABEL", help="the noisy output (default: the "
                   "first measured one)")
    s.add_argument("--step", type=number(0.0, name="a step size > 0"),
                   help="step on the first disturbance channel (default: 10 %% of its "
                   "largest |d|)")
    s.add_argument("--t-from", type=number(0.0, strict=False, name="seconds >= 0"),
                   help="start of the measured window, s (default 10 %% of the horizon)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(fn=cmd_compare_observers)
