"""The paired with/without-estimate figure of ``mjdob report``: the runs of a sweep that
differ only in one design factor (by default ``controller.use_estimate``; the same
replicate, so the same random draws and seed: common random numbers) are paired, and the
difference of a metric, level minus reference level (``none``: without the estimate), is
shown per combination of the other grid factors with its mean and a 95 % t interval, each
pair a faint dot. A pair with a run that failed to finish is left out (the figure counts
them)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .plots import plt, save

#: the factor paired on, when the grid has it
ESTIMATE_FACTOR = "controller.use_estimate"


def paired_factor(design: list[str], rows: list[dict]) -> tuple[str, object] | None:
    """(factor, reference level): ``controller.use_estimate`` against ``none`` when the
    grid has it, else the first grid factor against its first level; None if no factor
    has two levels."""
    for f in sorted(design, key=lambda k: k != ESTIMATE_FACTOR):
        levels = list(dict.fromkeys(r[f] for r in rows))
        if len(levels) >= 2:
            return f, ("none" if "none" in levels else levels[0])
    return None


def paired_differences(rows: list[dict], design: list[str], factor: str, ref, metric: str):
    """{(other factors' levels): {level: [differences]}} and the count of pairs left out
    (a run not ok, or a non-finite metric)."""
    others = [k for k in design if k != factor]
    by_key: dict = {}
    for r in rows:
        key = (tuple(r[k] for k in others), r["replicate"])
        by_key.setdefault(key, {})[r[factor]] = r
    out: dict = {}
    dropped = 0
    for (combo, _rep), runs in by_key.items():
        base = runs.get(ref)
        for level, r in runs.items():
            if level == ref or base is None:
                continue
            a, b = r.get(metric), base.get(metric)
            ok = r.get("status") == "ok" and base.get("status") == "ok" and \
                isinstance(a, (int, float)) and isinstance(b, (int, float)) and \
                math.isfinite(a) and math.isfinite(b)
            if not ok:
                dropped += 1
                continue
            out.setdefault(combo, {}).setdefault(level, []).append(float(a) - float(b))
    return out, dropped


def t_interval(d: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): Student's t interval of the mean of ``d`` (nan bounds below 2)."""
    from scipy.stats import t
    m = float(np.mean(d))
    if d.size < 2:
        return m, math.nan, math.nan
    half = float(t.ppf(0.5 + level / 2, d.size - 1) * np.std(d, ddof=1) / math.sqrt(d.size))
    return m, m - half, m + half


def paired_figure(rows: list[dict], design: list[str], metric: str, path: Path) -> Path | None:
    """The figure (see the module), or None when no factor pairs runs."""
    chosen = paired_factor(design, rows)
    if chosen is None:
        return None
    factor, ref = chosen
    diffs, dropped = paired_differences(rows, design, factor, ref, metric)
    if not diffs:
        return None
    others = [k for k in design if k != factor]
    combos = list(diffs)
    levels = list(dict.fromkeys(lv for c in combos for lv in diffs[c]))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(combos) * len(levels) + 2), 4.6))
    width = 0.7 / max(1, len(levels))
    rng = np.random.default_rng(0)             # dot jitter only
    for j, level in enumerate(levels):
        for i, c in enumerate(combos):
            d = np.asarray(diffs[c].get(level, []))
            if not d.size:
                continue
            x = i + (j - (len(levels) - 1) / 2) * width
            ax.plot(x + rng.uniform(-0.25, 0.25, d.size) * width, d, ".", color=f"C{j}",
                    alpha=0.35, ms=4)
            m, lo, hi = t_interval(d)
            ax.errorbar([x], [m], yerr=[[m - lo], [hi - m]] if math.isfinite(lo) else None,
                        fmt="o", color=f"C{j}", capsize=5, ms=7,
                        label=f"{level} - {ref}" if i == 0 else None)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(range(len(combos)))
    ax.set_xticklabels([", ".join(f"{k} = {v}" for k, v in zip(others, c)) or "all runs"
                        for c in combos], fontsize=8)
    ax.set_ylabel(f"paired difference of {metric}")
    left = f"; {dropped} pair(s) with a failed run left out" if dropped else ""
    import textwrap
    ax.set_title(textwrap.fill(f"{factor}: each run minus its twin at {factor} = {ref} "
                               f"(same replicate and seed); mean and 95 % t interval{left}",
                               int(14 * fig.get_figwidth())), fontsize=9)
    ax.legend(fontsize=8)
    return save(fig, path)
