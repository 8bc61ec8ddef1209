"""The schema of a baseline file (``baselines/*.json``), checked on load before any run.

A baseline that is not JSON, of the wrong shape, with a tolerance that is not a number
>= 0, a value that is not a number, an entry or a KPI that no run can produce, is a
:class:`ResultError` naming the file and the field (exit 2 from ``mjdob check``): a broken
file is not reported as a regression of the code.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from .errors import ResultError
from .jsonfile import read_json
from .validation import show


#: the scenario baselines: the paper's scenarios, and every other registered one
SCENARIO_SETS = ("paper", "catalog")


def scenario_names(which: str) -> list[str]:
    """``paper``: the scenarios tagged paper; ``catalog``: every other registered one."""
    from .scenarios import names as registered
    paper = registered("paper")
    return paper if which == "paper" else [n for n in registered() if n not in paper]


KINDS = ("scenarios", "robust")
#: the texts a non-finite number is stored as
NONFINITE = ("nan", "inf", "-inf")
#: a scenario KPI column: ``metric.label [unit]``, ``metric [unit]`` or ``metric.i``
_COLUMN = re.compile(r"^([a-z_][a-z0-9_]*)(?:\.[^\s\[\]]+)?(?: \[[^\[\]]*\])?$")
#: a robust KPI: ``p_fail|p_lo|p_hi STUDY DESIGN`` or ``margin PARAM neg|pos DESIGN``
_ROBUST = re.compile(r"^(?:(?:p_fail|p_lo|p_hi) \S+ \S+|margin \S+ (?:neg|pos) \S+)$")


def _number(v: Any, nonfinite: tuple[str, ...] = NONFINITE) -> float | None:
    """The number a stored value stands for, or None if it stands for none."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str) and v in nonfinite:
        return float(v)
    return None


def metric_names() -> set[str]:
    """Every metric and plant KPI a scenario run reports (mjdob.metrics, mjdob.kpis)."""
    from .kpis import NAMES
    from .metrics import ALL
    return set(ALL) | set(NAMES)


def check(data: Any, path: Path, name: str) -> dict:
    """``data`` (a loaded baseline) checked against the schema; returned as it is."""
    def bad(msg: str) -> ResultError:
        return ResultError(f"{path}: {msg}; the baseline file is damaged (rewrite it with "
                           f"'mjdob check --update {name}', or restore it from git)")
    if not isinstance(data, dict):
        raise bad(f"expected a table, found {type(data).__name__}")
    kind = data.get("kind")
    if kind not in KINDS:
        raise bad(f"kind is {show(kind)}; allowed: {', '.join(KINDS)}")
    if not isinstance(data.get("name"), str):
        raise bad("name must be a text")
    entries = data.get("entries")
    if not isinstance(entries, dict) or not entries:
        raise bad("'entries' must be a non-empty table")
    if kind == "scenarios":
        if data["name"] not in SCENARIO_SETS:
            raise bad(f"name is {show(data['name'])}; a scenarios baseline is one of "
                      f"{', '.join(SCENARIO_SETS)}")
        known = scenario_names(data["name"])
        metrics = metric_names()
    else:
        from .robust import plants
        if not isinstance(data.get("size"), str):
            raise bad("size must be a text (quick, default, full)")
        known = plants()
        metrics = None
    for n, e in entries.items():
        if n not in known:
            raise bad(f"entries: unknown {'scenario' if kind == 'scenarios' else 'plant'} "
                      f"{show(n)}; allowed: {', '.join(known)}")
        if not isinstance(e, dict) or not isinstance(e.get("kpis"), dict):
            raise bad(f"entries.{n}: expected a table with 'kpis'")
        if kind == "scenarios" and e.get("status") not in ("ok", "failed"):
            raise bad(f"entries.{n}.status is {show(e.get('status'))}; allowed: ok, failed")
        for k, kt in e["kpis"].items():
            where = f"entries.{n}.kpis.{k}"
            m = _COLUMN.match(k) if metrics is not None else _ROBUST.match(k)
            if not m or (metrics is not None and m.group(1) not in metrics):
                raise bad(f"{where}: unknown KPI (not a metric column any run reports)")
            if not isinstance(kt, dict) or set(kt) != {"value", "tol"}:
                raise bad(f"{where}: expected {{value, tol}}, got {show(kt)}")
            if _number(kt["value"]) is None:
                raise bad(f"{where}.value is {show(kt['value'])}, not a number (or one of "
                          f"{', '.join(NONFINITE)})")
            tol = _number(kt["tol"], ("inf",))
            if tol is None or math.isnan(tol) or tol < 0:
                raise bad(f"{where}.tol is {show(kt['tol'])}; a tolerance is a number >= 0 "
                          "(or inf)")
    return data


def read(path: Path, name: str) -> dict:
    """A baseline file read and checked (see the module)."""
    data = read_json(path, "the baseline file")
    return check(data, path, name)
