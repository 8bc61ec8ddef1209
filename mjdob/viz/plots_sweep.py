"""Figures of a sweep (``mjdob report``): failure probability and a metric against each
grid factor, conditional on the other factors (one line per combination of them, up to
:data:`MAX_LINES`; pooled beyond), and a robustness map over two factors whose cells show
P(fail), n and the interval. Categorical factors are drawn as points, not lines. A run
fails when it did not finish or misses a requirement of the spec (the figures name them)."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from .plots import plt, save

#: most lines (combinations of the other factors) in one panel of the factor figure
MAX_LINES = 6


def _levels(rows, key):
    seen = []
    for r in rows:
        if r[key] not in seen:
            seen.append(r[key])
    return seen


def _x(levels):
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in levels)
    return (np.array(levels, float) if numeric else np.arange(len(levels))), numeric


def _fails(rows, reqs):
    from ..requirements import lost
    return sum(lost(reqs, r) for r in rows)


def _show(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


def _title(reqs, rows=()) -> str:
    import textwrap
    if not reqs:
        return "fails: the run did not finish (no requirement stated)"
    return "\n".join(textwrap.wrap("a run fails when it does not finish or misses: " +
                                    "; ".join(r.words(r.unit(rows[0]) if rows else "")
                                              for r in reqs), 120))


def factor_figure(rows: list[dict], factors: list[str], metric: str, path: Path,
                  reqs=(), method: str = "wilson") -> Path:
    """Per factor: P(fail) with its 95 % interval, and the median of ``metric`` over the
    ok runs with its 5-95 % band, one line per combination of the other factors."""
    from ..requirements import INTERVAL_WORDS, interval
    fig, axes = plt.subplots(2, len(factors), figsize=(4.4 * len(factors), 6.8),
                             squeeze=False)
    for j, f in enumerate(factors):
        levels = _levels(rows, f)
        x, numeric = _x(levels)
        others = [k for k in factors if k != f]
        combos = list(itertools.product(*[_levels(rows, k) for k in others]))
        pooled = len(combos) > MAX_LINES
        if pooled:
            combos = [None]
        top, bottom = axes[0, j], axes[1, j]
        for c, combo in enumerate(combos):
            sub = rows if combo is None else [r for r in rows
                                              if all(r[k] == v for k, v in zip(others, combo))]
            p, lo, hi, med, q05, q95 = ([] for _ in range(6))
            for lev in levels:
                rs = [r for r in sub if r[f] == lev]
                k = _fails(rs, reqs)
                a, b = interval(k, len(rs), method)
                p.append(k / len(rs) if rs else np.nan), lo.append(a), hi.append(b)
                v = np.array([r[metric] for r in rs if r["status"] == "ok"
                              and isinstance(r[metric], (int, float))], float)
                v = v[np.isfinite(v)]
                q = np.quantile(v, [0.05, 0.5, 0.95]) if v.size else [np.nan] * 3
                q05.append(q[0]), med.append(q[1]), q95.append(q[2])
            col = f"C{c % 10}"
            name = ("all other factors pooled" if combo is None else
                    ", ".join(f"{k} = {_show(v)}" for k, v in zip(others, combo)) or "all runs")
            dx = (c - (len(combos) - 1) / 2) * (0.06 if not numeric else 0.0)
            xs = x + dx
            p, lo, hi = np.array(p), np.array(lo), np.array(hi)
            yerr = [np.maximum(p - lo, 0), np.maximum(hi - p, 0)]
            qerr = [np.maximum(np.array(med) - q05, 0), np.maximum(np.array(q95) - med, 0)]
            if numeric:
                top.fill_between(xs, lo, hi, color=col, alpha=0.12)
                top.plot(xs, p, "o-", color=col, ms=4, label=name)
                bottom.fill_between(xs, q05, q95, color=col, alpha=0.15)
                bottom.plot(xs, med, "o-", color=col, ms=4, label=name)
            else:   # categories: points with their intervals, no line between them
                top.errorbar(xs, p, yerr=yerr, fmt="o", color=col, ms=5, capsize=3, label=name)
                bottom.errorbar(xs, med, yerr=qerr, fmt="o", color=col, ms=5, capsize=3,
                                label=name)
        top.set_ylim(-0.02, 1.02)
        top.set_ylabel(f"P(fail), 95 % {INTERVAL_WORDS[method]}", fontsize=8)
        bottom.set_ylabel(f"{metric}\n(median, 5-95 % of the finished runs)", fontsize=7)
        for ax in (top, bottom):
            ax.set_xlabel(f)
            if not numeric:
                ax.set_xticks(x, [str(v) for v in levels])
            ax.legend(fontsize=6)
    fig.suptitle(_title(reqs, rows), fontsize=8)
    return save(fig, path)


def map_figure(rows: list[dict], fx: str, fy: str, path: Path, reqs=(),
               method: str = "wilson") -> Path:
    """P(fail) over two factors (the others pooled); each cell shows P(fail), failures /
    n and the 95 % interval; cells with any failure outlined."""
    from ..requirements import INTERVAL_WORDS, interval
    xs, ys = _levels(rows, fx), _levels(rows, fy)
    P = np.full((len(ys), len(xs)), np.nan)
    text = {}
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            rs = [r for r in rows if r[fx] == xv and r[fy] == yv]
            if rs:
                k = _fails(rs, reqs)
                P[i, j] = k / len(rs)
                lo, hi = interval(k, len(rs), method)
                text[i, j] = f"{P[i, j]:.2f}\n{k}/{len(rs)}\n[{lo:.2f}, {hi:.2f}]"
    fig, ax = plt.subplots(figsize=(1.5 * len(xs) + 3, 0.95 * len(ys) + 2.8))
    im = ax.imshow(P, origin="lower", vmin=0, vmax=1, cmap="Reds", aspect="auto")
    for (i, j), t in text.items():
        if P[i, j] > 0:
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="k", lw=2))
        ax.text(j, i, t, ha="center", va="center", fontsize=7,
                color="w" if P[i, j] > 0.5 else "k")
    ax.set_xticks(range(len(xs)), [_show(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_show(v) for v in ys])
    ax.set_xlabel(fx)
    ax.set_ylabel(fy)
    ax.set_title(f"P(fail), failures/n, 95 % {INTERVAL_WORDS[method]} (outlined: any run "
                 f"failed)\n{_title(reqs, rows)}", fontsize=7)
    fig.colorbar(im, ax=ax)
    return save(fig, path)
