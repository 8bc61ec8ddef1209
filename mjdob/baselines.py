"""Stored KPIs with tolerances (``baselines/*.json`` of a checkout) and ``mjdob check``.

Two kinds of baseline:

``scenarios`` (``baselines/paper.json``: every scenario tagged ``paper``;
``baselines/catalog.json``: every other registered scenario)
    Every metric column (:func:`mjdob.sweep.metric_columns`) and the status of each named
    scenario, run with the default engine.
``robust`` (``baselines/robust-<size>.json``)
    The headline numbers of ``mjdob robust --size <size>``: per plant, design and Monte
    Carlo study P(fail) and its Wilson bounds, per design and parameter the two margins.

Tolerances (absolute, per KPI; see :func:`scenario_tolerances`, :func:`robust_tolerances`):

* scenario KPIs: runs are bit-for-bit repeatable on one machine, so the tolerance is for
  another platform or build, whose rounding differs. Its proxy is measured: each scenario
  is also run through the generic numpy loop (a second implementation of the same
  arithmetic, in another order), with one true parameter off by 1e-12 relative (a
  rounding-sized change, then amplified by the closed loop as platform differences are),
  and with one parameter off by 1e-12 in the nominal model and the truth alike (the
  designed gains move by a rounding-sized amount, as another BLAS's placement moves them);
  the tolerance is 4 x the largest deviation of the three from the stored value (three
  samples understate the spread), at least 1e-9 of the value (1e-300 absolute) for a real and
  exactly 0 for a count that did not move. A time read off the rows (settling time,
  inter-event times, time saturated) moves in steps of the row spacing when a borderline
  crossing moves, the touchdown time in physics steps: at least one such step.
* P(fail) of a study of n runs moves in steps of 1/n, and only through runs whose spec
  ratio is near 1: the tolerance is (runs with |ratio - 1| <= 1e-6 + 1) / n, i.e. every
  near-boundary run flipping plus one more. 1e-6 is far above the scenario KPIs' measured
  relative variation (stored in the file).
* a margin is known only to within the bisection's ``tol``: the tolerance is ``tol``
  (one bracket step either way).

``check(name)`` reruns a baseline and returns every KPI that moved beyond its tolerance
(a changed status, a KPI that appeared or went, NaN against a number, count as moved).
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from .baseline_files import SCENARIO_SETS, scenario_names  # noqa: F401  (the sets)
from .errors import ConfigError



def _folder() -> Path:
    """``baselines/`` of the checkout (where ``--update`` writes), else the installed copy
    (the data package ``mjdob.baseline_data``, as pyproject maps it)."""
    checkout = Path(__file__).resolve().parent.parent / "baselines"
    if checkout.is_dir():
        return checkout
    from importlib import resources
    return Path(str(resources.files("mjdob.baseline_data")))


#: the baselines folder
DIR = _folder()
#: scenario tolerance: this times the largest measured deviation
MARGIN = 4.0
REL_FLOOR = 1e-9
#: P(fail): runs whose spec ratio is this close to 1 may flip on another platform
NEAR = 1e-6
#: baselines checked by default (the others take longer: name them to check them)
FAST = ("paper",)


def names(folder: Path = DIR) -> list[str]:
    return sorted(p.stem for p in Path(folder).glob("*.json"))


def load(name: str, folder: Path = DIR) -> dict:
    path = Path(folder) / f"{name}.json"
    if not path.is_file():
        have = ", ".join(names(folder)) or "none"
        raise ConfigError(f"check: no baseline {name!r} in {folder} (baselines: {have})")
    from .baseline_files import read
    return read(path, name)   # checked against the schema before any run


# ---- scenario baselines ----------------------------------------------------------------
def scenario_kpis(scenarios: dict) -> dict:
    """{name: {"status": ..., "kpis": {column: value}}} of the scenarios (name -> Scenario),
    run together through the batch engine (metrics only)."""
    from .batch import run_batch
    from .sweep import metric_columns
    results = run_batch(list(scenarios.values()), metrics_only=True)
    return {n: {"status": r.status, "kpis": metric_columns(r)}
            for n, r in zip(scenarios, results)}


#: the scenario baselines and the registered scenarios each holds
def paper_scenarios(overrides: dict | None = None, which: str = "paper") -> dict:
    """The scenarios of baseline ``which`` (:data:`SCENARIO_SETS`), with ``overrides``
    {name: [--set strings]}."""
    from .scenario import apply_overrides
    from .scenarios import get
    unknown = set(overrides or {}) - set(scenario_names(which))
    if unknown:
        raise ConfigError(f"--set: {', '.join(sorted(unknown))} is not in baseline {which!r} "
                          f"(scenarios: {', '.join(scenario_names(which))})")
    return {n: apply_overrides(get(n), list((overrides or {}).get(n, [])))
            for n in scenario_names(which)}


def _perturbed(sc):
    """``sc`` with its first nonzero float parameter 1e-12 relative off (in the truth)."""
    from .scenario import with_values
    for f in dataclasses.fields(sc.params):
        v = getattr(sc.params, f.name)
        if isinstance(v, float) and v != 0.0:
            m = sc.mismatch.get(f.name, 0.0)
            return with_values(sc, {f"mismatch.{f.name}": (1.0 + m) * (1 + 1e-12) - 1.0})
    return sc


def _perturbed_design(sc):
    """``sc`` with its first nonzero float parameter 1e-12 relative off in the nominal
    model and the truth alike: the gains designed from it move by a rounding-sized
    amount, as another BLAS's placement would move them."""
    from .scenario import with_values
    for f in dataclasses.fields(sc.params):
        v = getattr(sc.params, f.name)
        if isinstance(v, float) and v != 0.0:
            return with_values(sc, {f"params.{f.name}": v * (1 + 1e-12)})
    return sc


