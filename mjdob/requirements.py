"""Requirements a run must meet, stated in a spec, and the failure statistics against them.

One vocabulary for sweep specs (``mjdob sweep``, :mod:`mjdob.sweep`) and the robustness
suites (``mjdob/suites/<plant>.toml``, :mod:`mjdob.robust`)::

    [[requirement]]                          # several allowed: a run must meet all of them
    name = "X tracking"                      # optional (default: metric.label)
    metric = "steady_max_tracking_error"     # a metric of mjdob.metrics, or a plant KPI
    label = "X"                              # its signal (none for a count, e.g. touchdowns)
    bound = 0.1                              # upper bound, in the column's unit (here m)
    window = "last third"                    # the metric's window (checked, see WINDOWS)

A single ``[requirement]`` table with a ``metric`` key is one requirement. The bound is
an upper bound on the runs.csv column ``metric.label [unit]`` (``metric [unit]`` for a
count). ``window`` states over which part of the run the metric is taken; it must be the
metric's own (:data:`WINDOWS`): ``"last third"`` for the ``steady_*`` metrics (t >= 2 H /
3, :func:`mjdob.metrics.steady_window`), ``"whole run"`` for the others.

A run *fails* when it did not finish (status ``failed``: diverged, left the plant's
validity bound, a non-finite value) or misses any requirement; :func:`cause` names which.
:func:`interval` is the confidence interval of a failure probability from
``scipy.stats.binomtest``: ``"wilson"`` (the score interval) or ``"exact"`` (Clopper-
Pearson, conservative, the one to use for rare failures), chosen by ``interval = ...`` in
the spec.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .errors import ConfigError
from .statistics import INTERVAL_WORDS, INTERVALS  # noqa: F401  (re-exported)
from .statistics import interval as _interval
from .validation import check_known

FIELDS = ("name", "metric", "label", "bound", "window")
#: a requirement within this fraction of its bound at nominal is a *knife edge*: its
#: nominal value is at least (1 - KNIFE_EDGE) of the bound (20 %: at >= 80 % of it)
KNIFE_EDGE = 0.2
#: the plant KPIs of :mod:`mjdob.kpis` (whole run)
KPI_NAMES = ("tdis_tot", "ener_tot", "touchdowns", "touchdown_time")


def _windows() -> dict[str, str]:
    from .metrics import ALL
    out = {m: ("last third" if m.startswith("steady_") else "whole run") for m in ALL}
    out.update({k: "whole run" for k in KPI_NAMES})
    return out


@dataclass(frozen=True)
class Requirement:
    """Column ``metric.label`` of a run's row at most ``bound``."""

    metric: str
    bound: float
    label: str | None = None
    window: str = "whole run"
    name: str = ""

    @property
    def title(self) -> str:
        return self.name or (f"{self.metric}.{self.label}" if self.label else self.metric)

    def column(self, row: Mapping[str, Any]) -> str | None:
        prefix = f"{self.metric}.{self.label} [" if self.label else f"{self.metric} ["
        return next((k for k in row if k.startswith(prefix)), None)

    def unit(self, row: Mapping[str, Any]) -> str:
        col = self.column(row)
        return col[col.index("[") + 1:-1] if col else ""

    def value(self, row: Mapping[str, Any]) -> float:
        """The run's value (NaN: no such column or no number in it)."""
        col = self.column(row)
        v = row.get(col) if col else None
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan

    def ratio(self, row: Mapping[str, Any]) -> float:
        """value / bound (> 1: missed; inf for a failed run or a missing value; a bound of
        0 counts as missed on any value > 0)."""
        if row.get("status", "ok") != "ok":
            return math.inf
        v = self.value(row)
        if math.isnan(v):
            return math.inf
        if self.bound > 0:
            return v / self.bound
        return math.inf if v > 0 else 0.0

    def holds(self, row) -> bool:
        return self.ratio(row) <= 1.0

    def words(self, unit: str = "") -> str:
        what = f"{self.metric}.{self.label}" if self.label else self.metric
        return f"{what} <= {self.bound:g}{' ' + unit if unit else ''} ({self.window})"


def parse(value: Any, where: str = "requirement") -> tuple[Requirement, ...]:
    """The requirement(s) of a spec: one table with ``metric`` or a list of them."""
    if value is None:
        return ()
    if isinstance(value, Mapping):
        value = [value]
    if not isinstance(value, list):
        raise ConfigError(f"{where}: expected a table or a list of tables "
                          f"([[requirement]]), got {value!r}")
    windows = _windows()
    out = []
    for i, t in enumerate(value):
        w = f"{where}[{i}]" if len(value) > 1 else where
        if not isinstance(t, Mapping):
            raise ConfigError(f"{w}: expected a table, got {t!r}")
        check_known(w, t, FIELDS)
        metric = t.get("metric")
        if metric not in windows:
            raise ConfigError(f"{w}.metric: unknown metric {metric!r}; allowed: "
                              f"{', '.join(sorted(windows))}")
        bound = t.get("bound")
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) \
                or not math.isfinite(bound) or bound < 0:
            raise ConfigError(f"{w}.bound: expected a finite number >= 0, got {bound!r}")
        label = t.get("label")
        if label is not None and (not isinstance(label, str) or not label):
            raise ConfigError(f"{w}.label: expected a signal name, got {label!r}")
        window = t.get("window", windows[metric])
        if window != windows[metric]:
            raise ConfigError(f"{w}.window: {metric} is taken over the {windows[metric]!r}, "
                              f"got {window!r}")
        name = t.get("name", "")
        if not isinstance(name, str):
            raise ConfigError(f"{w}.name: expected a string, got {name!r}")
        out.append(Requirement(metric, float(bound), label, window, name))
    titles = [r.title for r in out]
    dup = sorted({x for x in titles if titles.count(x) > 1})
    if dup:
        raise ConfigError(f"{where}: requirement(s) {', '.join(dup)} stated twice")
    return tuple(out)


