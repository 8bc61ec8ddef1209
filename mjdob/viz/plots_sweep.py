"""Figures of a sweep (``mjdob report``): failure probability and a metric against each
grid factor with their bands, and a robustness map over two factors."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import plt, save


def _levels(rows, key):
    seen = []
    for r in rows:
        if r[key] not in seen:
            seen.append(r[key])
    return seen


def _x(levels):
    numeric = all(isinstance(v, (int, float)) for v in levels)
    return (np.array(levels, float) if numeric else np.arange(len(levels))), numeric


def factor_figure(rows: list[dict], factors: list[str], metric: str, path: Path) -> Path:
    """Per factor (the others pooled): P(fail) with its 95 % Wilson band, and the median
    of ``metric`` over the ok runs with its 5-95 % band."""
    from ..sweep import wilson_interval
    fig, axes = plt.subplots(2, len(factors), figsize=(4.2 * len(factors), 6.5), squeeze=False)
    for j, f in enumerate(factors):
        levels = _levels(rows, f)
        x, numeric = _x(levels)
        p, lo, hi, med, q05, q95 = ([] for _ in range(6))
        for lev in levels:
            rs = [r for r in rows if r[f] == lev]
            fails = sum(r["status"] != "ok" for r in rs)
            a, b = wilson_interval(fails, len(rs))
            p.append(fails / len(rs)), lo.append(a), hi.append(b)
            v = np.array([r[metric] for r in rs if r["status"] == "ok"], float)
            q = np.quantile(v, [0.05, 0.5, 0.95]) if v.size else [np.nan] * 3
            q05.append(q[0]), med.append(q[1]), q95.append(q[2])
        top, bottom = axes[0, j], axes[1, j]
        top.fill_between(x, lo, hi, color="C3", alpha=0.2, label="95 % Wilson")
        top.plot(x, p, "C3o-", label="P(fail)")
        top.set_ylim(-0.02, 1.02)
        top.set_ylabel("failure probability")
        bottom.fill_between(x, q05, q95, color="C0", alpha=0.25, label="5-95 %")
        bottom.plot(x, med, "C0o-", label="median")
        bottom.set_ylabel(metric, fontsize=8)
        for ax in (top, bottom):
            ax.set_xlabel(f)
            if not numeric:
                ax.set_xticks(x, [str(v) for v in levels])
            ax.legend(fontsize=7)
    return save(fig, path)


def map_figure(rows: list[dict], fx: str, fy: str, path: Path) -> Path:
    """P(fail) over two factors (the others pooled), the cells with any failure outlined."""
    xs, ys = _levels(rows, fx), _levels(rows, fy)
    P = np.full((len(ys), len(xs)), np.nan)
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            rs = [r for r in rows if r[fx] == xv and r[fy] == yv]
            if rs:
                P[i, j] = sum(r["status"] != "ok" for r in rs) / len(rs)
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 3, 0.8 * len(ys) + 2.5))
    im = ax.imshow(P, origin="lower", vmin=0, vmax=1, cmap="Reds", aspect="auto")
    for i in range(len(ys)):
        for j in range(len(xs)):
            if P[i, j] > 0:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="k", lw=2))
            ax.text(j, i, f"{P[i, j]:.2f}", ha="center", va="center", fontsize=8,
                    color="w" if P[i, j] > 0.5 else "k")
    ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
    ax.set_xlabel(fx)
    ax.set_ylabel(fy)
    ax.set_title("failure probability (outlined: any run failed)")
    fig.colorbar(im, ax=ax)
    return save(fig, path)