def scenario_tolerances(scenarios: dict, base: dict) -> tuple[dict, dict]:
    """(tolerances {name: {column: tol}}, deviations {name: {column: max relative dev}})
    from the numpy loop and the perturbed truth (see the module)."""
    from .sim import run
    from .sweep import metric_columns
    variants = {n: [metric_columns(run(sc, engine="numpy"))] for n, sc in scenarios.items()}
    for nudge in (_perturbed, _perturbed_design):
        for n, v in scenario_kpis({n: nudge(sc) for n, sc in scenarios.items()}).items():
            variants[n].append(v["kpis"])
    tols, devs = {}, {}
    for n, entry in base.items():
        tols[n], devs[n] = {}, {}
        for k, v in entry["kpis"].items():
            dev = max((_dev(v, var.get(k)) for var in variants[n]), default=0.0)
            count = isinstance(v, int) and not isinstance(v, bool)
            floor = 0.0 if count else max(REL_FLOOR * abs(v) if _finite(v) else 0.0, 1e-300,
                                          _step(scenarios[n], k))
            tols[n][k] = max(MARGIN * dev, floor) if math.isfinite(dev) else math.inf
            devs[n][k] = dev / abs(v) if _finite(v) and v else dev
    return tols, devs


#: KPIs read off the rows (a time resolved to the row spacing) or off the physics steps
ROW_TIMES = ("settling_time.", "min_inter_event_time.", "median_inter_event_time.",
             "time_saturated.")


def _step(sc, column: str) -> float:
    """The resolution of a time KPI: one row (or one physics step); 0 for the others."""
    if column.startswith(ROW_TIMES):
        return sc.record_every * sc.dt_control
    if column.startswith("touchdown_time."):
        return sc.dt_physics
    return 0.0


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _dev(a, b) -> float:
    if _same_nan(a, b):
        return 0.0
    if not (_finite(a) and _finite(b)):
        return math.inf if a != b else 0.0
    return abs(a - b)


def _same_nan(a, b) -> bool:
    return isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)


