"""A run's row of ``runs.csv`` (the sweep's table: mjdob/sweep.py writes it, a cluster's
workers make rows, mjdob/sweep_files.py reads them back): the run's plan and status and
every metric as a flat column, and a cell read back as a number.

A module of its own so that sweep, cluster and sweep_files import it, not each other."""
from __future__ import annotations


def row(plan, res) -> dict:
    """One run's row: index, replicate, seed, factors, status, failure, metrics, from its
    ``plan`` (a :class:`mjdob.sweep.RunPlan`) and its Result ``res``."""
    out = {"run": plan.index, "replicate": plan.replicate, "seed": plan.seed}
    out.update({k: v for k, v in plan.factors.items()})
    out["status"] = res.status
    out["failure"] = res.failure
    out.update(metric_columns(res))
    return out


def metric_columns(res) -> dict[str, float]:
    """Every metric of ``res`` as flat columns named ``metric.signal [unit]`` (a count:
    ``metric [unit]``), from the labels and units each metric carries."""
    cols = {}
    for name, value in res.metrics.items():
        if isinstance(value, int) and hasattr(value, "units"):      # a Count
            cols[f"{name} [{value.units[0]}]"] = int(value)
        elif hasattr(value, "labels"):                              # a Labelled list
            for lab, u, v in zip(value.labels, value.units, value):
                cols[f"{name}.{lab} [{u}]"] = float(v)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                cols[f"{name}.{i}"] = float(v)
        else:
            cols[name] = value
    return cols


def cell_value(text: str):
    """A runs.csv cell as int, else float, else the text itself."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text