def to_dicts(reqs) -> list[dict]:
    return [{k: v for k, v in (("name", r.name), ("metric", r.metric), ("label", r.label),
                               ("bound", r.bound), ("window", r.window)) if v not in ("", None)}
            for r in reqs]


def check_interval(method: Any, where: str = "interval") -> str:
    if method not in INTERVALS:
        raise ConfigError(f"{where}: expected one of {', '.join(INTERVALS)}, got {method!r}")
    return method


def interval(failures: int, n: int, method: str = "wilson",
             level: float = 0.95) -> tuple[float, float]:
    """Confidence interval of a failure probability from ``scipy.stats.binomtest``:
    ``wilson`` (score) or ``exact`` (Clopper-Pearson). (0, 1) for no runs."""
    return _interval(failures, n, check_interval(method), level)


def failure_kind(text: str) -> str:
    """A short cause of a run that did not finish, from its failure text."""
    t = (text or "").strip()
    if "validity bound" in t:
        sig = t.split("|")[1] if t.count("|") >= 2 else "state"
        return f"left the validity bound ({sig})"
    if "not finite" in t or "nan" in t.lower().split():
        return "not finite"
    if t.startswith("diverged"):
        return "diverged"
    return "did not finish" + (f" ({t.split(':')[0]})" if t else "")


def cause(reqs, row: Mapping[str, Any]) -> str:
    """Why a run fails ('' if it holds): the failure kind of a run that did not finish,
    else the requirements it misses, joined by ' + '."""
    if row.get("status", "ok") != "ok":
        return failure_kind(str(row.get("failure", "")))
    return " + ".join(r.title for r in reqs if not r.holds(row))


def lost(reqs, row) -> bool:
    return row.get("status", "ok") != "ok" or not all(r.holds(row) for r in reqs)


def spec_ratio(reqs, row) -> float:
    """max over the requirements of value / bound (inf: did not finish)."""
    if row.get("status", "ok") != "ok":
        return math.inf
    return max((r.ratio(row) for r in reqs), default=0.0)


def lost_by(reqs, row) -> bool:
    """Whether the run of ``row`` loses the specification (its spec ratio is not <= 1:
    above the bound, a failed run, or a missing value)."""
    return not spec_ratio(reqs, row) <= 1.0


def knife_edge(ratio: float, fraction: float = KNIFE_EDGE) -> bool:
    """A nominal spec ratio within ``fraction`` of the bound (but holding)."""
    return math.isfinite(ratio) and 1.0 - fraction <= ratio <= 1.0


def knife_words(ratio: float) -> str:
    return f"knife edge: nominal at {100 * ratio:.0f} % of the bound"


def breakdown(reqs, rows) -> dict[str, int]:
    """Failure cause -> number of runs (the runs that hold are not counted)."""
    out: dict[str, int] = {}
    for r in rows:
        c = cause(reqs, r)
        if c:
            out[c] = out.get(c, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def table(reqs, rows, method: str = "wilson", level: float = 0.95) -> list[dict]:
    """Per requirement (and 'any': the run fails): runs, misses, P(fail) with interval.
    A run that did not finish misses every requirement."""
    n = len(rows)
    out = []
    for r in list(reqs) + [None]:
        k = sum(lost(reqs, x) for x in rows) if r is None else \
            sum(not r.holds(x) for x in rows)
        lo, hi = interval(k, n, method, level)
        out.append({"requirement": "any (the run fails)" if r is None else r.title,
                    "words": "" if r is None else r.words(r.unit(rows[0]) if rows else ""),
                    "runs": n, "missed": k, "p_fail": k / n if n else math.nan,
                    "lo": lo, "hi": hi})
    return out


def report_lines(reqs, rows, design, method: str = "wilson", level: float = 0.95) -> list[str]:
    """The markdown of a sweep report's requirement part: the requirements, P(fail) per
    design and requirement with its interval, and the failure causes. [] without
    requirements (the report then counts only runs that did not finish)."""
    if not reqs:
        return []
    ci = f"{100 * level:g} % {INTERVAL_WORDS[method]}"
    unit = {r.title: r.unit(rows[0]) if rows else "" for r in reqs}
    lines = ["## Requirements", "",
             "A run **fails** when it does not finish or misses any of:", ""]
    lines += [f"- **{r.title}**: {r.words(unit[r.title])}" for r in reqs]
    lines += ["", f"| design | requirement | runs | missed | P(fail) [{ci}] |",
              "|---|---|---|---|---|"]
    groups: dict[tuple, list] = {}
    for x in rows:
        groups.setdefault(tuple(x.get(k) for k in design), []).append(x)
    for key, rs in groups.items():
        name = ", ".join(f"{k} = {v}" for k, v in zip(design, key)) or "(all runs)"
        for t in table(reqs, rs, method, level):
            lines.append(f"| {name} | {t['requirement']} | {t['runs']} | {t['missed']} | "
                         f"{t['p_fail']:.3f} [{t['lo']:.3f}, {t['hi']:.3f}] |")
    lines += ["", "Failure causes (a run that did not finish counts once, by its kind; one "
              "that finished, by the requirements it missed):", "",
              "| design | cause | runs |", "|---|---|---|"]
    for key, rs in groups.items():
        name = ", ".join(f"{k} = {v}" for k, v in zip(design, key)) or "(all runs)"
        causes = breakdown(reqs, rs)
        if not causes:
            lines.append(f"| {name} | none: every run holds | 0 |")
        for c, n in causes.items():
            lines.append(f"| {name} | {c} | {n} |")
    return lines + ["", "## Runs that did not finish", ""]