# ---- robust baselines ------------------------------------------------------------------
def robust_kpis(summary: dict, out: Path) -> tuple[dict, dict]:
    """({plant: {kpi: value}}, {plant: {kpi: tol}}) of a ``mjdob robust`` summary; the
    P(fail) tolerances from the runs in ``out`` (see the module)."""
    from .robust import load_plant, spec_ratio
    from .sweep import read_runs
    values, tols = {}, {}
    for p in summary["plants"]:
        suite = load_plant(p["plant"], summary["size"])
        v, t = {}, {}
        for s in p["studies"]:
            if not s["group"].startswith("mc"):
                continue
            rows = read_runs(Path(out) / p["plant"] / s["name"] / "runs.csv")
            for d in p["designs"]:
                rs = [r for r in rows if str(r[suite.design]) == d]
                near = sum(abs(spec_ratio(suite, r) - 1.0) <= NEAR for r in rs)
                b = s["per_design"][d]
                for q in ("p_fail", "p_lo", "p_hi"):
                    v[f"{q} {s['name']} {d}"] = b[q]
                    t[f"{q} {s['name']} {d}"] = (near + 1) / len(rs)
        for d, by in p["margins"].items():
            for param, m in by.items():
                for side in ("neg", "pos"):
                    key = f"margin {param} {side} {d}"
                    v[key] = m[side] if m["nominal_holds"] else math.nan
                    t[key] = p["margin_settings"]["tol"]
        values[p["plant"]], tols[p["plant"]] = v, t
    return values, tols


# ---- files -----------------------------------------------------------------------------
def _entries(values: dict, tols: dict, status: dict | None = None) -> dict:
    out = {}
    for n, kv in values.items():
        e = {"kpis": {k: {"value": _json(v), "tol": _json(tols[n][k])} for k, v in kv.items()}}
        if status is not None:
            e["status"] = status[n]
        out[n] = e
    return out


def _json(v):
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def _value(v):
    return float(v) if isinstance(v, str) else v


def write(path: Path, data: dict) -> Path:
    from .results import atomic_write_bytes
    atomic_write_bytes(Path(path), (json.dumps(data, indent=1) + "\n").encode())
    return Path(path)


def update_scenarios(which: str = "paper", folder: Path = DIR) -> Path:
    """Rerun the scenarios of ``which`` (and their variants) and write ``<which>.json``."""
    from .results import versions
    scs = paper_scenarios(which=which)
    base = scenario_kpis(scs)
    tols, devs = scenario_tolerances(scs, base)
    what = ("every metric of each scenario tagged 'paper' (mjdob list --tag paper)"
            if which == "paper" else "every metric of each registered scenario not tagged "
            "'paper' (mjdob list)")
    data = {"name": which, "kind": "scenarios", "what": what,
            "tolerances": __doc__.split("Tolerances", 1)[1].split("``check(name)``")[0].strip(),
            "versions": versions(),
            "entries": _entries({n: e["kpis"] for n, e in base.items()}, tols,
                                {n: e["status"] for n, e in base.items()}),
            "measured_relative_deviation": {n: {k: _json(v) for k, v in d.items()}
                                            for n, d in devs.items()}}
    return write(Path(folder) / f"{which}.json", data)


def update_robust(summary: dict, out: Path, folder: Path = DIR) -> Path:
    """Write ``robust-<size>.json`` from a finished ``mjdob robust`` run in ``out``."""
    values, tols = robust_kpis(summary, out)
    data = {"name": f"robust-{summary['size']}", "kind": "robust", "size": summary["size"],
            "what": f"headline numbers of 'mjdob robust --size {summary['size']}'",
            "tolerances": "P(fail): (runs with |spec ratio - 1| <= 1e-6, plus one) / runs; "
                          "margins: the bisection tolerance",
            "versions": summary["versions"], "entries": _entries(values, tols)}
    return write(Path(folder) / f"robust-{summary['size']}.json", data)


# ---- check -----------------------------------------------------------------------------
def compare(stored: dict, now_values: dict, now_status: dict | None = None) -> list[dict]:
    """Every KPI of ``stored`` against ``now_values`` {entry: {kpi: value}}: one row per
    KPI (and per status) with ``moved`` True where it moved beyond its tolerance."""
    rows = []
    for n, e in stored["entries"].items():
        if now_status is not None and "status" in e:
            st = now_status.get(n, "missing")
            rows.append({"entry": n, "kpi": "status", "was": e["status"], "now": st,
                         "delta": None, "tol": None, "moved": st != e["status"]})
        now = now_values.get(n, {})
        for k, kt in e["kpis"].items():
            was, tol = _value(kt["value"]), _value(kt["tol"])
            v = now.get(k, "missing")
            if v == "missing":
                rows.append({"entry": n, "kpi": k, "was": was, "now": "missing",
                             "delta": None, "tol": tol, "moved": True})
                continue
            d = _dev(was, v)
            rows.append({"entry": n, "kpi": k, "was": was, "now": v, "delta": d, "tol": tol,
                         "moved": not d <= tol})
        for k in sorted(set(now) - set(e["kpis"])):
            rows.append({"entry": n, "kpi": k, "was": "missing", "now": now[k],
                         "delta": None, "tol": None, "moved": True})
    return rows


def check(name: str, folder: Path = DIR, overrides: dict | None = None, out: Path | None = None,
          pool=None) -> list[dict]:
    """Rerun baseline ``name`` and compare (see :func:`compare`). ``overrides``: {scenario:
    [--set strings]} for a scenarios baseline; ``out``: the suite folder of a robust one."""
    stored = load(name, folder)
    if stored["kind"] == "scenarios":
        if stored["name"] not in SCENARIO_SETS:
            raise ConfigError(f"check: {name}: unknown scenarios baseline")
        scs = paper_scenarios(overrides, stored["name"])
        now = scenario_kpis(scs)
        return compare(stored, {n: e["kpis"] for n, e in now.items()},
                       {n: e["status"] for n, e in now.items()})
    if overrides:
        raise ConfigError("check: --set applies to scenario baselines only")
    import tempfile

    from .robust import run_suite
    with tempfile.TemporaryDirectory() as tmp:
        folder_out = Path(out) if out is not None else Path(tmp)
        summary = run_suite(list(stored["entries"]), stored["size"], folder_out, pool=pool,
                            progress=False)
        values, _ = robust_kpis(summary, folder_out)
    return compare(stored, values)


def entry_table(rows: list[dict]) -> str:
    """Per entry: KPIs checked, moved, and the largest change relative to its tolerance."""
    lines = ["| entry | KPIs | moved | largest change / tolerance |", "|---|---|---|---|"]
    for n in dict.fromkeys(r["entry"] for r in rows):
        rs = [r for r in rows if r["entry"] == n]
        ratios = [r["delta"] / r["tol"] if r["tol"] else (0.0 if r["delta"] == 0 else math.inf)
                  for r in rs if r["delta"] is not None and r["tol"] is not None]
        worst = max(ratios, default=0.0)
        lines.append(f"| {n} | {len(rs)} | {sum(r['moved'] for r in rs)} | {worst:.3g} |")
    return "\n".join(lines)


def table(rows: list[dict], everything: bool = False) -> str:
    """A markdown table of the moved rows (every row with ``everything``)."""
    show = [r for r in rows if everything or r["moved"]]
    lines = ["| entry | KPI | baseline | now | abs. change | tolerance | |",
             "|---|---|---|---|---|---|---|"]
    for r in show:
        lines.append(f"| {r['entry']} | {r['kpi']} | {_fmt(r['was'])} | {_fmt(r['now'])} | "
                     f"{_fmt(r['delta'])} | {_fmt(r['tol'])} | "
                     f"{'MOVED' if r['moved'] else 'ok'} |")
    return "\n".join(lines)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
